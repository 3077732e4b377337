"""Small discrete-time SISO state-space algebra for the stability analysis (pure numpy).

A block maps an input sequence ``u[k]`` to ``y[k]`` with ``x[k+1] = A x[k] + B u[k]`` and
``y[k] = C x[k] + D u[k]``, all at one sample period. Only what the collaboration loop needs is
here: series connection, unit negative feedback, integer delay lines, frequency response. It is
kept in numpy (not python-control) because the stability maps evaluate thousands of loops;
``tests/test_analysis_stability_lti.py`` checks it against python-control.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Lti:
    """A discrete-time SISO linear system ``(A, B, C, D)`` (one sample period)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float

    @staticmethod
    def make(A, B, C, D) -> Lti:
        """Build from array-likes, shaping B as a column and C as a row."""
        A = np.atleast_2d(np.asarray(A, dtype=float))
        n = A.shape[0] if A.size else 0
        A = A.reshape(n, n)
        B = np.asarray(B, dtype=float).reshape(n, 1)
        C = np.asarray(C, dtype=float).reshape(1, n)
        return Lti(A, B, C, float(D))

    @staticmethod
    def gain(k: float) -> Lti:
        """A static gain ``y = k u``."""
        return Lti(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), float(k))

    @property
    def order(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A``."""
        return np.linalg.eigvals(self.A) if self.order else np.zeros(0, dtype=complex)

    def response(self, z: np.ndarray) -> np.ndarray:
        """Transfer function value ``C (zI − A)⁻¹ B + D`` at the complex points ``z``."""
        z = np.atleast_1d(np.asarray(z, dtype=complex))
        if self.order == 0:
            return np.full(z.shape, self.D, dtype=complex)
        # Diagonalise once when possible (fast over many frequencies); fall back to solves.
        w, V = np.linalg.eig(self.A)
        if np.linalg.cond(V) < 1e8:
            cb = (self.C @ V).ravel() * np.linalg.solve(V, self.B).ravel()
            return (cb[None, :] / (z[:, None] - w[None, :])).sum(axis=1) + self.D
        eye = np.eye(self.order)
        out = np.empty(z.shape, dtype=complex)
        for i, zi in enumerate(z):
            out[i] = (self.C @ np.linalg.solve(zi * eye - self.A, self.B))[0, 0] + self.D
        return out


def series(*blocks: Lti) -> Lti:
    """The blocks in series, signal flowing from the first to the last."""
    out = blocks[0]
    for g in blocks[1:]:
        n1, n2 = out.order, g.order
        A = np.zeros((n1 + n2, n1 + n2))
        A[:n1, :n1] = out.A
        A[n1:, :n1] = g.B @ out.C
        A[n1:, n1:] = g.A
        B = np.vstack([out.B, g.B * out.D])
        C = np.hstack([g.D * out.C, g.C])
        out = Lti(A, B, C, g.D * out.D)
    return out


def negative_feedback_matrix(loop: Lti) -> np.ndarray:
    """State matrix of the loop closed by unit negative feedback (``u = r − y``).

    Raises:
        ValueError: the loop has a direct feed-through of −1 (algebraic loop).
    """
    if abs(1.0 + loop.D) < 1e-12:
        raise ValueError("algebraic loop: 1 + D = 0")
    s = 1.0 / (1.0 + loop.D)
    return loop.A - s * (loop.B @ loop.C)


def delay_line(n: int) -> Lti:
    """``z^-n`` as a shift register of ``n`` states (a unit gain for ``n = 0``)."""
    if n < 0:
        raise ValueError(f"delay must be >= 0 samples, got {n}")
    if n == 0:
        return Lti.gain(1.0)
    A = np.eye(n, k=-1)
    B = np.zeros(n)
    B[0] = 1.0
    C = np.zeros(n)
    C[-1] = 1.0
    return Lti.make(A, B, C, 0.0)


def fractional_delay(samples: float) -> Lti:
    """A delay of ``samples`` (≥ 0, not necessarily whole) periods.

    The whole part is a shift register; the fractional part ``f`` is the linear interpolation
    ``(1 − f) + f z⁻¹``, which is exact for a zero-order-held signal that is integrated
    afterwards (the robot's position) and adds no poles.
    """
    if not np.isfinite(samples) or samples < 0:
        raise ValueError(f"delay must be finite and >= 0 samples, got {samples}")
    n = int(np.floor(samples + 1e-9))
    f = samples - n
    line = delay_line(n)
    if f < 1e-9:
        return line
    fir = Lti.make([[0.0]], [1.0], [f], 1.0 - f)
    return series(line, fir)


def first_order_lag(alpha: float) -> Lti:
    """``y[k+1] = (1 − α) y[k] + α u[k]``, output ``y[k]`` (strictly proper, unit DC gain)."""
    return Lti.make([[1.0 - alpha]], [alpha], [1.0], 0.0)
