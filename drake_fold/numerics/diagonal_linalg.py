"""Inverse and solve that take a shortcut for diagonal matrices (the Kalman filters' case).

The estimators' innovation covariances are diagonal by construction: the wrench filter's
``S = P + R`` (F = H = I, diagonal Q and R) and a joint filter's ``S = P_pp + R`` (three
uncoupled axes, isotropic R). LAPACK's LU routines spend most of their time on general
machinery for them; for a diagonal matrix with a finite, non-zero diagonal they return exactly
the reciprocals (inverse) and the quotients (solve), which these give directly. Any other
matrix goes to NumPy's LAPACK routines, so the results are the same for every input.
"""

from __future__ import annotations

import numpy as np

from drake_fold.numerics import vec


def _plain_diagonal(S: np.ndarray) -> np.ndarray | None:
    """S's diagonal if S is square, diagonal, with a finite non-zero diagonal; else None."""
    if S.ndim != 2 or S.shape[0] != S.shape[1]:
        return None
    n = S.shape[0]
    d = S.diagonal()
    if np.count_nonzero(S) != n or np.count_nonzero(d) != n or not vec.all_finite(d):
        return None
    return d


def inverse(S: np.ndarray) -> np.ndarray:
    """``np.linalg.inv(S)``; for a diagonal S the reciprocal of its diagonal (the same values).

    Usable as filterpy's ``KalmanFilter.inv`` hook.
    """
    d = _plain_diagonal(S)
    if d is None:
        return np.linalg.inv(S)
    return np.diag(1.0 / d)


def solve(S: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(S, y)`` for y of shape (n,) or (n, k); for a diagonal S, y over its
    diagonal (the same values)."""
    d = _plain_diagonal(S)
    if d is None:
        return np.linalg.solve(S, y)
    return y / (d if y.ndim == 1 else d[:, None])
