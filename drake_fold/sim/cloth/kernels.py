"""Compiled inner loops of the cloth solver (numba; see :mod:`drake_fold.sim.cloth.core`).

One cloth step on the default 13 × 21 grid is a few thousand floating-point operations per
stage, spread over dozens of NumPy and SciPy calls whose dispatch cost (microseconds each)
was most of the step. These kernels do each stage in one compiled loop over particles, edges
or contact pairs, with the model of :mod:`drake_fold.sim.cloth.core` and
:mod:`drake_fold.sim.cloth.contact` unchanged (their docstrings give the equations):

* :func:`spring_projection_solve`: the projective-dynamics local/global iterations, the global
  system solved with a banded Cholesky factor (:func:`banded_cholesky_factor`, in reverse
  Cuthill–McKee order: bandwidth ≈ 2 × the shorter grid side);
* :func:`table_contact_into`, :func:`separate_layers_into`: the position projections;
* :func:`spring_energy_change`: each particle's share of its springs' energy change.

Every kernel has an explicit signature, so it is compiled (or loaded from numba's cache) on
import, never inside a step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from drake_fold.numerics.compiled import JIT

_F2 = "float64[:, ::1]"
_F1 = "float64[::1]"
_I2 = "int64[:, ::1]"
_I1 = "int64[::1]"
_B1 = "boolean[::1]"


@njit(f"{_F2}({_F2})", **JIT)
def banded_cholesky_factor(At: np.ndarray) -> np.ndarray:
    """Upper Cholesky factor U (A = Uᵀ U) of a symmetric positive definite band matrix.

    Args:
        At: (N, bw + 1) the upper band of A by columns: ``At[j, bw + i − j]`` = A_ij for
            j − bw ≤ i ≤ j (zero where i < 0).

    Returns:
        (N, bw + 1) U in the same layout (see :func:`banded_cholesky_solve_into`).

    Raises:
        ValueError: A is not positive definite (a pivot ≤ 0).
    """
    n, w = At.shape
    bw = w - 1
    U = np.zeros((n, w))
    for j in range(n):
        i0 = max(0, j - bw)
        for i in range(i0, j + 1):   # U_ij = (A_ij − Σ_k U_ki U_kj) / U_ii, k < i
            s = At[j, bw + i - j]
            for k in range(max(i0, i - bw), i):
                s -= U[i, bw + k - i] * U[j, bw + k - j]
            if i < j:
                U[j, bw + i - j] = s / U[i, bw]
            else:
                if not s > 0.0:
                    raise ValueError("matrix is not positive definite")
                U[j, bw] = math.sqrt(s)
    return U


@njit(f"void({_F2}, int64[::1], {_F2}, {_F2})", **JIT)
def banded_cholesky_solve_into(Ut: np.ndarray, perm: np.ndarray, rhs: np.ndarray,
                               out: np.ndarray) -> None:
    """Solve ``A x = rhs`` (3 columns) with ``A[perm][:, perm] = Uᵀ U``, U upper banded.

    Args:
        Ut: (N, bw + 1) column j of U in row j: ``Ut[j, bw + i − j]`` = U_ij for
            j − bw ≤ i ≤ j (the transpose of LAPACK's upper band storage, so that both
            triangular sweeps read memory in order).
        perm: (N,) order of the factor (row k of the factor is particle ``perm[k]``).
        rhs: (N, 3) right-hand side in particle order; out: (N, 3) solution.
    """
    n, w = Ut.shape
    bw = w - 1
    z = np.empty((n, 3))
    for j in range(n):          # forward, by columns of U: Uᵀ z = rhs[perm]
        s0, s1, s2 = rhs[perm[j], 0], rhs[perm[j], 1], rhs[perm[j], 2]
        i0 = max(0, j - bw)
        col = Ut[j]
        for i in range(i0, j):
            u = col[bw + i - j]
            s0 -= u * z[i, 0]
            s1 -= u * z[i, 1]
            s2 -= u * z[i, 2]
        d = col[bw]
        z[j, 0], z[j, 1], z[j, 2] = s0 / d, s1 / d, s2 / d
    for j in range(n - 1, -1, -1):   # back, column by column: U y = z, out[perm] = y
        col = Ut[j]
        d = col[bw]
        y0, y1, y2 = z[j, 0] / d, z[j, 1] / d, z[j, 2] / d
        z[j, 0], z[j, 1], z[j, 2] = y0, y1, y2
        for i in range(max(0, j - bw), j):
            u = col[bw + i - j]
            z[i, 0] -= u * y0
            z[i, 1] -= u * y1
            z[i, 2] -= u * y2
    for k in range(n):
        out[perm[k], 0], out[perm[k], 1], out[perm[k], 2] = z[k, 0], z[k, 1], z[k, 2]


@njit(f"void({_F2}, {_F2}, {_I2}, {_F1}, {_F1}, {_F2}, int64[::1], int64, {_F2})", **JIT)
def spring_projection_solve(y: np.ndarray, b0: np.ndarray, edges: np.ndarray, rest: np.ndarray,
                            w: np.ndarray, Ut: np.ndarray, perm: np.ndarray, iterations: int,
                            x: np.ndarray) -> None:
    """Projective-dynamics iterations from ``x = y``: project every spring onto its rest
    length, then solve ``A x = b0 + Σ_e w_e (e_b − e_a) p_e`` (``p_e``: the projected edge).

    Args:
        y: (N, 3) inertial prediction [m] (the first iterate); b0: (N, 3) constant part of
            the right-hand side; edges: (E, 2) particle pairs (a, b); rest: (E,) rest
            lengths [m]; w: (E,) spring weights [N/m]; U, perm: the factor of A (see
            :func:`banded_cholesky_solve_into`); iterations: local/global rounds.
        x: (N, 3) out: positions after the last round [m].
    """
    n = y.shape[0]
    rhs = np.empty((n, 3))
    x[:, :] = y
    for _ in range(iterations):
        rhs[:, :] = b0
        for e in range(edges.shape[0]):
            a, b = edges[e, 0], edges[e, 1]
            d0, d1, d2 = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
            length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            s = w[e] * rest[e] / max(length, 1e-12)
            rhs[b, 0] += s * d0
            rhs[b, 1] += s * d1
            rhs[b, 2] += s * d2
            rhs[a, 0] -= s * d0
            rhs[a, 1] -= s * d1
            rhs[a, 2] -= s * d2
        banded_cholesky_solve_into(Ut, perm, rhs, x)


@njit(f"{_F1}({_F2}, {_F2}, {_I2}, {_F1}, {_F1})", **JIT)
def spring_energy_change(x_before: np.ndarray, x_after: np.ndarray, edges: np.ndarray,
                         rest: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(N,) half of every incident spring's energy change ``w/2 (|d| − rest)²`` [J]."""
    out = np.zeros(x_before.shape[0])
    for e in range(edges.shape[0]):
        a, b = edges[e, 0], edges[e, 1]
        d0, d1, d2 = (x_before[b, 0] - x_before[a, 0], x_before[b, 1] - x_before[a, 1],
                      x_before[b, 2] - x_before[a, 2])
        s0 = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - rest[e]
        d0, d1, d2 = (x_after[b, 0] - x_after[a, 0], x_after[b, 1] - x_after[a, 1],
                      x_after[b, 2] - x_after[a, 2])
        s1 = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - rest[e]
        half = 0.25 * w[e] * (s1 * s1 - s0 * s0)
        out[a] += half
        out[b] += half
    return out


@njit("UniTuple(float64, 2)(float64, float64, float64, float64)", **JIT)
def friction_xy(dx: float, dy: float, normal_correction: float, mu: float
                ) -> tuple[float, float]:
    """Tangential displacement ``(dx, dy)`` [m] left after Coulomb friction ``μ × normal``."""
    mag = math.sqrt(dx * dx + dy * dy)
    limit = mu * normal_correction
    keep = (mag - limit) / max(mag, 1e-15) if mag > limit else 0.0
    return dx * keep, dy * keep


@njit(f"void({_F2}, {_F2}, float64, float64, float64, float64, float64, float64, float64, "
      f"{_F1}, {_F2}, {_B1})", **JIT)
def table_contact_into(x: np.ndarray, x_n: np.ndarray, table_height: float, thickness: float,
                       lo_x: float, lo_y: float, hi_x: float, hi_y: float, mu: float,
                       extra_normal: np.ndarray, out: np.ndarray, hit: np.ndarray) -> None:
    """The table projection of :func:`drake_fold.sim.cloth.contact.table_contact` (an empty
    ``extra_normal`` means none) into ``out`` (N, 3) and ``hit`` (N,)."""
    z_min = table_height + 0.5 * thickness
    has_extra = extra_normal.shape[0] > 0
    for i in range(x.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = x[i, 0], x[i, 1], x[i, 2]
        over = lo_x <= x[i, 0] <= hi_x and lo_y <= x[i, 1] <= hi_y
        pen = z_min - x[i, 2]
        normal = max(pen, 0.0)
        if has_extra and pen > -0.5 * thickness:
            normal += extra_normal[i]
        hit[i] = over and x_n[i, 2] >= table_height - thickness and normal > 0.0
        if hit[i]:
            out[i, 2] = max(x[i, 2], z_min)
            fx, fy = friction_xy(x[i, 0] - x_n[i, 0], x[i, 1] - x_n[i, 1], normal, mu)
            out[i, 0], out[i, 1] = x_n[i, 0] + fx, x_n[i, 1] + fy


@njit(f"void({_F2}, int64, int64, {_F2})", **JIT)
def vertex_normals_into(x: np.ndarray, nx: int, ny: int, out: np.ndarray) -> None:
    """(N, 3) unit normals of the grid surface ``x`` (particle ``i·ny + j``): the cross product
    of central-difference tangents (one-sided at the border), (0, 0, 1) where degenerate."""
    for i in range(nx):
        i0, i1 = max(i - 1, 0), min(i + 1, nx - 1)
        for j in range(ny):
            j0, j1 = max(j - 1, 0), min(j + 1, ny - 1)
            u = x[i1 * ny + j] - x[i0 * ny + j]
            v = x[i * ny + j1] - x[i * ny + j0]
            c0 = u[1] * v[2] - u[2] * v[1]
            c1 = u[2] * v[0] - u[0] * v[2]
            c2 = u[0] * v[1] - u[1] * v[0]
            norm = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
            k = i * ny + j
            if norm > 1e-12:
                out[k, 0], out[k, 1], out[k, 2] = c0 / norm, c1 / norm, c2 / norm
            else:
                out[k, 0], out[k, 1], out[k, 2] = 0.0, 0.0, 1.0


@njit(f"int64({_F2}, {_F2}, {_I1}, int64, int64, float64, float64, {_I2}, {_F2})", **JIT)
def flat_layer_pairs(x: np.ndarray, normals: np.ndarray, group: np.ndarray, nx: int, ny: int,
                     radius: float, flat_nz: float, pairs: np.ndarray, pair_n: np.ndarray
                     ) -> int:
    """Close pairs (a < b) from non-adjacent parts of the cloth whose separation normal lies
    flat; returns their count M, with ``pairs[:M]`` and their unit normals ``pair_n[:M]``.

    A pair is within ``radius`` [m] in 3-D, at least 2 grid cells apart along some grid axis,
    not held by the same grasp (``group``: grasp index, −1 = none), and its normal (the mean
    of the two surface normals, one flipped when they face each other, oriented up) has
    n_z > ``flat_nz``. ``pairs``/``pair_n`` must have room for every pair found (N²/2 rows
    is always enough); a full buffer stops the search.
    """
    n = x.shape[0]
    r2 = radius * radius
    m = 0
    for a in range(n):
        ia, ja = a // ny, a % ny
        for b in range(a + 1, n):
            d0, d1, d2 = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
            if d0 * d0 + d1 * d1 + d2 * d2 > r2:
                continue
            if abs(ia - b // ny) < 2 and abs(ja - b % ny) < 2:
                continue
            if group[a] >= 0 and group[a] == group[b]:
                continue
            na, nb = normals[a], normals[b]
            sign = 1.0 if na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2] >= 0.0 else -1.0
            c0, c1, c2 = na[0] + sign * nb[0], na[1] + sign * nb[1], na[2] + sign * nb[2]
            norm = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
            if norm > 1e-9:
                c0, c1, c2 = c0 / norm, c1 / norm, c2 / norm
            else:
                c0, c1, c2 = na[0], na[1], na[2]
            if c2 < 0.0:
                c0, c1, c2 = -c0, -c1, -c2
            if c2 <= flat_nz:
                continue
            if m == pairs.shape[0]:
                return m
            pairs[m, 0], pairs[m, 1] = a, b
            pair_n[m, 0], pair_n[m, 1], pair_n[m, 2] = c0, c1, c2
            m += 1
    return m


@njit(f"void({_F2}, {_F2}, {_F2}, {_I2}, {_F2}, float64, float64, float64, float64, float64, "
      f"int64, {_F2}, {_F2}, {_F1})", **JIT)
def separate_layers_into(x: np.ndarray, x_n: np.ndarray, v_free: np.ndarray, pairs: np.ndarray,
                         pair_n: np.ndarray, thickness: float, mu: float, r2: float,
                         proper_gap: float, old_overlap_rate: float, passes: int,
                         out: np.ndarray, v: np.ndarray, load: np.ndarray) -> None:
    """The layer projection of :func:`drake_fold.sim.cloth.contact.separate_layers` for the
    flat pairs found by :func:`flat_layer_pairs`.

    ``out`` and ``v`` come in as copies of ``x`` and of the support velocities and are updated
    in place; ``load`` (N,) accumulates the normal correction pressed onto lower particles.
    Each pass is a Jacobi sweep: every violation is measured on the pass's starting
    positions, an upper particle moves by the mean of its pushes, and where several pairs
    share an upper particle the last pair's friction and velocity assignment holds.
    """
    # Pairs that were properly apart at the start of the step (a stack) must end it a
    # thickness apart, following their lower particle if that is pushed up itself. Pairs that
    # already overlapped (a tangle) only stop approaching and open by a small fraction per
    # step, within a budget: a tangle has no consistent "above", and pushing it apart every
    # step would pump energy into it.
    m = pairs.shape[0]
    n = x.shape[0]
    up = np.empty(m, np.int64)
    lo = np.empty(m, np.int64)
    target = np.empty(m)
    budget = np.empty(m)
    for k in range(m):
        a, b = pairs[k, 0], pairs[k, 1]
        nk = pair_n[k]
        s = ((x_n[a, 0] - x_n[b, 0]) * nk[0] + (x_n[a, 1] - x_n[b, 1]) * nk[1]
             + (x_n[a, 2] - x_n[b, 2]) * nk[2])
        up[k], lo[k] = (a, b) if s >= 0.0 else (b, a)
        u, lw = up[k], lo[k]
        gap_n = ((x_n[u, 0] - x_n[lw, 0]) * nk[0] + (x_n[u, 1] - x_n[lw, 1]) * nk[1]
                 + (x_n[u, 2] - x_n[lw, 2]) * nk[2])
        gap_0 = ((out[u, 0] - out[lw, 0]) * nk[0] + (out[u, 1] - out[lw, 1]) * nk[1]
                 + (out[u, 2] - out[lw, 2]) * nk[2])
        if gap_n >= proper_gap * thickness:
            target[k], budget[k] = thickness, np.inf
        else:
            target[k] = gap_n + old_overlap_rate * (thickness - gap_n)
            budget[k] = max(gap_n - gap_0, 0.0) + old_overlap_rate * max(thickness - gap_n, 0.0)
    push = np.zeros(m)
    viol = np.zeros(m, np.bool_)
    shift = np.zeros((n, 3))
    count = np.zeros(n, np.int64)
    new_xy = np.empty((m, 2))
    new_v = np.empty((m, 3))
    for _ in range(passes):
        any_viol = False
        for k in range(m):
            u, lw = up[k], lo[k]
            nk = pair_n[k]
            d0, d1, d2 = out[u, 0] - out[lw, 0], out[u, 1] - out[lw, 1], out[u, 2] - out[lw, 2]
            gap = d0 * nk[0] + d1 * nk[1] + d2 * nk[2]
            viol[k] = (gap < target[k] and budget[k] > 0.0
                       and d0 * d0 + d1 * d1 + d2 * d2 - gap * gap < r2)
            if viol[k]:
                any_viol = True
                push[k] = min(target[k] - gap, budget[k])
        if not any_viol:
            break
        shift[:, :] = 0.0
        count[:] = 0
        for k in range(m):
            if viol[k]:
                budget[k] -= push[k]
                u = up[k]
                count[u] += 1
                for c in range(3):
                    shift[u, c] += push[k] * pair_n[k, c]
        for i in range(n):
            if count[i] > 0:
                for c in range(3):
                    out[i, c] += shift[i, c] / count[i]
        for k in range(m):     # friction and velocities from the pass's pushed positions
            if viol[k]:
                u, lw = up[k], lo[k]
                sx, sy = out[lw, 0] - x_n[lw, 0], out[lw, 1] - x_n[lw, 1]
                fx, fy = friction_xy((out[u, 0] - x_n[u, 0]) - sx, (out[u, 1] - x_n[u, 1]) - sy,
                                     push[k], mu)
                new_xy[k, 0], new_xy[k, 1] = x_n[u, 0] + sx + fx, x_n[u, 1] + sy + fy
                nk = pair_n[k]
                approach = min((v_free[u, 0] - v[lw, 0]) * nk[0] + (v_free[u, 1] - v[lw, 1])
                               * nk[1] + (v_free[u, 2] - v[lw, 2]) * nk[2], 0.0)
                for c in range(3):
                    new_v[k, c] = v_free[u, c] - approach * nk[c]
        for k in range(m):
            if viol[k]:
                u = up[k]
                out[u, 0], out[u, 1] = new_xy[k, 0], new_xy[k, 1]
                load[lo[k]] += push[k]
                for c in range(3):
                    v[u, c] = new_v[k, c]
    for i in range(n):   # no particle lifted over a thickness above its start and its solve
        out[i, 2] = min(out[i, 2], max(x_n[i, 2], x[i, 2]) + thickness)
