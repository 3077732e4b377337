"""Scripted kinematic grasp points for cloth folds (minimum-jerk, no controller).

Grasp 0 plays the robot pinch point, grasp 1 the operator's hand. Fold 1 carries the cloth's
far edge (TL, TR at W x max) over the middle onto the near edge; fold 2 carries the doubled
cloth's +y edge onto its −y edge. All paths are computed from the nominal cloth geometry.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import LeafSystem


def min_jerk(s: float) -> float:
    """Minimum-jerk time scaling of s ∈ [0, 1] (clipped)."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)


def fold_arc(p0: np.ndarray, p1: np.ndarray, s: float, height_ratio: float = 1.0) -> np.ndarray:
    """Point at phase s ∈ [0, 1] of a fold path from p0 over the fold line to p1 [m].

    Horizontal progress follows a minimum-jerk profile; the height is a smooth bump
    ``height_ratio × r × sin(π m)`` with r = half the fold distance (the flap length) and m
    the minimum-jerk phase. With ratio 1 the grasp passes over the fold line at the flap's
    length, so the flap neither drags the cloth under it nor is pulled taut.
    """
    m = min_jerk(s)
    r = 0.5 * np.linalg.norm((p1 - p0)[:2])
    p = p0 + (p1 - p0) * m
    p[2] += height_ratio * r * np.sin(np.pi * m)
    return p


@dataclasses.dataclass
class GraspPlan:
    """One grasp's script.

    Attributes:
        segments: list of (t0, t1, fn) with fn(phase ∈ [0, 1]) → point [m]; between segments
            the point of the next segment's start is held.
        closed: list of (t_close, t_open) intervals [s].
    """

    segments: list
    closed: list

    def point(self, t: float) -> np.ndarray:
        """Grasp point at time t [s]."""
        for t0, t1, fn in self.segments:
            if t <= t1:
                return fn(0.0 if t1 == t0 else (t - t0) / (t1 - t0))
        t0, t1, fn = self.segments[-1]
        return fn(1.0)

    def is_closed(self, t: float) -> bool:
        """Whether the grasp is closed at time t [s]."""
        return any(a <= t < b for a, b in self.closed)


class WarpedPlan(GraspPlan):
    """A GraspPlan run ``scale`` times slower, ``delay`` s later and shifted by ``offset`` [m]
    (for timing and placement variability between the two grasps)."""

    def __init__(self, base: GraspPlan, scale: float = 1.0, delay: float = 0.0,
                 offset: tuple[float, float, float] = (0.0, 0.0, 0.0)):
        if not scale > 0:
            raise ValueError(f"scale must be > 0, got {scale}")
        super().__init__(base.segments, base.closed)
        self.base, self.scale, self.delay = base, float(scale), float(delay)
        self.offset = np.asarray(offset, float)

    def point(self, t: float) -> np.ndarray:
        return self.base.point((t - self.delay) / self.scale) + self.offset

    def is_closed(self, t: float) -> bool:
        return self.base.is_closed((t - self.delay) / self.scale)


def line(p0, p1):
    """Minimum-jerk straight segment from p0 to p1 as a function of phase."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    return lambda s: p0 + (p1 - p0) * min_jerk(s)


def hold(p):
    """Constant point as a function of phase."""
    p = np.asarray(p, float)
    return lambda s: p


def two_fold_plans(center: tuple[float, float] = (0.52, 0.0),
                   size: tuple[float, float] = (0.3, 0.5), table: float = 0.2,
                   t_cloth: float = 0.002) -> tuple[list[GraspPlan], list]:
    """Scripts of grasp 0 (robot) and grasp 1 (operator) for two folds of an unrotated cloth.

    Fold 1 (t ≈ 0.3–3.8 s): grasp 0 takes the corner at (x max, y min), grasp 1 the one at
    (x max, y max); both carry that edge over the middle onto the x-min edge. Fold 2
    (t ≈ 6.3–10.3 s): grasp 0 takes the stacked corners at (x min, y max), grasp 1 the fold-1
    crease corner at (x centre, y max); both carry the +y edge onto the −y edge. Ends 12.5 s.

    Args:
        center: cloth centre xy [m]; size: cloth extent [m]; table: table top z [m];
        t_cloth: cloth thickness [m].

    Returns:
        (plans, checks): checks is a list of (time [s], {corner label: target xy [m]}) with
        labels as seen from the default overhead Kinect (BR = x min, y min; BL = x min,
        y max; TL = x max, y max; TR = x max, y min).
    """
    cx, cy = center
    hx, hy = 0.5 * size[0], 0.5 * size[1]
    z1 = table + 0.5 * t_cloth
    up = np.array([0, 0, 0.06])
    # Fold 1: far edge (x max) onto the near edge (x min).
    r0, r1 = np.array([cx + hx, cy - hy, z1]), np.array([cx - hx, cy - hy, z1 + t_cloth])
    o0, o1 = np.array([cx + hx, cy + hy, z1]), np.array([cx - hx, cy + hy, z1 + t_cloth])
    # Fold 2: +y edge of the doubled cloth onto its −y edge.
    z2 = z1 + t_cloth
    r2, r3 = np.array([cx - hx, cy + hy, z2]), np.array([cx - hx, cy - hy, z2 + 2 * t_cloth])
    o2, o3 = np.array([cx, cy + hy, z1 + 0.5 * t_cloth]), np.array([cx, cy - hy, z2 + 2 * t_cloth])
    plans = []
    for a0, a1, a2, a3 in ((r0, r1, r2, r3), (o0, o1, o2, o3)):
        plans.append(GraspPlan(
            segments=[(0.0, 0.4, hold(a0)),
                      (0.5, 3.5, lambda s, a0=a0, a1=a1: fold_arc(a0, a1, s)),
                      (3.9, 4.4, line(a1, a1 + up)),
                      (4.6, 5.8, line(a1 + up, a2 + up)),
                      (5.8, 6.2, line(a2 + up, a2)),
                      (6.5, 10.0, lambda s, a2=a2, a3=a3: fold_arc(a2, a3, s)),
                      (10.4, 10.9, line(a3, a3 + up)),
                      (10.9, 12.5, hold(a3 + up))],
            closed=[(0.3, 3.8), (6.3, 10.3)]))
    checks = [(4.5, {"TR": (cx - hx, cy - hy), "TL": (cx - hx, cy + hy)}),
              (12.5, {"TL": (cx - hx, cy - hy), "BL": (cx - hx, cy - hy)})]
    return plans, checks


class ScriptedGrasps(LeafSystem):
    """Kinematic grasps: outputs ``grasp_points`` (3K, W, m) and ``grasp_closed`` (K, 1.0 =
    closed) from GraspPlans as functions of time only (feeds Fabric's grasp inputs)."""

    def __init__(self, plans: list[GraspPlan]):
        super().__init__()
        self.plans = plans
        k = len(plans)
        self.points_port = self.DeclareVectorOutputPort(
            "grasp_points", 3 * k, self._points, prerequisites_of_calc={self.time_ticket()})
        self.closed_port = self.DeclareVectorOutputPort(
            "grasp_closed", k, self._closed, prerequisites_of_calc={self.time_ticket()})

    def _points(self, context, out):
        t = context.get_time()
        out.SetFromVector(np.concatenate([p.point(t) for p in self.plans]))

    def _closed(self, context, out):
        t = context.get_time()
        out.SetFromVector(np.array([1.0 if p.is_closed(t) else 0.0 for p in self.plans]))
