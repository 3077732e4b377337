"""The controller's per-tick small-matrix numerics, compiled with numba (LLVM) on first import.

A control period runs dozens of operations on 3-, 6- and 7-vectors and 6×7 matrices; in
Python each costs a microsecond of interpreter and NumPy dispatch, many times its arithmetic.
The kernels here do the same arithmetic compiled, in the same operation order as the scalar
Python they replaced, so their results are the same floats (``math`` functions and numba's
both call the C library; numba does not contract or reorder floating-point operations unless
asked to, and nothing here asks).

Every kernel has an explicit signature, so it is compiled (or loaded from numba's cache in
``__pycache__``) when this module is imported, never inside a control period. Set
``NUMBA_DISABLE_JIT=1`` to run them as plain Python (for a debugger).

Kernels:

* :func:`chain_arrays`: a 7-joint DH chain (flange pose, joint axes and origins);
* :func:`grasp_kinematics_arrays`: a point fixed in the flange frame: its pose and 6×7
  Jacobian;

(:mod:`drake_fold.kinematics` calls them with an arm's DH table and the grasp point);
* the differential IK's per-tick QP data, in :mod:`drake_fold.control.diff_ik_kernels`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: numba's options for every kernel: compiled once and cached; no fast-math (IEEE order kept).
JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")

def as_f64(a) -> np.ndarray:
    """``a`` as a C-contiguous, writable float64 array for a kernel argument (``a`` itself when
    it already is one; numba types read-only and strided arrays apart). A sequence of numbers
    becomes a vector."""
    if (type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous
            and a.flags.writeable):
        return a
    return np.array(a, dtype=float, order="C")


@njit(**JIT)
def fmin(a, b):
    """``np.minimum`` of two floats in a kernel: the smaller, NaN when either is NaN."""
    return a if (a < b or a != a) else b


@njit(**JIT)
def fmax(a, b):
    """``np.maximum`` of two floats in a kernel: the larger, NaN when either is NaN."""
    return a if (a > b or a != a) else b


@njit("Tuple((f8[:, ::1], f8[::1], f8[:, ::1]))(f8[::1], f8[:, ::1])", **JIT)
def _chain(q, dh):
    # dh (3×7): DH offsets d [m]; exact cos and sin of the DH twists (multiples of π/2)
    d, ca, sa = dh[0], dh[1], dh[2]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px = py = pz = 0.0
    axes = np.empty((7, 6))
    for i in range(7):
        axes[i, 0], axes[i, 1], axes[i, 2] = r02, r12, r22
        axes[i, 3], axes[i, 4], axes[i, 5] = px, py, pz
        c, s = math.cos(q[i]), math.sin(q[i])
        di, cai, sai = d[i], ca[i], sa[i]
        px += di * r02
        py += di * r12
        pz += di * r22
        a0, a1 = r00 * c + r01 * s, r01 * c - r00 * s
        b0, b1 = r10 * c + r11 * s, r11 * c - r10 * s
        e0, e1 = r20 * c + r21 * s, r21 * c - r20 * s
        r00, r10, r20 = a0, b0, e0
        r01, r02 = cai * a1 + sai * r02, cai * r02 - sai * a1
        r11, r12 = cai * b1 + sai * r12, cai * r12 - sai * b1
        r21, r22 = cai * e1 + sai * r22, cai * r22 - sai * e1
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = r00, r01, r02
    R[1, 0], R[1, 1], R[1, 2] = r10, r11, r12
    R[2, 0], R[2, 1], R[2, 2] = r20, r21, r22
    p = np.empty(3)
    p[0], p[1], p[2] = px, py, pz
    return R, p, axes


def chain_arrays(q: np.ndarray, dh_rows: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 7-joint DH chain with zero link lengths ``a_i`` and twists that are multiples of π/2.

    Args:
        q: joint angles (7) [rad], float.
        dh_rows: (3×7, C-contiguous float64) the offsets ``d_i`` [m] and the exact cosines and
            sines of the twists (:attr:`drake_fold.kinematics.ArmSpec.dh_rows`).

    Returns:
        ``(R (3×3) flange rotation, p (3) flange origin [m], axes (7×6))``; row i of ``axes``
        is DH frame i's base-frame z axis and origin [m] (what the Jacobian's column i needs).
    """
    return _chain(np.ascontiguousarray(q, dtype=float), dh_rows)


@njit("Tuple((f8[:, ::1], f8[::1], f8[:, ::1]))(f8[::1], f8[:, ::1], f8[::1])", **JIT)
def _grasp(q, dh, grasp):
    R, pf, axes = _chain(q, dh)
    gx_f, gy_f, gz_f = grasp[0], grasp[1], grasp[2]
    p = np.empty(3)
    p[0] = pf[0] + R[0, 0] * gx_f + R[0, 1] * gy_f + R[0, 2] * gz_f
    p[1] = pf[1] + R[1, 0] * gx_f + R[1, 1] * gy_f + R[1, 2] * gz_f
    p[2] = pf[2] + R[2, 0] * gx_f + R[2, 1] * gy_f + R[2, 2] * gz_f
    J = np.empty((6, 7))
    for i in range(7):
        zx, zy, zz = axes[i, 0], axes[i, 1], axes[i, 2]
        dx, dy, dz = p[0] - axes[i, 3], p[1] - axes[i, 4], p[2] - axes[i, 5]
        J[0, i], J[1, i], J[2, i] = zx, zy, zz
        J[3, i] = zy * dz - zz * dy
        J[4, i] = zz * dx - zx * dz
        J[5, i] = zx * dy - zy * dx
    return R, p, J


def grasp_kinematics_arrays(q: np.ndarray, dh_rows: np.ndarray, grasp: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotation R (3×3), origin p (3) [m] and Jacobian J (6×7, rows [ω; v]) in the base frame
    of the point ``grasp`` (3, C-contiguous float64) [m] fixed in the flange frame, for joints
    ``q`` (7) [rad] of the chain ``dh_rows`` (:func:`chain_arrays`); new arrays each call."""
    return _grasp(np.ascontiguousarray(q, dtype=float), dh_rows, grasp)
