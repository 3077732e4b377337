"""Synthesis of a plausible 25-joint Kinect skeleton from the operator's right-hand pinch point.

Pure numpy. Frames: world ``W`` (z up). The person stands with the feet at ``p_WF`` and faces
``forward`` (a horizontal unit vector; the default operator faces −x, so the right side is +y).
Segment lengths are fractions of the body height (Drillis & Contini anthropometry). The person side-steps along the table toward targets far
to the left of the right shoulder (``STEP_*``); the torso
pitches forward about SpineBase just enough for the right arm to reach the wrist target
(bisection), and yaws a quarter of the way toward it; the right arm is a two-link chain solved
analytically with the elbow down and out; the left arm hangs.

Right-hand joints relative to the pinch point ``g`` (``u`` the horizontal hand-line direction,
``s = z × u`` its left side, ``z`` up):
``HandRight = g − 0.05 u + 0.03 z``, ``WristRight = HandRight − 0.07 u + 0.02 z``,
``HandTipRight = g + 0.02 u + 0.01 z``, ``ThumbRight = g − 0.01 u + 0.03 s``. So the hand line
``HandRight − WristRight`` projected on the table is along ``u`` (the convention the decision
model uses).
"""

from __future__ import annotations

import math

import numpy as np

from drake_fold.kinect_bodies import NUM_JOINTS, JointType

J = JointType
Z = np.array([0.0, 0.0, 1.0])
#: Segment lengths as fractions of body height.
UPPER_ARM, FOREARM = 0.186, 0.146
HIP_HEIGHT, KNEE_HEIGHT, ANKLE_HEIGHT = 0.53, 0.285, 0.039
SPINE_MID, SPINE_SHOULDER, NECK, HEAD = 0.12, 0.28, 0.31, 0.39  # above SpineBase, along torso
SHOULDER_HALF_WIDTH, HIP_HALF_WIDTH = 0.13, 0.095
MAX_LEAN = np.radians(75.0)
FACING_MINUS_X = np.array([-1.0, 0.0, 0.0])
#: Side step: the feet move along the person's right axis by STEP_GAIN × (lateral wrist offset
#: from the right shoulder beyond STEP_DEADBAND), at most MAX_STEP [m].
STEP_GAIN, STEP_DEADBAND, MAX_STEP = 0.8, 0.10, 0.45


def hand_joints(g: np.ndarray, u: np.ndarray) -> dict[int, np.ndarray]:
    """Right-hand joints around the pinch point ``g`` [m] with hand-line direction ``u``."""
    u = np.array([u[0], u[1], 0.0], float)
    n = np.linalg.norm(u)
    u = u / n if n > 1e-9 else np.array([-1.0, 0.0, 0.0])
    s = np.cross(Z, u)
    hand = g - 0.05 * u + 0.03 * Z
    return {
        J.HandRight: hand,
        J.WristRight: hand - 0.07 * u + 0.02 * Z,
        J.HandTipRight: g + 0.02 * u + 0.01 * Z,
        J.ThumbRight: g - 0.01 * u + 0.03 * s,
    }


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def two_link_elbow(S: np.ndarray, W: np.ndarray, a: float, b: float,
                   pole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow of a two-link arm (upper arm ``a``, forearm ``b`` [m]) from shoulder ``S`` to wrist
    target ``W``, bent toward ``pole``. Returns (elbow, wrist reached); the wrist falls short of
    ``W`` along the line when out of reach."""
    d_vec = W - S
    d = float(np.linalg.norm(d_vec))
    e = d_vec / d if d > 1e-9 else -Z
    d_eff = float(np.clip(d, abs(a - b) + 1e-6, (a + b) * (1 - 1e-6)))
    cos_alpha = (a * a + d_eff * d_eff - b * b) / (2 * a * d_eff)
    alpha = np.arccos(np.clip(cos_alpha, -1.0, 1.0))
    n = pole - (pole @ e) * e
    nn = np.linalg.norm(n)
    n = n / nn if nn > 1e-9 else np.cross(e, Z if abs(e[2]) < 0.9 else np.array([1.0, 0, 0]))
    elbow = S + a * (np.cos(alpha) * e + np.sin(alpha) * n)
    return elbow, S + d_eff * e


def synthesize_body(g_W: np.ndarray, u_W: np.ndarray, p_WF: np.ndarray, height: float,
                    forward: np.ndarray = FACING_MINUS_X) -> np.ndarray:
    """All 25 joint positions [m] in W for a person whose right-hand pinch point is ``g_W``.

    Args:
        g_W: (3,) right-hand pinch point [m].
        u_W: (3,) hand-line direction (horizontal part used).
        p_WF: (3,) feet position (floor point between the feet) [m].
        height: body height [m].
        forward: horizontal facing direction.

    Returns:
        (25, 3) joint positions in Kinect joint order.
    """
    H = float(height)
    f = np.array([forward[0], forward[1], 0.0])
    f /= np.linalg.norm(f)
    left = np.cross(Z, f)  # facing f with z up: the left side
    P = np.zeros((NUM_JOINTS, 3))
    hj = hand_joints(np.asarray(g_W, float), np.asarray(u_W, float))
    # Side-step along the table toward a target far to the left of the right shoulder.
    d = (hj[J.WristRight] - np.asarray(p_WF, float)) @ (-left) - SHOULDER_HALF_WIDTH * H
    step = np.clip(STEP_GAIN * np.sign(d) * max(abs(d) - STEP_DEADBAND, 0.0), -MAX_STEP, MAX_STEP)
    p_WF = np.asarray(p_WF, float) - step * left
    base = p_WF + HIP_HEIGHT * H * Z
    to_target = hj[J.WristRight] - base
    yaw = 0.25 * np.arctan2(to_target @ (-left), max(to_target @ f, 1e-3))
    R_yaw = _rot(Z, -yaw)  # turn toward the target (right side = -left)
    f_t, l_t = R_yaw @ f, R_yaw @ left
    a, b = UPPER_ARM * H, FOREARM * H

    # Pitching the torso forward by `lean` about the (horizontal, unit) left axis l_t turns
    # Z into up(lean) = cos(lean) Z + sin(lean) (l_t x Z) (Rodrigues with l_t . Z = 0), so the
    # right shoulder's distance to the wrist target is a scalar function of the lean.
    ahead = np.cross(l_t, Z)
    torso = SPINE_SHOULDER * H
    D = hj[J.WristRight] - (base - SHOULDER_HALF_WIDTH * H * l_t - 0.01 * H * Z)
    dd, dz, da = float(D @ D), float(D[2]), float(D @ ahead)

    def shoulder_to_wrist(lean: float) -> float:
        return math.sqrt(max(dd - 2.0 * torso * (math.cos(lean) * dz + math.sin(lean) * da)
                             + torso * torso, 0.0))

    reach = 0.95 * (a + b)
    lo, hi = 0.0, MAX_LEAN
    if shoulder_to_wrist(0.0) > reach:
        for _ in range(18):  # 75° / 2^18: far below a millimetre at the hand
            mid = 0.5 * (lo + hi)
            if shoulder_to_wrist(mid) > reach:
                lo = mid
            else:
                hi = mid
        lean = hi
    else:
        lean = 0.0
    up = math.cos(lean) * Z + math.sin(lean) * ahead
    P[J.SpineBase] = base
    P[J.SpineMid] = base + SPINE_MID * H * up
    P[J.SpineShoulder] = base + SPINE_SHOULDER * H * up
    P[J.Neck] = base + NECK * H * up
    P[J.Head] = base + HEAD * H * up
    for side, sign in ((("ShoulderLeft", "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft"), 1.0),
                       (("ShoulderRight", "HipRight", "KneeRight", "AnkleRight", "FootRight"),
                        -1.0)):
        sh, hip, knee, ankle, foot = (J[n] for n in side)
        P[sh] = P[J.SpineShoulder] + sign * SHOULDER_HALF_WIDTH * H * l_t - 0.01 * H * Z
        P[hip] = base + sign * HIP_HALF_WIDTH * H * left - 0.02 * H * Z
        foot_xy = np.asarray(p_WF, float) + sign * HIP_HALF_WIDTH * H * left
        P[knee] = foot_xy + KNEE_HEIGHT * H * Z + 0.01 * H * f
        P[ankle] = foot_xy + ANKLE_HEIGHT * H * Z
        P[foot] = foot_xy + 0.08 * H * f + 0.01 * Z
    # Right arm to the hand.
    elbow, wrist = two_link_elbow(P[J.ShoulderRight], hj[J.WristRight], a, b,
                                  pole=-Z - 0.6 * l_t)
    shift = wrist - hj[J.WristRight]  # zero when reachable
    P[J.ElbowRight] = elbow
    for j, p in hj.items():
        P[j] = p + shift
    # Left arm hangs slightly forward, relaxed.
    sl = P[J.ShoulderLeft]
    P[J.ElbowLeft] = sl - a * Z + 0.03 * H * f_t + 0.01 * H * l_t
    P[J.WristLeft] = P[J.ElbowLeft] - 0.9 * b * Z + 0.25 * b * f_t
    P[J.HandLeft] = P[J.WristLeft] - 0.05 * Z + 0.02 * f_t
    P[J.HandTipLeft] = P[J.HandLeft] - 0.06 * Z + 0.02 * f_t
    P[J.ThumbLeft] = P[J.HandLeft] - 0.03 * Z + 0.03 * f_t - 0.02 * l_t
    return P


def rest_pinch_point(p_WF: np.ndarray, height: float,
                     forward: np.ndarray = FACING_MINUS_X) -> np.ndarray:
    """Pinch point [m] of the right hand at rest: beside the hip, slightly forward."""
    f = np.array([forward[0], forward[1], 0.0])
    f /= np.linalg.norm(f)
    right = -np.cross(Z, f)
    return (np.asarray(p_WF, float) + 0.47 * height * Z + 0.11 * height * right
            + 0.10 * height * f)
