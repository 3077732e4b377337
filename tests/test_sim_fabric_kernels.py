"""The compiled spring projection against the sparse-matrix formula it replaces."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from drake_fold.sim.fabric_kernels import spring_projection_rhs


def _sparse_rhs(x, b0, edges, rest, w):
    n, e = len(x), len(edges)
    L = sp.csr_matrix((np.tile([1.0, -1.0], e), (np.repeat(np.arange(e), 2),
                                                  edges[:, [1, 0]].ravel())), shape=(e, n))
    d = L @ x
    p = d * (rest / np.linalg.norm(d, axis=1))[:, None]
    return b0 + L.T @ (w[:, None] * p)


def test_kernel_equals_the_sparse_formula_on_a_random_mesh():
    rng = np.random.default_rng(7)
    n, e = 60, 150
    x = rng.normal(size=(n, 3))
    b0 = rng.normal(size=(n, 3))
    edges = np.ascontiguousarray(np.array([rng.choice(n, 2, replace=False) for _ in range(e)]),
                                 dtype=np.int64)
    rest = rng.uniform(0.01, 0.1, e)
    w = rng.uniform(10.0, 1000.0, e)
    out = np.empty_like(b0)
    spring_projection_rhs(x, b0, edges, rest, w, out)
    np.testing.assert_allclose(out, _sparse_rhs(x, b0, edges, rest, w), rtol=1e-12, atol=1e-9)


def test_a_spring_at_rest_length_pulls_its_ends_by_its_rest_vector():
    # One spring along x, 2 m long, rest 1 m, k = 5 N/m: L^T W p = (-5, 0, 0) at a, (+5, 0, 0) at b.
    x = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    out = np.empty((2, 3))
    spring_projection_rhs(x, np.zeros((2, 3)), np.array([[0, 1]], dtype=np.int64),
                          np.array([1.0]), np.array([5.0]), out)
    np.testing.assert_allclose(out, [[-5.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
