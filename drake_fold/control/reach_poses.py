"""The poses a fold plan needs and the reach verdict types (pure; the IK is in
:mod:`drake_fold.control.reach`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

#: A pose that needs no tilt: the identity quaternion (w, x, y, z).
NO_TILT = (1.0, 0.0, 0.0, 0.0)


def tilt_angle_deg(tilt_wxyz) -> float:
    """The tilt's rotation angle [deg] (0 for :data:`NO_TILT`)."""
    w = min(1.0, abs(float(tilt_wxyz[0])))
    return math.degrees(2.0 * math.acos(w))


@dataclasses.dataclass(frozen=True)
class ToolPose:
    """A grasp-point pose a plan needs: ``name``, position ``p_W`` [m], heading ``yaw`` [rad]."""

    name: str
    p_W: tuple[float, float, float]
    yaw: float
    meets_cloth: bool = False  # the grasp itself: the preshaped fingers must reach the cloth


@dataclasses.dataclass(frozen=True)
class PoseReach:
    """IK verdict of one :class:`ToolPose` (``q``: arm joints [rad] when feasible)."""

    pose: ToolPose
    feasible: bool
    shortfall_m: float = 0.0
    q: tuple[float, ...] | None = None
    fingers_above_m: float = 0.0  # a grasp the fingers cannot make: their lowest point's height [m]


@dataclasses.dataclass(frozen=True)
class PlanReach:
    """Verdict of every pose of a plan with one tool tilt (``tilt_wxyz``, grasp frame)."""

    poses: tuple[PoseReach, ...]
    tilt_wxyz: tuple[float, float, float, float] = NO_TILT

    @property
    def feasible(self) -> bool:
        return all(p.feasible for p in self.poses)

    @property
    def worst(self) -> PoseReach | None:
        """The infeasible pose with the largest shortfall (None when all are feasible)."""
        bad = [p for p in self.poses if not p.feasible]
        return max(bad, key=lambda p: p.shortfall_m) if bad else None

    def describe(self) -> str:
        """One line: the tilt, or which pose is how far out of reach."""
        w = self.worst
        if w is None:
            return f"reachable (tool tilt {tilt_angle_deg(self.tilt_wxyz):.0f}°)"
        others = [p.pose.name for p in self.poses if not p.feasible and p is not w]
        more = f" (also {', '.join(others)})" if others else ""
        if w.fingers_above_m > 0.0:
            return (f"{w.pose.name}: at the tilt it needs the preshaped fingers stay "
                    f"{1000 * w.fingers_above_m:.0f} mm above the grasp point (the descent "
                    f"would not feel the cloth){more}")
        by = (f"by {100 * w.shortfall_m:.1f} cm" if math.isfinite(w.shortfall_m)
              else "(no pose within the constraints found near it)")
        return f"{w.pose.name} out of reach {by}{more}"


def corner_poses(grasp_W, yaw: float, grasp_cfg) -> list[ToolPose]:
    """The poses at a corner, grasp first: the grasp, over it at travel height
    (``travel_clearance``), the pre-grasp point (``touch_height + approach_height`` above it)
    and the load check's lift (``lift_check_height``) [m, rad]."""
    g = np.asarray(grasp_W, float)
    c = grasp_cfg
    up = (("travel", max(c.travel_clearance, c.touch_height + c.approach_height)),
          ("pre-grasp", c.touch_height + c.approach_height), ("lift", c.lift_check_height))
    return [ToolPose("grasp", tuple(g), yaw, meets_cloth=True),
            *(ToolPose(name, tuple(g + [0.0, 0.0, dz]), yaw) for name, dz in up)]


def plan_poses(plan, grasp_W, yaw: float, grasp_cfg, place_W, samples: int = 3
               ) -> list[ToolPose]:
    """The grasp-point poses a fold plan needs, grasp first [m, rad].

    Over the corner at travel height (``travel_clearance`` above the grasp point), pre-grasp
    (``touch_height + approach_height`` above it), grasp, the load
    check's lift (``lift_check_height``), ``samples`` points along the corner's path from its
    start to its end at a rise of half the carry (the flap's length; at least the lift, at most
    0.25 m) on a sine profile, the place point ``place_W`` and ``travel_clearance`` above it.

    Args:
        plan: :class:`~drake_fold.decision.fold_plan.FoldPlan`.
        grasp_W: where the grasp pinches [m]; yaw: the grasp's heading [rad].
        grasp_cfg: :class:`~drake_fold.config.task.GraspConfig`.
        place_W: the grasp-point goal that lays the corner on its end [m].
        samples: path poses.
    """
    g = np.asarray(grasp_W, float)
    c = grasp_cfg
    start, end = np.asarray(plan.robot_start_W, float), np.asarray(plan.robot_end_W, float)
    lift = c.lift_check_height
    rise = float(np.clip(0.5 * np.linalg.norm((end - start)[:2]), lift, 0.25))
    place = np.asarray(place_W, float)
    poses = corner_poses(g, yaw, c)
    for k in range(1, samples + 1):
        f = k / (samples + 1)
        p = g + f * (place - g)
        p[2] = g[2] + lift + (rise - lift) * math.sin(math.pi * f)
        poses.append(ToolPose(f"fold path {100 * f:.0f} %", tuple(p), yaw))
    poses.append(ToolPose("place", tuple(place), yaw))
    poses.append(ToolPose("release", tuple(place + [0.0, 0.0, c.travel_clearance]), yaw))
    return poses
