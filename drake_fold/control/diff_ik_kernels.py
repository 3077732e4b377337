"""Compiled per-tick numerics of the differential IK (numba; see :mod:`drake_fold.numerics.compiled`).

:class:`~drake_fold.control.diff_ik_core.DiffIkCore` keeps the QP, its settings and its
buffers; these kernels fill the buffers with one tick's data: the desired twist
(:func:`desired_twist_into`), the joint-velocity box (:func:`velocity_box_into`) and the QP's
matrices and vectors (:func:`qp_data_into`), or all of it from the joints at once
(:func:`tick_data_into`). They write into caller-owned arrays (a compiled function's new
array costs a microsecond to hand back to Python) and return a status code.

Parameter vectors (float64), by index:

* ``limits`` (6×7): rows ``q_min``, ``q_max`` [rad], ``v_max`` [rad/s], ``a_max`` [rad/s²],
  ``a_max·h`` [rad/s], ``q_nominal`` [rad];
* ``twist_params`` (7): orientation gain [1/s], position gain [1/s], angular speed limit
  [rad/s], Cartesian speed limit [m/s] (≤ 0: none), joint 7's ``q_min``, ``q_max`` and the
  wrist-turn margin [rad];
* ``qp_params`` (5): tick ``h`` [s], damping, singular threshold, posture weight, posture gain
  [1/s].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from drake_fold.control.wrist_yaw import joint_aware_rotation_error_into
from drake_fold.numerics.compiled import JIT, _grasp
from drake_fold.numerics.compiled import fmax as _fmax
from drake_fold.numerics.compiled import fmin as _fmin

#: Status codes of the kernels.
KERNEL_OK, KERNEL_BAD_QUATERNION = 0, 1


@njit(**JIT)
def _velocity_box(q, v_prev, limits, h, lo, hi):
    hh = 2.25 * h * h
    bad = False
    for i in range(7):
        qi, vi = q[i], v_prev[i]
        q_lo, q_hi, v_max = limits[0, i], limits[1, i], limits[2, i]
        a, a_h = limits[3, i], limits[4, i]
        up = a * (-1.5 * h + math.sqrt(hh + 2.0 * _fmax(q_hi - qi, 0.0) / a))
        down = a * (-1.5 * h + math.sqrt(hh + 2.0 * _fmax(qi - q_lo, 0.0) / a))
        hi[i] = _fmin(_fmin(v_max, vi + a_h), up)
        lo[i] = _fmax(_fmax(-v_max, vi - a_h), -down)
        bad = bad or lo[i] > hi[i]
    if bad:  # a state outside the invariant: keep the box non-empty, position limits first
        for i in range(7):
            if lo[i] > hi[i]:
                v_max = limits[2, i]
                mid = _fmin(_fmax(v_prev[i], -v_max), v_max)
                lo[i] = _fmin(mid, hi[i])
                hi[i] = _fmax(mid, lo[i])


@njit("void(f8[::1], f8[::1], f8[:, ::1], f8, f8[::1], f8[::1])", **JIT)
def velocity_box_into(q, v_prev, limits, h, lo, hi):
    """Joint-velocity bounds (7 each) [rad/s] into ``lo``/``hi``; the rule of
    :meth:`~drake_fold.control.diff_ik_core.DiffIkCore.velocity_box`."""
    _velocity_box(q, v_prev, limits, h, lo, hi)


@njit("void(f8[:, ::1], f8[:, ::1], f8[::1])", **JIT)
def rotation_error_into(T, R, out):
    """Rotation vector [rad] of ``T Rᵀ`` into ``out`` (3), angle in [0, π]."""
    E = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            E[i, j] = T[i, 0] * R[j, 0] + T[i, 1] * R[j, 1] + T[i, 2] * R[j, 2]
    cos_angle = max(-1.0, min(1.0, 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)))
    angle = math.acos(cos_angle)
    ax, ay, az = E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]
    s = math.sin(angle)
    if s > 1e-6:
        k = angle / (2.0 * s)
        out[0], out[1], out[2] = ax * k, ay * k, az * k
    elif cos_angle > 0.0:  # tiny angle: first order
        out[0], out[1], out[2] = 0.5 * ax, 0.5 * ay, 0.5 * az
    else:  # angle ≈ π: the axis from the diagonal of (E + I)/2 = n nᵀ
        k = 0
        for i in range(1, 3):
            if 0.5 * (E[i, i] + 1.0) > 0.5 * (E[k, k] + 1.0):
                k = i
        d = math.sqrt(max(0.5 * (E[k, k] + 1.0), 1e-12))
        for i in range(3):
            b = 0.5 * (E[i, k] + (1.0 if i == k else 0.0))
            out[i] = b / d * angle


@njit("b1(f8[::1], f8[:, ::1])", **JIT)
def quaternion_rotation_into(quat, R):
    """Rotation of a (not necessarily unit) quaternion [w, x, y, z] into ``R``; False if it
    has no direction."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 1e-9:
        return False
    w, x, y, z = w / n, x / n, y / n, z / n
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return True


@njit(**JIT)
def _desired_twist(R, p, target, has_target, twist_ff, q_last, use_q_last, prm, V):
    for i in range(6):
        V[i] = twist_ff[i]
    if has_target:
        T = np.empty((3, 3))
        if not quaternion_rotation_into(target[3:7], T):
            return KERNEL_BAD_QUATERNION
        err = np.empty(3)
        rotation_error_into(T, R, err)
        if use_q_last:
            joint_aware_rotation_error_into(err, R[:, 2], q_last, prm[4], prm[5], prm[6])
        k_o, k_p = prm[0], prm[1]
        for i in range(3):
            V[i] += k_o * err[i]
            V[3 + i] += k_p * (target[i] - p[i])
    w_norm = math.sqrt(V[0] ** 2 + V[1] ** 2 + V[2] ** 2)
    if w_norm > prm[2]:
        scale = prm[2] / w_norm
        V[0], V[1], V[2] = V[0] * scale, V[1] * scale, V[2] * scale
    cap = prm[3]
    v_norm = math.sqrt(V[3] ** 2 + V[4] ** 2 + V[5] ** 2)
    if cap > 0.0 and v_norm > cap:
        scale = cap / v_norm
        V[3], V[4], V[5] = V[3] * scale, V[4] * scale, V[5] * scale
    return KERNEL_OK


@njit("i8(f8[:, ::1], f8[::1], f8[::1], b1, f8[::1], f8, b1, f8[::1], f8[::1])", **JIT)
def desired_twist_into(R, p, target, has_target, twist_ff, q_last, use_q_last, twist_params, V):
    """Desired grasp-point twist [ω; v] (6) [rad/s, m/s] into ``V``: feed-forward plus pose
    feedback toward ``target`` [x, y, z, qw, qx, qy, qz] (when ``has_target``), with the turn
    about the tool axis chosen for joint 7 at ``q_last`` (when ``use_q_last``), saturated."""
    return _desired_twist(R, p, target, has_target, twist_ff, q_last, use_q_last, twist_params,
                          V)


@njit(**JIT)
def _qp_data(q, v_prev, J, V, w_sqrt, limits, prm, speed_dirs, use_speed_cap, P_flat, A_flat,
             A_full, Px, qvec, lower, upper, x0, Ax):
    h, damping, thr, w_post, k_post = prm[0], prm[1], prm[2], prm[3], prm[4]
    Jw = np.empty((6, 7))
    for i in range(6):
        for j in range(7):
            Jw[i, j] = J[i, j] * w_sqrt[i]
    _, sv, Vt = np.linalg.svd(Jw)
    sigma_min = sv[5]
    lam = damping * (1.0 - (sigma_min / thr) ** 2) if sigma_min < thr else 0.0
    floor = 1e-9 * max(sv[0], 1e-12)
    rank = 0
    for s in sv:
        if s > floor:
            rank += 1
    # P = Jwᵀ Jw + w_n N (N = Vnᵀ Vn over the nullspace rows of Vᵀ), diagonal + λ
    P = np.empty((7, 7))
    N = np.empty((7, 7))
    for i in range(7):
        for j in range(7):
            acc = 0.0
            for k in range(rank, 7):
                acc += Vt[k, i] * Vt[k, j]
            N[i, j] = acc
            acc = 0.0
            for k in range(6):
                acc += Jw[k, i] * Jw[k, j]
            P[i, j] = acc + w_post * N[i, j]
        P[i, i] += lam + 1e-9
    v_post = np.empty(7)
    for i in range(7):
        v_post[i] = k_post * (limits[5, i] - q[i])
    wV = np.empty(6)
    for k in range(6):
        wV[k] = w_sqrt[k] * V[k]
    for i in range(7):
        a = 0.0
        for k in range(6):
            a += Jw[k, i] * wV[k]
        b = 0.0
        for j in range(7):
            b += N[i, j] * v_post[j]
        qvec[i] = -a - w_post * b
    _velocity_box(q, v_prev, limits, h, lower, upper)
    for i in range(7):
        x0[i] = _fmin(_fmax(v_prev[i], lower[i]), upper[i])
    for k in range(P_flat.size):
        Px[k] = P[P_flat[k] // 7, P_flat[k] % 7]
    if use_speed_cap:
        for r in range(speed_dirs.shape[0]):
            for j in range(7):
                A_full[7 + r, j] = (speed_dirs[r, 0] * J[3, j] + speed_dirs[r, 1] * J[4, j]
                                    + speed_dirs[r, 2] * J[5, j])
        for k in range(A_flat.size):
            Ax[k] = A_full[A_flat[k] // 7, A_flat[k] % 7]


_QP_SIG = ("void(f8[::1], f8[::1], f8[:, ::1], f8[::1], f8[::1], f8[:, ::1], f8[::1], "
           "f8[:, ::1], b1, i8[::1], i8[::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[::1], "
           "f8[::1], f8[::1])")


@njit(_QP_SIG, **JIT)
def qp_data_into(q, v_prev, J, V, w_sqrt, limits, qp_params, speed_dirs, use_speed_cap, P_flat,
                 A_flat, A_full, Px, qvec, lower, upper, x0, Ax):
    """The IK QP's data for joints ``q`` [rad], previous velocity ``v_prev`` [rad/s], Jacobian
    ``J`` (6×7) and twist ``V`` (6): ``P``'s upper-triangle values in osqp's order (``Px``),
    ``q`` (``qvec``), the box into ``lower[:7]``/``upper[:7]``, the warm start ``x0`` (the
    previous velocity clipped to the box) and, with the speed cap, ``A``'s values (``Ax``;
    rows 7… of ``A_full`` rewritten)."""
    _qp_data(q, v_prev, J, V, w_sqrt, limits, qp_params, speed_dirs, use_speed_cap, P_flat,
             A_flat, A_full, Px, qvec, lower, upper, x0, Ax)


_TICK_SIG = ("i8(f8[::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], b1, f8[::1], b1, f8[::1], f8[:, ::1], f8[::1], "
             "f8[::1], f8[:, ::1], b1, i8[::1], i8[::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], "
             "f8[::1], f8[::1], f8[::1], f8[:, ::1])")


@njit(_TICK_SIG, **JIT)
def tick_data_into(q, dh, grasp, v_prev, target, has_target, twist_ff, joint_aware_wrist, w_sqrt, limits,
                   twist_params, qp_params, speed_dirs, use_speed_cap, P_flat, A_flat, A_full, Px,
                   qvec, lower, upper, x0, Ax, J):
    """One tick's QP data from the joints: grasp kinematics of ``q`` (the arm's DH rows
    ``dh``, :attr:`drake_fold.kinematics.ArmSpec.dh_rows`; the grasp point ``grasp`` in the
    flange frame), :func:`desired_twist_into`
    (joint 7's turn from ``q[6]`` when ``joint_aware_wrist``) and :func:`qp_data_into`; the
    Jacobian into ``J`` (6×7).
    Returns :data:`KERNEL_OK` or :data:`KERNEL_BAD_QUATERNION` (nothing else written)."""
    R, p, Jq = _grasp(q, dh, grasp)
    V = np.empty(6)
    status = _desired_twist(R, p, target, has_target, twist_ff, q[6], joint_aware_wrist,
                            twist_params, V)
    if status != KERNEL_OK:
        return status
    J[:, :] = Jq
    _qp_data(q, v_prev, Jq, V, w_sqrt, limits, qp_params, speed_dirs, use_speed_cap, P_flat,
             A_flat, A_full, Px, qvec, lower, upper, x0, Ax)
    return KERNEL_OK
