"""Pure-numpy kinematics of the KUKA LWR IV+ from its standard DH table.

This is the reference that ``models/lwr/lwr.sdf`` is generated from and tested against, and a
fast forward-kinematics/Jacobian for numeric cores that must not depend on a MultibodyPlant.

DH convention (standard, Craig's "distal"): ``T_{i-1,i} = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.
The base frame is ``lwr_link_0`` (= world ``W`` in the default cell), the last frame is the
flange ``lwr_flange``.
"""

from __future__ import annotations

import numpy as np

#: DH link offsets d_i [m].
DH_D = np.array([0.3105, 0.0, 0.4, 0.0, 0.39, 0.0, 0.078])
#: DH twists alpha_i [rad].
DH_ALPHA = np.array([np.pi / 2, -np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, 0.0])
#: DH link lengths a_i [m] (all zero for the LWR).
DH_A = np.zeros(7)

#: Joint position limits [rad] (±170° on joints 1,3,5,7; ±120° on 2,4,6).
Q_MAX = np.deg2rad([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0])
Q_MIN = -Q_MAX
#: Joint velocity limits [rad/s] (KUKA LWR 4+ datasheet: 110,110,128,128,204,184,184 °/s).
V_MAX = np.deg2rad([110.0, 110.0, 128.0, 128.0, 204.0, 184.0, 184.0])
#: Joint torque limits [N·m] (KUKA LWR 4+ datasheet: 176,176,100,100,100,38,38 N·m).
EFFORT_MAX = np.array([176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0])

NUM_JOINTS = 7


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Homogeneous transform (4×4) of one standard-DH link [m, rad]."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def link_frames(q: np.ndarray) -> list[np.ndarray]:
    """Poses X_0i (4×4) of the DH frames 0..7 in the base frame, for joints q [rad]."""
    q = np.asarray(q, dtype=float).reshape(NUM_JOINTS)
    frames = [np.eye(4)]
    for i in range(NUM_JOINTS):
        frames.append(frames[-1] @ dh_transform(q[i], DH_D[i], DH_A[i], DH_ALPHA[i]))
    return frames


def forward_kinematics(q: np.ndarray) -> np.ndarray:
    """Flange pose X_0F (4×4) in the base frame for joints q [rad]; translation in metres."""
    return link_frames(q)[-1]




#: The last few results of :func:`scalar_chain` by joint bytes: one control period asks for
#: the chain of the same two or three joint vectors (measured, commanded) from several systems
#: (pose output, F/T compensation, IK, safety). A memo of a pure function, not state.
_CHAIN_MEMO: dict[bytes, tuple] = {}
_CHAIN_MEMO_SIZE = 4


def scalar_chain(q) -> tuple[tuple[float, ...], tuple[float, float, float], tuple[tuple, ...]]:
    """The DH chain with scalar math, compiled (~100× faster than :func:`link_frames` for one q).

    Uses that every ``a_i`` is zero and every ``alpha_i`` a multiple of π/2. The results for
    the last :data:`_CHAIN_MEMO_SIZE` joint vectors are remembered (all immutable tuples).

    Args:
        q: joint angles (7) [rad].

    Returns:
        ``(R, p, axes)``: the flange rotation row-major (9 floats), the flange origin (3) [m],
        and for each joint i the base-frame ``(z_i, o_i)`` of DH frame i (6 floats: its z axis
        and origin [m]), as the Jacobian needs them.
    """
    return memoized(_CHAIN_MEMO, _CHAIN_MEMO_SIZE, q, _scalar_chain)


def memoized(memo: dict, size: int, q, compute):
    """``compute(q)`` for joints ``q`` (or any short tuple of numbers), from ``memo`` (keyed by
    the bytes of ``q`` as a float array) when there; the memo keeps the last ``size`` results
    (the oldest is dropped first)."""
    key = np.asarray(q, dtype=float).tobytes()
    hit = memo.get(key)
    if hit is None:
        hit = compute(q)
        if len(memo) >= size:
            del memo[next(iter(memo))]
        memo[key] = hit
    return hit


def _scalar_chain(q) -> tuple[tuple[float, ...], tuple[float, float, float], tuple[tuple, ...]]:
    """:func:`scalar_chain` without the memo (the compiled chain,
    :func:`drake_fold.compiled.chain_arrays`, as tuples)."""
    R, p, axes = _compiled.chain_arrays(q)
    return tuple(R.ravel().tolist()), tuple(p.tolist()), tuple(map(tuple, axes.tolist()))


def flange_pose(q) -> tuple[np.ndarray, np.ndarray]:
    """Flange rotation R_0F (3×3) and origin p_0F (3) [m] for joints q [rad] (the compiled
    scalar chain; equal to :func:`forward_kinematics`); new arrays."""
    R, p, _ = _compiled.chain_arrays(q)
    return R, p


def geometric_jacobian(q: np.ndarray) -> np.ndarray:
    """Spatial Jacobian (6×7) of the flange origin, rows [ω; v], expressed in the base frame.

    ``[ω_0F; v_0F] = J(q) q̇`` with ω in rad/s and v in m/s.
    """
    frames = link_frames(q)
    p_end = frames[-1][:3, 3]
    J = np.zeros((6, NUM_JOINTS))
    for i in range(NUM_JOINTS):
        z = frames[i][:3, 2]
        p = frames[i][:3, 3]
        J[:3, i] = z
        J[3:, i] = np.cross(z, p_end - p)
    return J

#: Frame ``ft_sensor`` (measurement origin of the ATI Gamma) in the flange frame [m]: the
#: sensor is 33.3 mm tall and mounted coaxially, same orientation as the flange.
P_F_SENSOR = np.array([0.0, 0.0, 0.0333])
#: Frame ``gripper_grasp_point`` (the pinch point, 1 cm inside the tip of the fixed finger 3,
#: which slides under the cloth corner) in the flange frame [m]; same orientation as the
#: flange (z out of the palm).
P_F_GRASP = np.array([0.0, 0.0, 0.2263])


def grasp_point_pose(q: np.ndarray) -> np.ndarray:
    """Pose X_0G (4×4) of the gripper grasp point in the base frame for joints q [rad]."""
    X = forward_kinematics(q).copy()
    X[:3, 3] = X[:3, 3] + X[:3, :3] @ P_F_GRASP
    return X


def grasp_point_jacobian(q: np.ndarray) -> np.ndarray:
    """Spatial Jacobian (6×7, rows [ω; v], base frame) of the gripper grasp point."""
    J = geometric_jacobian(q)
    R = forward_kinematics(q)[:3, :3]
    r = R @ P_F_GRASP
    J_out = J.copy()
    J_out[3:, :] = J[3:, :] + np.cross(J[:3, :].T, r).T
    return J_out


# The compiled chain (imported last: drake_fold.compiled reads this module's DH table).
from drake_fold import compiled as _compiled  # noqa: E402
