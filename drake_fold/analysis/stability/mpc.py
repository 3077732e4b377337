"""The collaborative MPC's linear feedback near its unconstrained operating point (one axis).

Away from its constraints (speed, acceleration, workspace, edge length) the QP of
:mod:`drake_fold.control.mpc_core` is an unconstrained quadratic in the knot velocities
``v_1..v_N`` (step ``h``), with ``p_k = p_{k−1} + h (v_{k−1} + v_k) / 2`` and the cost
``Σ w_k (p_k − r)² + w_v Σ (v_k − ṙ)² + w_a Σ (v_k − v_{k−1})²`` (``w_N`` has the terminal
factor). Eliminating the positions (``p = 1 p₀ + c v₀ + G v``) gives
``v* = −H⁻¹ g`` with ``H = 2 (Gᵀ W G + w_v I + w_a ΔᵀΔ)``, linear in ``(p₀, v₀, r)``; its first
knot is the feedback law ``v₁ = a_p p₀ + a_v v₀ + a_r r`` (``a_p = −a_r``).

The follower applies the plan once per controller tick ``T`` by evaluating the piecewise-linear
velocity at ``T``: ``v₀⁺ = v₀ + (T/h)(v₁ − v₀)`` and ``p₀⁺ = p₀ + T (v₀ + v₀⁺) / 2``; the new
``p₀⁺`` is the command, and the plan state ``(p₀, v₀)`` is the command state (the measured
pose only re-synchronises it after large deviations). So the MPC is a two-state linear system
from the reference ``r`` (hand + edge + admittance offset) to the command.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_fold.analysis.stability.models import FollowerModel


@dataclasses.dataclass(frozen=True)
class MpcGains:
    """First-knot feedback ``v₁ = a_p p₀ + a_v v₀ + a_r r + a_rv ṙ`` of the unconstrained MPC.

    ``a_rv`` is the gain on a reference velocity that is constant over the horizon (an affine
    term: it moves the operating point, not the poles).
    """

    a_p: float
    a_v: float
    a_r: float
    a_rv: float = 0.0
    source: str = "analytic"


def unconstrained_mpc_gains(horizon: int, step: float, position_weight: float,
                            velocity_weight: float, acceleration_weight: float,
                            terminal_weight: float) -> MpcGains:
    """The MPC's first-knot linear feedback from its cost (see the module docstring).

    Args:
        horizon: number of knots N [-].
        step: knot spacing h [s].
        position_weight: w_p [1/m²]; the last knot has ``(1 + terminal_weight) w_p``.
        velocity_weight: w_v [s²/m²].
        acceleration_weight: w_a on velocity changes per knot [s²/m²].
        terminal_weight: extra factor on the last position error [-].
    """
    N, h = int(horizon), float(step)
    G = np.tril(np.full((N, N), h), k=-1) + np.eye(N) * (0.5 * h)
    c = np.full(N, 0.5 * h)
    one = np.ones(N)
    w = np.full(N, position_weight)
    w[-1] *= 1.0 + terminal_weight
    W = np.diag(w)
    Dd = np.eye(N) - np.eye(N, k=-1)
    e1 = np.zeros(N)
    e1[0] = 1.0
    H = 2.0 * (G.T @ W @ G + velocity_weight * np.eye(N) + acceleration_weight * Dd.T @ Dd)
    # g = gp p0 + gv v0 + gr r
    gp = 2.0 * G.T @ W @ one
    gv = 2.0 * G.T @ W @ c - 2.0 * acceleration_weight * e1
    gr = -gp
    Hinv_row = np.linalg.solve(H, e1)  # H symmetric: first row of H⁻¹
    grv = -2.0 * velocity_weight * one
    return MpcGains(float(-Hinv_row @ gp), float(-Hinv_row @ gv), float(-Hinv_row @ gr),
                    float(-Hinv_row @ grv))


def mpc_follower(gains: MpcGains, period: float, step: float) -> FollowerModel:
    """The MPC follower as a linear system (state ``[p₀, v₀]``, input ``r``, output ``p₀⁺``).

    Args:
        gains: first-knot feedback.
        period: controller tick T [s].
        step: knot spacing h [s].
    """
    T, h = float(period), float(step)
    s = min(T / h, 1.0)
    # v1 = a_p p + a_v v + a_r r ; v+ = v + s (v1 − v) ; p+ = p + T (v + v+)/2
    Av = np.array([s * gains.a_p, 1.0 - s + s * gains.a_v])
    bv = s * gains.a_r
    Ap = np.array([1.0, T]) + 0.5 * T * Av
    Ap[1] -= 0.5 * T  # p+ = p + T v/2 + T v+/2 → coefficient of v: T/2 + T/2·Av[1]
    bp = 0.5 * T * bv
    A = np.vstack([Ap, Av])
    B = np.array([bp, bv])
    return FollowerModel(A, B, A[0], float(B[0]), f"mpc({gains.source})")


def mpc_follower_from_preset(mpc_preset, period: float) -> FollowerModel:
    """The follower model of a :class:`~drake_fold.control.presets.MpcPreset` (analytic)."""
    g = unconstrained_mpc_gains(mpc_preset.horizon, mpc_preset.step,
                                mpc_preset.position_weight, mpc_preset.velocity_weight,
                                mpc_preset.acceleration_weight, mpc_preset.terminal_weight)
    return mpc_follower(g, period, mpc_preset.step)
