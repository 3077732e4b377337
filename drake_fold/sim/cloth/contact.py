"""Position-level contact projections of the cloth solver: table plane and stacked layers.

Both work on the positions at the end of a step ``x`` given the positions at its start
``x_n``; friction limits the tangential displacement of a contact over the step by
``μ × (normal correction)``, which is Coulomb friction for an impulse-based step (the normal
correction is the normal impulse divided by m/h). The loops are compiled
(:mod:`drake_fold.sim.cloth.kernels`).
"""

from __future__ import annotations

import numpy as np

from drake_fold.numerics.compiled import as_f64
from drake_fold.sim.cloth.geometry import ClothGrid
from drake_fold.sim.cloth.kernels import (
    flat_layer_pairs,
    separate_layers_into,
    table_contact_into,
    vertex_normals_into,
)

#: A pair whose separation normal has a z component above this counts as lying flat.
FLAT_NZ = 0.7
#: A pair at least this fraction of the thickness apart at the start of a step is a stack.
PROPER_GAP = 0.9
#: Fraction of an overlap already present at the start of a step opened in that step.
OLD_OVERLAP_RATE = 0.05

_NO_EXTRA = np.zeros(0)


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
    out = np.empty_like(x, dtype=float)
    hit = np.empty(len(x), dtype=bool)
    extra = _NO_EXTRA if extra_normal is None else as_f64(extra_normal)
    table_contact_into(as_f64(x), as_f64(x_n), float(table_height), float(thickness),
                       float(lo_xy[0]), float(lo_xy[1]), float(hi_xy[0]), float(hi_xy[1]),
                       float(mu), extra, out, hit)
    return out, hit


def separate_layers(grid: ClothGrid, x: np.ndarray, x_n: np.ndarray, v_free: np.ndarray,
                    thickness: float, mu: float, group: np.ndarray | None = None,
                    passes: int = 3, v_support: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep cloth layers lying on each other ``thickness`` apart along their normal.

    Candidate pairs are particles from non-adjacent parts of the cloth (at least 2 grid cells
    apart along some grid axis, not held by the same grasp) within half the grid-cell
    diagonal (× 1.05) widened by twice the thickness. For each the separation direction n is
    the pair's mean surface normal (one flipped when the layers face each other, oriented
    up). Only pairs lying roughly flat (n_z > FLAT_NZ) are handled: for hanging,
    near-vertical double layers the which-side test is fragile and tangles them, and such
    layers separate again once they lie down. The particle that was on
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
    x, x_n, v_free = as_f64(x), as_f64(x_n), as_f64(v_free)
    out = x.copy()
    v = (v_free if v_support is None else as_f64(v_support)).copy()
    load = np.zeros(len(x))
    n = len(x)
    normals = np.empty((n, 3))
    vertex_normals_into(x, grid.nx, grid.ny, normals)
    cell_radius = 0.5 * np.hypot(grid.dx, grid.dy) * 1.05
    groups = np.full(n, -1, dtype=np.int64) if group is None else np.asarray(group, np.int64)
    room = max(8 * n, 64)
    while True:   # pairs buffer: grown in the rare step with more pairs than room
        pairs, pair_n = np.empty((room, 2), np.int64), np.empty((room, 3))
        m = flat_layer_pairs(x, normals, groups, grid.nx, grid.ny,
                             float(np.hypot(cell_radius, 2.0 * thickness)), FLAT_NZ,
                             pairs, pair_n)
        if m < room or room >= n * (n - 1) // 2:
            break
        room = min(4 * room, n * (n - 1) // 2)
    if m == 0:
        return out, v, load
    separate_layers_into(x, x_n, v_free, pairs[:m], pair_n[:m], float(thickness), float(mu),
                         cell_radius ** 2, PROPER_GAP, OLD_OVERLAP_RATE, int(passes),
                         out, v, load)
    return out, v, load
