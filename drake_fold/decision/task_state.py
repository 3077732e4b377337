"""Task manager state and the transitions shared by every phase (pure, no Drake systems)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.config.task import TaskConfig
from drake_fold.control.grasp_core import (
    GRIPPER_OPEN,
    ContactWatch,
    GraspState,
    SlipMonitor,
    approach_waypoints,
    down_quaternion_wxyz,
    grasp_point_W,
    quat_multiply,
)
from drake_fold.decision.corners import cloth_corner_problem, label_corners_world
from drake_fold.decision.fold_plan import FoldPlan
from drake_fold.decision.grab_detector import GrabState, nearest_corner
from drake_fold.decision.phases import ControlMode, Phase, TaskEvent, TaskInputs
from drake_fold.kinect_bodies import HandState
from drake_fold.numerics import vec
from drake_fold.numerics.frozen import replace

_NAN3 = (math.nan, math.nan, math.nan)
_F64 = np.dtype(float)
#: Phases in which the operator must be holding the cloth.
HOLDING_PHASES = (Phase.RobotApproach, Phase.Grasp, Phase.Collaborate)
#: :func:`operator_problem`'s reason when the hand has been out of the Kinect's view too long.
TRACKING_LOST = "hand tracking lost"


@dataclasses.dataclass(frozen=True)
class TaskState:
    """Everything the task manager remembers (positions in W [m], times [s])."""

    phase: int = int(Phase.Setup)
    since: float = 0.0
    fold_index: int = 0
    corners_W: np.ndarray | None = None
    corners_before_W: np.ndarray | None = None
    grab: GrabState = GrabState()
    grabbed: int = -1
    plan: FoldPlan | None = None
    grasp_W: tuple[float, float, float] = _NAN3
    inward_W: tuple[float, float, float] = _NAN3
    waypoints: tuple = ()
    waypoint: int = 0
    grasp: GraspState | None = None
    attempts: int = 0
    baseline_W: tuple[float, float, float] = (0.0, 0.0, 0.0)
    slip: SlipMonitor = SlipMonitor()
    contact: ContactWatch = ContactWatch()
    release_step: int = 0
    target_W: tuple[float, float, float] = _NAN3
    home_W: tuple[float, float, float] = _NAN3
    quat_wxyz: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 0.0)
    gripper: tuple[float, ...] = tuple(GRIPPER_OPEN)
    mode: int = int(ControlMode.HOLD)
    hold_from: int = -1
    hold_reason: str = ""
    good_since: float = math.nan
    open_since: float = math.nan
    open_seen_since: float = math.nan  # Release/Setup: hand seen open since (arming) [s]
    lost_since: float = math.nan
    end_since: float = math.nan
    hand_anchor_W: tuple[float, float, float] = _NAN3
    left_anchor: bool = False  # in Hold: the hand was seen beyond resume_radius of its anchor
    refused: bool = False  # in Hold from Decide: no reachable plan for the grabbed corner
    events: tuple[TaskEvent, ...] = ()

    @property
    def ee_target(self) -> np.ndarray:
        """[x, y, z, qw, qx, qy, qz] (position [m], unit quaternion)."""
        return np.array([*self.target_W, *self.quat_wxyz])

    def __deepcopy__(self, memo) -> TaskState:
        # Immutable by contract (every update makes a new state with dataclasses.replace and
        # no array in it is written in place), so Drake's copy of the Context's abstract
        # state need not duplicate it: a deep copy at every tick cost most of the run time.
        return self


def float_tuple(v) -> tuple[float, ...]:
    """``tuple(float(x) for x in v)``; for a float vector ``tuple(v.tolist())`` (the same
    Python floats, without a generator)."""
    if type(v) is np.ndarray and v.ndim == 1 and v.dtype is _F64:
        return tuple(v.tolist())
    return tuple(float(x) for x in v)


def transition(s: TaskState, t: float, to: Phase, reason: str, **kw) -> TaskState:
    """Enter phase ``to`` at time t, logging the reason."""
    ev = TaskEvent(float(t), Phase(s.phase), Phase(to), reason)
    return replace(s, phase=int(to), since=float(t), events=(*s.events, ev),
                   good_since=math.nan, open_since=math.nan, lost_since=math.nan,
                   end_since=math.nan, **kw)


def _stop_pose(s: TaskState, u: TaskInputs, keep_yaw: bool) -> dict:
    """Target fields that hold the gripper where it is now: its position and, with ``keep_yaw``
    and a known yaw, its yaw. In Collaborate the follower turns the gripper, so the task's own
    quaternion is stale there and holding it would swing the wrist back while stopping; in the
    other phases it is the approach/grasp goal a resume needs, so it stays."""
    ee = u.ee_position_W
    out = {"target_W": float_tuple(ee) if vec.all_finite(ee) else s.target_W}
    if keep_yaw and math.isfinite(u.ee_yaw_W):
        q = down_quaternion_wxyz(u.ee_yaw_W)
        if s.plan is not None:  # the fold's tool tilt stays
            q = quat_multiply(q, s.plan.tool_tilt_wxyz)
        out["quat_wxyz"] = tuple(float(v) for v in q)
    return out


def enter_hold(s: TaskState, u: TaskInputs, reason: str) -> TaskState:
    """Stop where the robot is now; remember what to resume."""
    anchor = float_tuple(u.hand_tip_W) if not u.tracking_lost else s.hand_anchor_W
    return transition(s, u.t, Phase.Hold, reason, hold_from=s.phase, hold_reason=reason,
                      mode=int(ControlMode.HOLD), hand_anchor_W=anchor, left_anchor=False,
                      **_stop_pose(s, u, s.phase == Phase.Collaborate))


def abort(s: TaskState, u: TaskInputs, reason: str) -> TaskState:
    """Stop for good where the robot is now."""
    return transition(s, u.t, Phase.Abort, reason, mode=int(ControlMode.HOLD),
                      **_stop_pose(s, u, True))


def labelled_corners(u: TaskInputs, X_WC: object) -> tuple[np.ndarray | None, str | None]:
    """The input corners in label order, or (None, why not)."""
    problem = cloth_corner_problem(u.cloth_corners_W)
    if problem is not None:
        return None, problem
    try:
        return u.cloth_corners_W[label_corners_world(u.cloth_corners_W, X_WC)], None
    except ValueError as e:
        return None, str(e)


def operator_problem(s: TaskState, u: TaskInputs, cfg: TaskConfig) -> tuple[TaskState, str | None]:
    """Track hand-open / tracking-lost timers; a reason once one outlasts its grace time."""
    t = u.t
    lost_since = (s.lost_since if math.isfinite(s.lost_since) else t) if u.tracking_lost else math.nan
    is_open = not u.tracking_lost and u.hand_state == HandState.Open
    open_since = (s.open_since if math.isfinite(s.open_since) else t) if is_open else math.nan
    if lost_since is not s.lost_since or open_since is not s.open_since:
        s = replace(s, lost_since=lost_since, open_since=open_since)
    if math.isfinite(lost_since) and t - lost_since >= cfg.tracking_grace:
        return s, TRACKING_LOST
    if math.isfinite(open_since) and t - open_since >= cfg.hand_open_grace:
        return s, "operator opened the hand"
    return s, None


def start_approach(s: TaskState, u: TaskInputs, cfg: TaskConfig, reason: str,
                   grasp_W: np.ndarray) -> TaskState:
    wps = approach_waypoints(u.ee_position_W, grasp_W, cfg.grasp)
    start = s.target_W if vec.all_finite(s.target_W) else tuple(u.ee_position_W)
    return transition(s, u.t, Phase.RobotApproach, reason, waypoints=tuple(map(tuple, wps)),
                      waypoint=0, grasp=None, grasp_W=tuple(float(x) for x in grasp_W),
                      gripper=tuple(GRIPPER_OPEN), mode=int(ControlMode.POSE),
                      target_W=tuple(float(x) for x in start))


def retry_or_abort(s: TaskState, u: TaskInputs, cfg: TaskConfig, why: str) -> TaskState:
    """A failed grasp (or slip): re-approach once more if attempts are left, else Abort."""
    if s.attempts >= cfg.grasp.max_attempts:
        return abort(s, u, f"grasp failed: {why}; no attempts left ({s.attempts})")
    corner = np.asarray(s.plan.robot_start_W)
    if cloth_corner_problem(u.cloth_corners_W) is None:
        i, d = nearest_corner(corner, u.cloth_corners_W)
        if d <= cfg.grasp.retarget_radius:
            corner = u.cloth_corners_W[i]
    inward = np.asarray(s.inward_W)
    g = grasp_point_W(corner, inward, cfg.grasp) + (
        s.attempts * cfg.grasp.retry_extra_inset) * inward
    s = replace(s, attempts=s.attempts + 1)
    return start_approach(s, u, cfg, f"grasp failed: {why}; retry {s.attempts - 1}", g)


