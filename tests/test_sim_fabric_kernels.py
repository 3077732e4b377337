"""The cloth solver's compiled stages against second methods (dense linear algebra, NumPy)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from drake_fold.config.fabric import FabricConfig
from drake_fold.sim.cloth.core import ClothParams, ClothSolver
from drake_fold.sim.cloth.geometry import make_cloth_grid, vertex_normals
from drake_fold.sim.cloth.kernels import (
    banded_cholesky_solve_into,
    spring_energy_change,
    spring_projection_solve,
)


def _solver(resolution=(7, 11)) -> ClothSolver:
    c = FabricConfig()
    grid = make_cloth_grid(c.size, list(resolution), c.areal_density)
    p = ClothParams(c.thickness, c.stretch_stiffness, c.shear_stiffness, c.bend_stiffness,
                    c.damping, c.air_drag, c.friction, c.self_friction, c.grasp_stiffness,
                    c.grasp_damping, 0.75, (0.0, -1.0), (2.0, 1.0), c.iterations)
    return ClothSolver(grid, p, 0.005)


@pytest.mark.parametrize("held", [(), (0,), (3, 40, 76)])
def test_banded_solve_matches_a_dense_solve(held):
    s = _solver()
    n = s.grid.num_particles
    diag = np.zeros(n)
    np.add.at(diag, list(held), s.k_att)
    A = (s.A0 + sp.diags(diag)).toarray()
    rhs = np.random.default_rng(1).standard_normal((n, 3))
    out = np.empty((n, 3))
    banded_cholesky_solve_into(s._factor(held), s.order, rhs, out)
    np.testing.assert_allclose(out, np.linalg.solve(A, rhs), rtol=1e-10, atol=1e-12)


def test_factor_band_is_narrower_than_the_grid_order():
    s = _solver((13, 21))
    # Row-major grid order: the bending stencils reach 2 rows (2 x 21) away.
    assert s.bandwidth <= 2 * 13 + 4 < 2 * 21


def test_one_spring_projection_round_is_the_sparse_formula():
    s = _solver()
    n = s.grid.num_particles
    rng = np.random.default_rng(2)
    y = np.column_stack([s.grid.rest_xy, np.zeros(n)]) + 0.003 * rng.standard_normal((n, 3))
    b0 = rng.standard_normal((n, 3))
    # Second method: the edge-incidence matrix L (+1 at b, -1 at a), p_e = rest_e d_e / |d_e|.
    e = s.edges
    L = sp.csr_matrix((np.tile([1.0, -1.0], len(e)), (np.repeat(np.arange(len(e)), 2),
                                                       e[:, [1, 0]].ravel())), shape=(len(e), n))
    d = L @ y
    p = d * (s.rest / np.linalg.norm(d, axis=1))[:, None]
    expected = np.linalg.solve(s.A0.toarray(), b0 + L.T @ (s.w[:, None] * p))
    x = np.empty_like(y)
    spring_projection_solve(y, b0, e, s.rest, s.w, s._factor(()), s.order, 1, x)
    np.testing.assert_allclose(x, expected, rtol=1e-9, atol=1e-12)


def test_spring_energy_change_splits_each_spring_between_its_ends():
    s = _solver()
    n = s.grid.num_particles
    x0 = np.column_stack([s.grid.rest_xy, np.zeros(n)])
    x1 = x0.copy()
    x1[5] += [0.0, 0.0, 0.004]
    de = spring_energy_change(x0, x1, s.edges, s.rest, s.w)

    def energy(x):
        d = x[s.edges[:, 1]] - x[s.edges[:, 0]]
        return 0.5 * s.w * (np.linalg.norm(d, axis=1) - s.rest) ** 2
    assert de.sum() == pytest.approx(energy(x1).sum() - energy(x0).sum(), rel=1e-12)
    moved = (s.edges == 5).any(axis=1)
    assert de[5] == pytest.approx(0.5 * (energy(x1)[moved].sum() - energy(x0)[moved].sum()))
    far = np.setdiff1d(np.arange(n), s.edges[moved].ravel())
    assert np.all(de[far] == 0.0)


def test_vertex_normals_of_a_tilted_plane_are_its_normal():
    grid = make_cloth_grid([0.3, 0.5], [7, 11], 0.2)
    n = grid.num_particles
    xy = grid.rest_xy
    slope = 0.4
    x = np.column_stack([xy, slope * xy[:, 0]])
    expected = np.array([-slope, 0.0, 1.0]) / np.hypot(slope, 1.0)
    np.testing.assert_allclose(vertex_normals(grid, x), np.tile(expected, (n, 1)), atol=1e-12)
    collapsed = np.zeros((n, 3))
    np.testing.assert_array_equal(vertex_normals(grid, collapsed), np.tile([0.0, 0.0, 1.0], (n, 1)))


def test_banded_factor_matches_lapack_and_refuses_an_indefinite_matrix():
    import scipy.linalg

    from drake_fold.sim.cloth.kernels import banded_cholesky_factor

    rng = np.random.default_rng(4)
    n, bw = 40, 5
    B = np.zeros((n, n))
    for k in range(bw + 1):
        B += np.diag(rng.uniform(-1.0, 1.0, n - k), k)
    A = B + B.T + 4.0 * bw * np.eye(n)  # banded, diagonally dominant: positive definite
    At = np.zeros((n, bw + 1))
    lapack = np.zeros((bw + 1, n))
    for j in range(n):
        for i in range(max(0, j - bw), j + 1):
            At[j, bw + i - j] = lapack[bw + i - j, j] = A[i, j]
    U = banded_cholesky_factor(At)
    np.testing.assert_allclose(U, scipy.linalg.cholesky_banded(lapack, lower=False).T,
                               rtol=1e-12, atol=1e-14)
    At[7, bw] = -1.0
    with pytest.raises(ValueError, match="positive definite"):
        banded_cholesky_factor(At)
