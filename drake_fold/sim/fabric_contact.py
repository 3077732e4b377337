"""Position-level contact projections of the cloth solver: table plane and stacked layers.

Both work on the positions at the end of a step ``x`` given the positions at its start
``x_n``; friction limits the tangential displacement of a contact over the step by
``μ × (normal correction)``, which is Coulomb friction for an impulse-based step (the normal
correction is the normal impulse divided by m/h). All pure numpy.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from drake_fold.sim.cloth_geometry import ClothGrid, vertex_normals

#: A pair whose separation normal has a z component above this counts as lying flat.
FLAT_NZ = 0.7
#: A pair at least this fraction of the thickness apart at the start of a step is a stack.
PROPER_GAP = 0.9
#: Fraction of an overlap already present at the start of a step opened in that step.
OLD_OVERLAP_RATE = 0.05


def _friction(dxy: np.ndarray, normal_correction: np.ndarray, mu: float) -> np.ndarray:
    """Tangential displacement left after Coulomb friction (rows of ``dxy``, shape (M, 2))."""
    mag = np.linalg.norm(dxy, axis=1)
    limit = mu * normal_correction
    keep = np.where(mag > limit, (mag - limit) / np.maximum(mag, 1e-15), 0.0)
    return dxy * keep[:, None]


def table_contact(x: np.ndarray, x_n: np.ndarray, table_height: float, thickness: float,
                  lo_xy: tuple[float, float], hi_xy: tuple[float, float],
                  mu: float, extra_normal: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Keep particle centres ``thickness/2`` above the table top, with Coulomb friction.

    Only particles over the table top (xy inside ``lo_xy``..``hi_xy``) that started the step
    no lower than the table surface are pushed up; a particle under the table's edge is left
    alone.

    Args:
        x: (N, 3) end-of-step positions [m]; x_n: (N, 3) start-of-step positions [m].
        table_height: table top z [m]; thickness: cloth thickness [m].
        lo_xy, hi_xy: table top extent in W [m]; mu: friction coefficient [-].
        extra_normal: (N,) normal correction [m] pressed onto particles by layers above them
            (adds to their friction limit), or None.

    Returns:
        (N, 3) projected positions (a new array) and the (N,) mask of particles in contact.
    """
    z_min = table_height + 0.5 * thickness
    over = ((x[:, 0] >= lo_xy[0]) & (x[:, 0] <= hi_xy[0])
            & (x[:, 1] >= lo_xy[1]) & (x[:, 1] <= hi_xy[1]))
    pen = z_min - x[:, 2]
    started_above = x_n[:, 2] >= table_height - thickness
    normal = np.maximum(pen, 0.0)
    if extra_normal is not None:
        normal = normal + extra_normal * (pen > -0.5 * thickness)
    hit = over & started_above & (normal > 0)
    out = x.copy()
    if not np.any(hit):
        return out, hit
    out[hit, 2] = np.maximum(out[hit, 2], z_min)
    d = _friction(x[hit, :2] - x_n[hit, :2], normal[hit], mu)
    out[hit, :2] = x_n[hit, :2] + d
    return out, hit


@lru_cache(maxsize=8)
def _far_in_grid(nx: int, ny: int) -> np.ndarray:
    """(N, N) bool: particles at least 2 cells apart along some grid axis."""
    i, j = np.divmod(np.arange(nx * ny), ny)
    return (np.abs(i[:, None] - i[None, :]) >= 2) | (np.abs(j[:, None] - j[None, :]) >= 2)


def layer_pairs(grid: ClothGrid, x: np.ndarray, thickness: float,
                group: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Candidate pairs (a, b) of particles from non-adjacent parts of the cloth that are close.

    A 3-D broad phase (radius: half the grid-cell diagonal widened by twice the thickness);
    pairs closer than 2 cells in the grid are dropped (the springs keep those apart), and so
    are pairs held by the same grasp (``group[i]`` = grasp holding i, −1 = none).
    """
    radius = 0.5 * np.hypot(grid.dx, grid.dy) * 1.05
    pairs = cKDTree(x).query_pairs(np.hypot(radius, 2.0 * thickness), output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    a, b = pairs[:, 0], pairs[:, 1]
    far = _far_in_grid(grid.nx, grid.ny)[a, b]
    if group is not None:
        far &= ~((group[a] >= 0) & (group[a] == group[b]))
    return a[far], b[far]


def _pair_normals(normals: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unit separation direction of each pair: the mean of the two surface normals (one
    flipped when the layers face each other, as in a fold), oriented with n_z ≥ 0."""
    na, nb = normals[a], normals[b]
    sign = np.where(np.einsum("ij,ij->i", na, nb) >= 0, 1.0, -1.0)
    n = na + sign[:, None] * nb
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(norm > 1e-9, n / np.maximum(norm, 1e-9), na)
    return n * np.where(n[:, 2] < 0, -1.0, 1.0)[:, None]


def separate_layers(grid: ClothGrid, x: np.ndarray, x_n: np.ndarray, v_free: np.ndarray,
                    thickness: float, mu: float, group: np.ndarray | None = None,
                    passes: int = 3, v_support: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep cloth layers lying on each other ``thickness`` apart along their normal.

    For every candidate pair (see :func:`layer_pairs`) the separation direction n is the
    pair's mean surface normal (oriented up). Only pairs lying roughly flat (n_z > FLAT_NZ)
    are handled: for hanging, near-vertical double layers the which-side test is fragile and
    tangles them, and such layers separate again once they lie down. The particle that was on
    the +n side at the start of the step is "upper". When the two overlap sideways (distance
    across n below half the cell diagonal, so a layer lying on another always has a partner
    under each particle) and their gap along n is below ``thickness``, the upper one is pushed
    out along n (the lower rests on what is under it). Friction limits the upper particle's
    sliding relative to the lower by μ × push. The push adds no velocity; an upper particle
    approaching its lower partner takes the partner's normal velocity (inelastic).

    Args:
        x: (N, 3) positions after the solve and table contact [m]; x_n: start of step [m].
        v_free: (N, 3) velocities before any contact projection [m/s].
        thickness: layer gap [m]; mu: inter-layer friction [-].
        group: (N,) grasp holding each particle (−1 = none): layers held together by one
            grasp are not separated from each other.
        passes: projection sweeps (a stack of k layers settles in k − 1).
        v_support: (N, 3) velocities after the table contact (table-supported particles at
            rest vertically), the reference for a lower particle; default v_free.

    Returns:
        (N, 3) projected positions; (N, 3) velocities (v_support with the inelastic contact
        corrections; only their z is meant to be used); (N,) normal correction [m] pressed
        onto each lower particle (it adds to that particle's friction with the table).
    """
    out = x.copy()
    v = (v_free if v_support is None else v_support).copy()
    load = np.zeros(len(x))
    a, b = layer_pairs(grid, out, thickness, group)
    if len(a) == 0:
        return out, v, load
    n = _pair_normals(vertex_normals(grid, out), a, b)
    keep = n[:, 2] > FLAT_NZ
    a, b, n = a[keep], b[keep], n[keep]
    a_up = np.einsum("ij,ij->i", x_n[a] - x_n[b], n) >= 0
    up, lo = np.where(a_up, a, b), np.where(a_up, b, a)
    r2 = (0.5 * np.hypot(grid.dx, grid.dy) * 1.05) ** 2
    m = len(out)
    # Pairs that were properly apart at the start of the step (a stack) must end it a
    # thickness apart, following their lower particle if it is pushed up itself. Pairs that
    # already overlapped (a tangle) only stop approaching and open up by a small fraction per
    # step, without following: a tangle has no consistent "above", and pushing it apart every
    # step would pump energy into it.
    gap_n = np.einsum("ij,ij->i", x_n[up] - x_n[lo], n)
    gap_0 = np.einsum("ij,ij->i", out[up] - out[lo], n)
    proper = gap_n >= PROPER_GAP * thickness
    target = np.where(proper, thickness, gap_n + OLD_OVERLAP_RATE * (thickness - gap_n))
    budget = np.where(proper, np.inf, np.maximum(gap_n - gap_0, 0.0)
                      + OLD_OVERLAP_RATE * np.maximum(thickness - gap_n, 0.0))
    for _ in range(passes):
        d = out[up] - out[lo]
        gap = np.einsum("ij,ij->i", d, n)
        viol = (gap < target) & (budget > 0) & (np.einsum("ij,ij->i", d, d) - gap * gap < r2)
        if not np.any(viol):
            break
        push = np.minimum(target[viol] - gap[viol], budget[viol])
        budget[viol] -= push
        u, lw, nv = up[viol], lo[viol], n[viol]
        dp = push[:, None] * nv
        cnt = np.maximum(np.bincount(u, minlength=m), 1)[:, None]
        out += np.stack([np.bincount(u, dp[:, c], m) for c in range(3)], axis=1) / cnt
        rel = (out[u, :2] - x_n[u, :2]) - (out[lw, :2] - x_n[lw, :2])
        out[u, :2] = x_n[u, :2] + (out[lw, :2] - x_n[lw, :2]) + _friction(rel, push, mu)
        load += np.bincount(lw, push, m)
        # Assignments (not increments) from v_free: each pass may revisit the same pairs; the
        # lower particle's reference is its current (already corrected) velocity.
        approach = np.minimum(np.einsum("ij,ij->i", v_free[u] - v[lw], nv), 0.0)
        v[u] = v_free[u] - approach[:, None] * nv
    # Safety: no particle is lifted more than a thickness above both its start-of-step and its
    # solved height in one step.
    np.minimum(out[:, 2], np.maximum(x_n[:, 2], x[:, 2]) + thickness, out=out[:, 2])
    return out, v, load
