"""Compiled per-tick numerics of the followers (numba; see :mod:`drake_fold.numerics.compiled`).

The collaborative MPC's QP data (:func:`qp_vectors_into`), its reference over the horizon
(:func:`reference_into`) and the admittance's mass–damper (:func:`mass_damper_into`).
:class:`~drake_fold.control.mpc_qp.CollaborativeMpcCore` owns the QP and its vectors;
:func:`qp_vectors_into` rewrites, for one tick, every bound and cost entry that depends on the
state, and the edge-constraint normals when one turned too far — the work its ``solve`` did
with a dozen NumPy expressions, in the same operation order (the same floats).

Index vector ``rows`` (int64): ``dyn`` row, ``accel`` row, ``box`` first and end row, ``edge``
first and end row, then ``ip`` and ``isl`` (where the positions and the slacks start in x).
Scalars ``params`` (float64): ``h`` [s], ``a·h`` [m/s], ``2a`` [m/s²], the edge limit ``L``
[m] (≤ 0: no edge constraint), cos of the normal-update angle, osqp's infinity, and the
velocity and acceleration cost factors.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from drake_fold.numerics.compiled import JIT
from drake_fold.numerics.compiled import fmax as _fmax
from drake_fold.numerics.compiled import fmin as _fmin

_SIG = ("b1(f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], b1, f8[:, ::1], "
        "f8[::1], f8[::1], i8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1])")


@njit(_SIG, **JIT)
def qp_vectors_into(p0, v0, ref_pos, ref_vel, corner_pos, base, has_base, normals, box_lo,
                    box_hi, rows, params, q_template, q_position, lower, upper, q):
    """One tick's state-dependent QP data, written in place.

    Args:
        p0, v0: commanded grasp point [m] and velocity [m/s] (3 each).
        ref_pos, ref_vel: (N, 3) reference positions [m] and velocities [m/s].
        corner_pos: (N, 3) predicted operator corner [m].
        base: the solution whose positions set the edge normals (when ``has_base``; else the
            reference positions do).
        normals: (N, 3) edge normals (rewritten when one turned by more than the angle).
        box_lo, box_hi: workspace box [m] (3 each).
        rows, params: see the module docstring.
        q_template: the constant part of the linear cost (n).
        q_position: the position cost factors (3N).
        lower, upper, q: the QP's bounds (m each) and linear cost (n), written.

    Returns:
        True when the normals were rewritten (the constraint matrix must be updated).
    """
    N = ref_pos.shape[0]
    h, a_h, two_a, edge_limit, cos_update, inf = (params[0], params[1], params[2], params[3],
                                                   params[4], params[5])
    q_velocity, q_accel = params[6], params[7]
    dyn, accel, box_a, edge_a = rows[0], rows[1], rows[2], rows[4]
    ip = rows[6]
    half_h = 0.5 * h
    for i in range(3):
        x = p0[i] + half_h * v0[i]
        lower[dyn + i] = x
        upper[dyn + i] = x
        lower[accel + i] = v0[i] - a_h
        upper[accel + i] = v0[i] + a_h
    # the box, widened only as far as a command already outside/heading out must go to stop
    for i in range(3):
        p, v = p0[i], v0[i]
        d_stop = v * v / two_a
        lo = _fmin(box_lo[i], p - (d_stop if v < 0.0 else 0.0))
        hi = _fmax(box_hi[i], p + (d_stop if v > 0.0 else 0.0))
        for k in range(N):
            lower[box_a + 3 * k + i] = lo
            upper[box_a + 3 * k + i] = hi
    changed = False
    if edge_limit > 0.0:
        new = np.empty((N, 3))
        smallest = math.inf
        any_nan = False
        for k in range(N):
            if has_base:
                g0, g1, g2 = base[ip + 3 * k], base[ip + 3 * k + 1], base[ip + 3 * k + 2]
            else:
                g0, g1, g2 = ref_pos[k, 0], ref_pos[k, 1], ref_pos[k, 2]
            d0, d1, d2 = g0 - corner_pos[k, 0], g1 - corner_pos[k, 1], g2 - corner_pos[k, 2]
            norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if norm > 1e-6:
                m = _fmax(norm, 1e-6)
                new[k, 0], new[k, 1], new[k, 2] = d0 / m, d1 / m, d2 / m
            else:
                new[k, 0], new[k, 1], new[k, 2] = normals[k, 0], normals[k, 1], normals[k, 2]
            c = new[k, 0] * normals[k, 0] + new[k, 1] * normals[k, 1] + new[k, 2] * normals[k, 2]
            if c != c:
                any_nan = True
            elif c < smallest:
                smallest = c
        # (a NaN makes the minimum NaN, which is not below the threshold: no update)
        if not any_nan and smallest < cos_update:
            normals[:, :] = new
            changed = True
        for k in range(N):
            upper[edge_a + k] = edge_limit + (normals[k, 0] * corner_pos[k, 0]
                                              + normals[k, 1] * corner_pos[k, 1]
                                              + normals[k, 2] * corner_pos[k, 2])
    else:
        for k in range(N):
            upper[edge_a + k] = inf
    # linear cost: the constant template, then velocity, first-step acceleration and position
    for j in range(q.size):
        q[j] = q_template[j]
    for k in range(N):
        for i in range(3):
            q[3 * k + i] = q_velocity * ref_vel[k, i]
            q[ip + 3 * k + i] = q_position[3 * k + i] * ref_pos[k, i]
    for i in range(3):
        q[i] += q_accel * v0[i]
    return changed


@njit("void(f8[::1], f8[::1], f8[::1], f8, f8, f8[:, ::1], f8[:, ::1])", **JIT)
def predict_hand_into(p, v, times, latency, max_extrapolation, pos, vel):
    """Positions ``pos`` and velocities ``vel`` (len(times), 3) of a point at ``p`` [m] moving
    at ``v`` [m/s], extrapolated ``latency + times[k]`` ahead [s], capped at
    ``max_extrapolation`` [s] (beyond it: held still)."""
    for k in range(times.size):
        t = times[k] + latency
        s = _fmin(t, max_extrapolation)
        moving = t < max_extrapolation
        for i in range(3):
            pos[k, i] = p[i] + s * v[i]
            vel[k, i] = v[i] if moving else 0.0


@njit("void(f8[::1], f8[::1], f8[::1], f8, f8, f8[::1], f8[::1], f8[::1], f8[:, ::1], "
      "f8[:, ::1], f8[:, ::1])", **JIT)
def reference_into(corner_now, hand_v, times, lead, max_extrapolation, edge, adm_offset,
                   adm_velocity, corner, ref, ref_vel):
    """The MPC's reference over the horizon, written in place.

    The operator's corner ``corner_now`` [m] moving at ``hand_v`` [m/s] is extrapolated
    ``lead`` ahead (:func:`predict_hand_into`) into ``corner`` (N, 3); the robot's reference
    ``ref`` is that plus the held ``edge`` and, in the table plane, the admittance offset [m];
    ``ref_vel`` the corner's velocity plus the admittance velocity [m/s].
    """
    predict_hand_into(corner_now, hand_v, times, lead, max_extrapolation, corner, ref_vel)
    for k in range(times.size):
        for i in range(3):
            r = corner[k, i] + edge[i]
            if i < 2:
                r += adm_offset[i]
                ref_vel[k, i] += adm_velocity[i]
            ref[k, i] = r


@njit(**JIT)
def _norm2(a0, a1):
    return math.sqrt(a0 * a0 + a1 * a1)


@njit("void(f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1])", **JIT)
def mass_damper_into(offset, velocity, force, desired, params, out_offset, out_velocity):
    """One tick of the admittance's mass–damper law in the table plane (2-vectors), in place.

    ``force`` is the low-passed force [N] (already updated with ``force_now``), ``desired`` the
    pretension force [N]; ``params``: tick ``h`` [s], dead zone [N], force saturation [N],
    stiffness [N/m], mass [kg], damping [N·s/m], speed limit [m/s], offset limit [m]. The rule
    of :meth:`~drake_fold.control.admittance.AdmittanceCore.step`, which low-passes.
    """
    h, dead_zone, f_sat, k, mass, damping, v_max, x_max = (
        params[0], params[1], params[2], params[3], params[4], params[5], params[6], params[7])
    e0, e1 = force[0] - desired[0], force[1] - desired[1]
    n = _norm2(e0, e1)
    if n <= dead_zone:
        e0, e1 = 0.0, 0.0
    else:
        s = (n - dead_zone) / n
        e0, e1 = e0 * s, e1 * s
    n = _norm2(e0, e1)
    if n > f_sat:
        s = f_sat / n
        e0, e1 = e0 * s, e1 * s
    x0, x1 = offset[0], offset[1]
    den = 1.0 + h * damping / mass
    v0 = (velocity[0] + h * (e0 - k * x0) / mass) / den
    v1 = (velocity[1] + h * (e1 - k * x1) / mass) / den
    n = _norm2(v0, v1)
    if n > v_max:
        s = v_max / n
        v0, v1 = v0 * s, v1 * s
    x0, x1 = x0 + h * v0, x1 + h * v1
    n = _norm2(x0, x1)
    if n > x_max:
        s = x_max / n
        x0, x1 = x0 * s, x1 * s
        r = max(x_max, 1e-12)
        r0, r1 = x0 / r, x1 / r
        outward = v0 * r0 + v1 * r1
        if outward > 0.0:
            v0, v1 = v0 - outward * r0, v1 - outward * r1
    out_offset[0], out_offset[1] = x0, x1
    out_velocity[0], out_velocity[1] = v0, v1
