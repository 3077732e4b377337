"""Decision model, grabbed-corner detection and the two-fold task manager (see docs/decision.md)."""

from drake_fold.decision.corners import CORNER_LABELS, label_corners_camera, label_corners_world
from drake_fold.decision.fold_plan import FoldPlan, folded_corners, plan_fold
from drake_fold.decision.phases import ControlMode, Phase, TaskEvent

__all__ = ["CORNER_LABELS", "ControlMode", "FoldPlan", "Phase", "TaskEvent", "folded_corners",
           "label_corners_camera", "label_corners_world", "plan_fold"]
