"""Cloth corner labelling as the seed paper defines it, for any cloth pose.

The paper: the corner nearest the sensor with the lowest x is BR, then clockwise as seen from the
sensor BL, TL, TR. The original sorted the four points by camera depth, which only works for a
tilted camera (an overhead camera sees all corners at the same depth). Here the definition is
read in the sensor's *image*: project the corners onto the normalised image plane
``(u, v) = (X_C/Z_C, Y_C/Z_C)`` (X_C to the sensor's left, Y_C up), order them clockwise as seen
from the sensor (a positive turn about +Z_C, because Z_C points away from the viewer), take as
the bottom edge the edge whose mean ``v`` is lowest (nearest the sensor for a tilted camera, the
lower image edge for an overhead one) and label its first corner in that order — the one with
the smaller X_C, i.e. on the sensor's right — BR. For a rectangle (and any parallelogram) this
gives exactly the original's "two nearest, smaller x is BR" rule whenever that rule is
well-defined. At the one yaw where two edges tie for lowest (45° for a square), the edge that
comes first in the clockwise order is taken; a tiny rotation decides it either way.

Polygons with N ≠ 4 corners get labels ``P0 … P{N-1}`` in the same order (P0 = "BR").
"""

from __future__ import annotations

import numpy as np

CORNER_LABELS: tuple[str, ...] = ("BR", "BL", "TL", "TR")


def corner_labels(n: int) -> tuple[str, ...]:
    """Labels of an n-corner cloth: the paper's four for n = 4, else ``P0 … P{n-1}``."""
    if n == 4:
        return CORNER_LABELS
    return tuple(f"P{i}" for i in range(n))


def as_pose_matrix(X: object) -> np.ndarray:
    """A 4×4 homogeneous matrix from a 4×4 array or a pydrake ``RigidTransform``."""
    if hasattr(X, "GetAsMatrix4"):
        return np.asarray(X.GetAsMatrix4(), dtype=float)
    M = np.asarray(X, dtype=float)
    if M.shape != (4, 4):
        raise ValueError(f"expected a 4x4 pose, got shape {M.shape}")
    return M


def camera_pose_from_rpy(position: list[float], rpy_deg: list[float]) -> np.ndarray:
    """X_WC (4×4) from ``CellConfig.kinect_position`` [m] and ``kinect_rpy_deg`` (R = Rz·Ry·Rx) [deg]."""
    r, p, y = np.deg2rad(np.asarray(rpy_deg, dtype=float))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    X = np.eye(4)
    X[:3, :3] = Rz @ Ry @ Rx
    X[:3, 3] = np.asarray(position, dtype=float)
    return X


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z component of the cross product of 2-D vectors (broadcasts)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def signed_area(poly_xy: np.ndarray) -> float:
    """Signed area of a polygon [m²] (> 0 when counter-clockwise in its own axes)."""
    p = np.asarray(poly_xy, dtype=float)
    return 0.5 * float(np.sum(cross2(p, np.roll(p, -1, axis=0))))


def is_convex(poly_xy: np.ndarray, tol: float = 1e-12) -> bool:
    """True if the polygon (any orientation, no repeated points) is strictly convex."""
    p = np.asarray(poly_xy, dtype=float)
    if len(p) < 3:
        return False
    e = np.roll(p, -1, axis=0) - p
    turns = cross2(e, np.roll(e, -1, axis=0))
    return bool(np.all(turns > tol) or np.all(turns < -tol))


def convex_hull_xy(points_xy: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Indices of the convex hull of 2-D points, counter-clockwise, collinear points dropped."""
    p = np.asarray(points_xy, dtype=float)
    order = sorted(range(len(p)), key=lambda i: (p[i, 0], p[i, 1]))

    def half(seq: list[int]) -> list[int]:
        out: list[int] = []
        for i in seq:
            while len(out) >= 2 and cross2(p[out[-1]] - p[out[-2]], p[i] - p[out[-2]]) <= tol:
                out.pop()
            out.append(i)
        return out

    lower, upper = half(order), half(order[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=int)


def _angular_order(uv: np.ndarray) -> np.ndarray:
    """Indices ordering 2-D points by angle about their centroid, counter-clockwise."""
    d = uv - uv.mean(axis=0)
    return np.argsort(np.arctan2(d[:, 1], d[:, 0]), kind="stable")


def label_order_image(uv: np.ndarray) -> np.ndarray:
    """Permutation that puts image-plane corners into label order [BR, BL, TL, TR, …].

    Args:
        uv: (N, 2) normalised image coordinates (X_C/Z_C, Y_C/Z_C) of a convex polygon's corners.

    Returns:
        (N,) indices into ``uv``: element k is the corner that gets label k.

    Raises:
        ValueError: fewer than 3 corners, non-finite values, or not a convex polygon.
    """
    uv = np.asarray(uv, dtype=float)
    if uv.ndim != 2 or uv.shape[1] != 2 or len(uv) < 3:
        raise ValueError(f"need (N>=3, 2) image points, got shape {uv.shape}")
    if not np.all(np.isfinite(uv)):
        raise ValueError("corner coordinates must be finite")
    order = _angular_order(uv)
    if not is_convex(uv[order]):
        raise ValueError("the corners do not form a convex polygon")
    v = uv[order, 1]
    edge_mean_v = 0.5 * (v + np.roll(v, -1))
    start = int(np.argmin(edge_mean_v + 1e-12 * np.arange(len(v))))
    return np.roll(order, -start)


def label_corners_camera(p_C: np.ndarray) -> np.ndarray:
    """Camera-frame corners in label order [BR, BL, TL, TR] (or P0…, for N ≠ 4).

    Args:
        p_C: (N, 3) corner positions in the Kinect frame C [m], all in front of it (Z_C > 0).

    Returns:
        (N,) permutation: ``p_C[perm]`` is in label order.

    Raises:
        ValueError: a corner behind the sensor, non-finite input, or a non-convex outline.
    """
    p = np.asarray(p_C, dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(p)):
        raise ValueError("corner coordinates must be finite")
    if np.any(p[:, 2] <= 1e-6):
        raise ValueError("every corner must be in front of the sensor (Z_C > 0)")
    return label_order_image(p[:, :2] / p[:, 2:3])


def label_corners_world(p_W: np.ndarray, X_WC: object) -> np.ndarray:
    """World-frame corners in label order as seen by the sensor at pose X_WC.

    Args:
        p_W: (N, 3) corners in W [m] (any order).
        X_WC: camera pose (4×4 or RigidTransform).

    Returns:
        (N,) permutation: ``p_W[perm]`` is in label order.
    """
    X = as_pose_matrix(X_WC)
    p = np.asarray(p_W, dtype=float).reshape(-1, 3)
    p_C = (p - X[:3, 3]) @ X[:3, :3]  # R_CW · (p_W − p_WC), row-wise
    return label_corners_camera(p_C)


def cloth_corner_problem(p_W: np.ndarray, min_edge: float = 0.02,
                         max_tilt: float = 0.05) -> str | None:
    """Why a set of cloth corners is unusable, or None if it is fine.

    Checks: finite, at least 3 corners, convex in the table plane (W xy), every edge at least
    ``min_edge`` long, and all corners within ``max_tilt`` of their mean height (a flat cloth).
    """
    p = np.asarray(p_W, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 3:
        return f"expected (N>=3, 3) corners, got shape {p.shape}"
    if not np.all(np.isfinite(p)):
        return "corner coordinates are not finite"
    xy = p[:, :2]
    order = _angular_order(xy)
    if not is_convex(xy[order]):
        return "corners do not form a convex polygon in the table plane"
    edges = np.linalg.norm(np.roll(xy[order], -1, axis=0) - xy[order], axis=1)
    if float(edges.min()) < min_edge:
        return f"an edge is only {edges.min():.3f} m long (< {min_edge} m)"
    if float(np.ptp(p[:, 2])) > max_tilt:
        return f"corner heights differ by {np.ptp(p[:, 2]):.3f} m (> {max_tilt} m): cloth not flat"
    return None
