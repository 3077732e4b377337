"""The paper's decision model: which corner the robot takes and where the fold goes.

Given the labelled cloth corners, the corner the operator grabbed and the operator's hand line
(wrist → hand), all in W:

1. the two cloth edges through the grabbed corner are the candidates; the one most parallel to
   the hand line (smallest angle between the *lines*, 0…90°) is the *held edge*;
2. the robot starts at the held edge's other end — always adjacent to the operator's corner,
   never diagonal;
3. the fold carries the held edge across the cloth, along the held edge's inward normal in the
   table plane (``fold_axis``, the direction of motion), onto the opposite side; the fold line
   is parallel to the held edge, half-way across the cloth's extent along ``fold_axis``;
4. each partner's end point is the mirror image of their start corner in the fold line: for a
   rectangle the robot ends at the corner diagonal to the operator's start corner and the
   operator at their other neighbour (the original's table, seed-system-facts.md §4.3).

Beyond the paper, the same rules work for any convex polygonal cloth (N ≥ 3 corners): the two
edges through the grabbed vertex are the candidates, the fold line is half-way across the
polygon's extent normal to the held edge, the end points are mirror images (they need not be
vertices: then their label is None). The outline after the fold (for the second fold) is the
convex hull of the far part and the mirrored near part — exact for rectangles and for every
shape symmetric about the fold line, an outer bound otherwise.

The table plane is W's xy plane (the table is horizontal); heights are carried along unchanged.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_fold.decision.corners import (
    convex_hull_xy,
    corner_labels,
    label_corners_world,
)

#: A hand line shorter than this in the table plane gives no direction [m].
MIN_HAND_LINE = 1e-3


@dataclasses.dataclass(frozen=True)
class FoldPlan:
    """One fold: who holds what, where each partner ends, where the cloth folds (W, metres).

    Attributes:
        human_corner_label, human_corner_W: the operator's grabbed corner.
        robot_start_label, robot_start_W: the robot's corner (other end of the held edge).
        robot_end_label, robot_end_W: where the robot's corner goes (label None if not a vertex).
        human_end_label, human_end_W: where the operator's corner goes.
        held_edge_length: length of the held edge [m].
        fold_axis_W: unit vector in the table plane, the direction in which the held edge moves.
        fold_line_W: (2, 3) the fold line's ends on the cloth outline, operator's side first.
        hand_edge_angle: angle between the hand line and the held edge [rad] (0…π/2).
        other_edge_angle: angle between the hand line and the other edge [rad].
        corners_W: (N, 3) the labelled corners the plan was made on.
        labels: their labels.
        tool_tilt_wxyz: the gripper's rotation relative to straight down at the grasp's
            heading for this fold (quaternion w, x, y, z; identity: straight down), from the
            reachability check (:mod:`drake_fold.control.reach`).
    """

    human_corner_label: str
    human_corner_W: np.ndarray
    robot_start_label: str
    robot_start_W: np.ndarray
    robot_end_label: str | None
    robot_end_W: np.ndarray
    human_end_label: str | None
    human_end_W: np.ndarray
    held_edge_length: float
    fold_axis_W: np.ndarray
    fold_line_W: np.ndarray
    hand_edge_angle: float
    other_edge_angle: float
    corners_W: np.ndarray
    labels: tuple[str, ...]
    tool_tilt_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    @property
    def fold_depth(self) -> float:
        """Distance from the held edge to the fold line [m]."""
        return float((self.fold_line_W[0] - self.human_corner_W)[:2] @ self.fold_axis_W[:2])

    def describe(self) -> str:
        """One line for logs."""
        return (f"human {self.human_corner_label}, held edge {self.human_corner_label}-"
                f"{self.robot_start_label} ({np.degrees(self.hand_edge_angle):.0f}° to the hand vs "
                f"{np.degrees(self.other_edge_angle):.0f}°), robot {self.robot_start_label}→"
                f"{self.robot_end_label}, human →{self.human_end_label}")


def line_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between the lines along 2-D vectors a and b [rad], in [0, π/2]."""
    cross = abs(float(a[0] * b[1] - a[1] * b[0]))
    return float(np.arctan2(cross, abs(float(a @ b))))


def _match_label(p: np.ndarray, corners: np.ndarray, labels: tuple[str, ...],
                 tol: float) -> str | None:
    d = np.linalg.norm(corners[:, :2] - p[:2], axis=1)
    i = int(np.argmin(d))
    return labels[i] if d[i] <= tol else None


def plan_fold(corners_W: np.ndarray, grabbed: int, hand_line_W: np.ndarray,
              labels: tuple[str, ...] | None = None, other_edge: bool = False) -> FoldPlan:
    """The fold plan for a grabbed corner and a hand line.

    Args:
        corners_W: (N, 3) cloth corners in W [m], in label order (a convex polygon, either turn).
        grabbed: index of the operator's corner in ``corners_W``.
        hand_line_W: wrist → hand vector in W (only its table-plane part is used).
        labels: corner labels (default: :func:`corner_labels`).
        other_edge: hold the grabbed corner's other edge (the fold the other way), not the one
            closer to the hand line's direction.

    Raises:
        ValueError: bad index, degenerate polygon, or a hand line with no table-plane direction.
    """
    P = np.asarray(corners_W, dtype=float).reshape(-1, 3)
    n = len(P)
    labels = tuple(labels) if labels is not None else corner_labels(n)
    if n < 3 or len(labels) != n:
        raise ValueError(f"need >= 3 corners with one label each, got {n} / {len(labels)}")
    if not 0 <= grabbed < n:
        raise ValueError(f"grabbed corner index {grabbed} out of range 0..{n - 1}")
    h = np.asarray(hand_line_W, dtype=float).reshape(3)[:2]
    if not np.all(np.isfinite(h)) or np.linalg.norm(h) < MIN_HAND_LINE:
        raise ValueError("the hand line has no direction in the table plane")
    H = P[grabbed]
    i_prev, i_next = (grabbed - 1) % n, (grabbed + 1) % n
    e_prev, e_next = (P[i_prev] - H)[:2], (P[i_next] - H)[:2]
    if min(np.linalg.norm(e_prev), np.linalg.norm(e_next)) < 1e-6:
        raise ValueError("degenerate cloth edge at the grabbed corner")
    a_prev, a_next = line_angle(h, e_prev), line_angle(h, e_next)
    take_next = (a_next <= a_prev) != other_edge
    i_robot, held, a_held, a_other = (
        (i_next, e_next, a_next, a_prev) if take_next else (i_prev, e_prev, a_prev, a_next))
    m = np.array([-held[1], held[0]]) / np.linalg.norm(held)
    depth = (P[:, :2] - H[:2]) @ m
    if depth.sum() < 0:
        m, depth = -m, -depth
    d_far = float(depth.max())
    if d_far < 1e-6:
        raise ValueError("degenerate cloth: no extent across the held edge")
    d_fold = 0.5 * d_far

    def mirror(p: np.ndarray) -> np.ndarray:
        q = p.copy()
        q[:2] = p[:2] + 2.0 * (d_fold - float((p[:2] - H[:2]) @ m)) * m
        return q

    robot_end, human_end = mirror(P[i_robot]), mirror(H)
    tol = 0.01 * float(np.linalg.norm(held))
    fold_line = _line_cuts(P, H, m, d_fold, held)
    return FoldPlan(
        human_corner_label=labels[grabbed], human_corner_W=H.copy(),
        robot_start_label=labels[i_robot], robot_start_W=P[i_robot].copy(),
        robot_end_label=_match_label(robot_end, P, labels, tol), robot_end_W=robot_end,
        human_end_label=_match_label(human_end, P, labels, tol), human_end_W=human_end,
        held_edge_length=float(np.linalg.norm(held)),
        fold_axis_W=np.array([m[0], m[1], 0.0]), fold_line_W=fold_line,
        hand_edge_angle=a_held, other_edge_angle=a_other, corners_W=P.copy(), labels=labels)


def _line_cuts(P: np.ndarray, H: np.ndarray, m: np.ndarray, d: float,
               held: np.ndarray) -> np.ndarray:
    """The two points where the line {(p − H)·m = d} crosses the polygon outline."""
    depth = (P[:, :2] - H[:2]) @ m
    cuts = []
    for i in range(len(P)):
        j = (i + 1) % len(P)
        a, b = depth[i] - d, depth[j] - d
        if a == 0.0:
            cuts.append(P[i].copy())
        elif a * b < 0.0:
            s = a / (a - b)
            cuts.append(P[i] + s * (P[j] - P[i]))
    cuts = np.array(cuts)
    along = (cuts[:, :2] - H[:2]) @ held
    return cuts[[int(np.argmin(along)), int(np.argmax(along))]]


def folded_outline(plan: FoldPlan) -> np.ndarray:
    """The cloth outline after the fold, in W (unordered; convex hull, see module docstring)."""
    P = plan.corners_W
    H, m = plan.human_corner_W, plan.fold_axis_W[:2]
    d_fold = plan.fold_depth
    depth = (P[:, :2] - H[:2]) @ m
    pts = [plan.fold_line_W[0], plan.fold_line_W[1]]
    for p, dp in zip(P, depth, strict=True):
        q = p.copy()
        if dp < d_fold:
            q[:2] = p[:2] + 2.0 * (d_fold - dp) * m
        pts.append(q)
    pts = np.array(pts)
    return pts[convex_hull_xy(pts[:, :2], tol=1e-6 * plan.held_edge_length ** 2)]


def folded_corners(plan: FoldPlan, X_WC: object) -> np.ndarray:
    """The folded cloth's corners in label order as seen from the sensor at X_WC."""
    outline = folded_outline(plan)
    return outline[label_corners_world(outline, X_WC)]


def second_fold_plan(plan: FoldPlan, X_WC: object, grabbed: int,
                     hand_line_W: np.ndarray) -> FoldPlan:
    """The plan for the next fold on the cloth as fold ``plan`` leaves it (fold geometry)."""
    return plan_fold(folded_corners(plan, X_WC), grabbed, hand_line_W)


def corner_set_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest corner-to-corner distance in the table plane after the best cyclic match [m]."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return float("inf")
    return min(float(np.max(np.linalg.norm(np.roll(b, k, axis=0)[:, :2] - a[:, :2], axis=1)))
               for k in range(len(b)))


def corner_set_shape_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference of the four side lengths and two diagonals of two quadrilaterals
    (table plane) after the best cyclic match [m]: zero for the same shape anywhere on the table.
    """
    a, b = np.asarray(a, dtype=float)[:, :2], np.asarray(b, dtype=float)[:, :2]
    if a.shape != b.shape or len(a) != 4:
        return float("inf")

    def lengths(c: np.ndarray) -> np.ndarray:
        sides = np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)
        diagonals = np.linalg.norm(c[2:] - c[:2], axis=1)
        return np.concatenate([sides, diagonals])

    la = lengths(a)
    return min(float(np.max(np.abs(lengths(np.roll(b, k, axis=0)) - la))) for k in range(4))


def choose_refold_corners(detected_W: np.ndarray | None, predicted_W: np.ndarray,
                          previous_W: np.ndarray, tolerance: float,
                          max_slide: float = 0.0) -> tuple[np.ndarray, str]:
    """Corners to plan the next fold on: re-detected by the camera if they are credible, else
    the fold geometry.

    A detection is credible when it lies within ``tolerance`` of the fold geometry, or when the
    cloth slid during the fold: the detected quadrilateral has the predicted shape (sides and
    diagonals within ``tolerance``) and lies at most ``max_slide`` away.

    Args:
        detected_W: the camera's current labelled corners (or None / invalid).
        predicted_W: the corners computed from the fold geometry (:func:`folded_corners`).
        previous_W: the corners before the fold (an unchanged detection is stale).
        tolerance: re-detected corners must match the prediction within this [m].
        max_slide: largest slide of a correctly shaped detection that is still believed [m]
            (0: never believe a detection away from the geometry).

    Returns:
        (corners, reason) — reason says which source was used and why.
    """
    if detected_W is None:
        return predicted_W, "no camera corners; using the fold geometry"
    det = np.asarray(detected_W, dtype=float)
    if det.shape == previous_W.shape and corner_set_distance(det, previous_W) < 0.25 * tolerance:
        return predicted_W, "camera corners unchanged since the fold; using the fold geometry"
    err = corner_set_distance(det, predicted_W)
    if err <= tolerance:
        return det, f"re-detected corners agree with the fold geometry ({err:.3f} m); using them"
    shape_err = corner_set_shape_distance(det, predicted_W)
    if err <= max_slide and shape_err <= tolerance:
        return det, (f"the cloth slid {err:.3f} m during the fold (re-detected shape matches "
                     f"within {shape_err:.3f} m); using the re-detected corners")
    return predicted_W, (f"re-detected corners differ from the fold geometry by {err:.3f} m "
                         f"(shape by {shape_err:.3f} m); using the fold geometry")
