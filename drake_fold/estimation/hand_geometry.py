"""Hand line and operator selection: small pure functions used by the hand tracker."""

from __future__ import annotations

import numpy as np

from drake_fold.kinect_bodies import Body, JointType, TrackingState


def hand_line(p_wrist: np.ndarray, p_hand: np.ndarray) -> np.ndarray:
    """The hand line vector v = p_hand − p_wrist [m] (paper eq. 3), in the points' frame."""
    return np.asarray(p_hand, dtype=float) - np.asarray(p_wrist, dtype=float)


def hand_line_angles(v: np.ndarray) -> np.ndarray:
    """Angles of the hand line to the sensor axes (paper eqs 4–6) [rad].

    ``rot_i = arccos(v·e_i / |v|)`` in [0, π]; then, as in the original cell, the first of
    (rot_x if v_x < 0, else rot_y if v_y < 0, else rot_z if v_z < 0) is negated, so at most one
    angle carries a sign.

    Returns:
        (3,) [rot_x, rot_y, rot_z] [rad]; NaN when |v| is zero or not finite.
    """
    v = np.asarray(v, dtype=float).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n == 0.0:
        return np.full(3, np.nan)
    angles = np.arccos(np.clip(v / n, -1.0, 1.0))
    for i in range(3):
        if v[i] < 0.0:
            angles[i] = -angles[i]
            break
    return angles


def body_center(body: Body) -> np.ndarray:
    """Mean position [m] of the body's tracked (else all finite) joints; NaN if none."""
    pos = body.positions
    finite = np.all(np.isfinite(pos), axis=1)
    tracked = finite & (body.tracking != TrackingState.NotTracked)
    use = tracked if tracked.any() else finite
    if not use.any():
        return np.full(3, np.nan)
    return pos[use].mean(axis=0)


def select_operator(bodies: list[Body], point_C: np.ndarray | None, sticky_id: int | None,
                    max_distance: float) -> Body | None:
    """Choose the operator among the bodies in a frame.

    The previously chosen body (``sticky_id``) is kept while it is in view and within
    ``max_distance`` of the expected point; otherwise the body whose centre is closest to
    ``point_C`` (within ``max_distance``) is chosen. Without a point the body nearest to the
    sensor (smallest |centre|) is chosen. Bodies whose HandRight is NotTracked are only chosen
    when no other body qualifies.

    Args:
        bodies: bodies of one frame.
        point_C: expected operator position [m] in the camera frame, or None.
        sticky_id: body_id chosen before, or None.
        max_distance: acceptance radius around point_C [m].

    Returns:
        The operator body, or None.
    """
    candidates: list[tuple[float, int, Body]] = []
    for body in bodies:
        c = body_center(body)
        if not np.all(np.isfinite(c)):
            continue
        d = float(np.linalg.norm(c - point_C)) if point_C is not None else float(np.linalg.norm(c))
        if point_C is not None and d > max_distance:
            continue
        if body.body_id == sticky_id:
            return body
        hand_missing = int(body.tracking[int(JointType.HandRight)] == TrackingState.NotTracked)
        candidates.append((hand_missing, d, body))
    if not candidates:
        return None
    candidates.sort(key=lambda e: (e[0], e[1]))
    return candidates[0][2]
