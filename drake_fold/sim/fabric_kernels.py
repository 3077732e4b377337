"""The cloth solver's per-iteration local step, compiled with numba.

A projective-dynamics iteration projects every spring onto its rest length and gathers the
projections into the global system's right-hand side, ``b0 + Lᵀ W p`` (``docs/cloth_model.md``).
In NumPy this is a sparse product, an einsum, a square root and a second sparse product per
iteration, each with its dispatch overhead on a few hundred springs; the kernel does it in
one pass over the springs. The global solve stays outside (a dense BLAS product or a sparse
LU solve, whichever the solver chose).

The kernel has an explicit signature, so it is compiled (or loaded from numba's cache) when
this module is imported. ``NUMBA_DISABLE_JIT=1`` runs it as plain Python.
"""

from __future__ import annotations

import math

from numba import njit

from drake_fold.compiled import JIT


@njit("void(f8[:, ::1], f8[:, ::1], i8[:, ::1], f8[::1], f8[::1], f8[:, ::1])", **JIT)
def spring_projection_rhs(x, b0, edges, rest, w, out):
    """``out = b0 + Lᵀ W p``: every spring projected onto its rest length, gathered.

    Args:
        x: (N, 3) current positions [m].
        b0: (N, 3) the constant part of the right-hand side [N].
        edges: (E, 2) spring end particles (a, b); L has +1 at b and −1 at a.
        rest: (E,) rest lengths [m]; w: (E,) spring stiffnesses [N/m].
        out: (N, 3) written with the right-hand side [N].
    """
    out[:, :] = b0
    for e in range(edges.shape[0]):
        a, b = edges[e, 0], edges[e, 1]
        d0 = x[b, 0] - x[a, 0]
        d1 = x[b, 1] - x[a, 1]
        d2 = x[b, 2] - x[a, 2]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        s = w[e] * rest[e] / max(length, 1e-12)
        out[b, 0] += s * d0
        out[b, 1] += s * d1
        out[b, 2] += s * d2
        out[a, 0] -= s * d0
        out[a, 1] -= s * d1
        out[a, 2] -= s * d2
