"""Describing-function (DF) boundary of the force loop with the force law's nonlinearities.

The linear analysis (:mod:`stability`) ignores what bounds the real loop: the force-error dead
zone, the admittance's speed and offset caps (the original's per-tick step clamp). A
first-harmonic balance puts them back. For an oscillation of the edge force with amplitude
``E`` [N] at the loop's phase crossover ``θ = ωT`` (where ``L(e^{jθ})`` is real and negative)
the nonlinearities act as real gains:

* dead zone of width ``δ`` on the filtered force error ``E' = |F(θ)| E`` (``F``: the wrench
  smoother and force low-pass), with ``r = δ / E'`` (``E' > δ``, else 0):

  - *subtracting* (the mass–damper: the error shortened by ``δ``)
    ``N = 1 − (2/π) (asin r + r √(1 − r²))``;
  - *gating* (the original's per-axis test: the error passes whole beyond ``δ``)
    ``N = 1 − (2/π) (asin r − r √(1 − r²))``;
* a saturation at ``c`` of a signal whose linear amplitude is ``X`` (``ρ = c / X`` < 1)
  ``N = (2/π) (asin ρ + ρ √(1 − ρ²))``, for the law's offset ``X = |A(θ)| N_dz E'`` (``A``: the
  law's offset per force error). Its caps — ``max_offset``, the speed cap ``max_speed`` (the
  offset's speed is ``|1 − e^{−jθ}| X / T``), the original's step per tick
  ``clamp_horizontal`` (``|1 − e^{−jθ}| X``) and the follower's acceleration limit
  ``max_acceleration`` (``|1 − e^{−jθ}|² X / T²``) — scale the same sine, so they act as one
  saturation at the tightest (:func:`offset_cap`).

The loop sustains an oscillation (a limit cycle) iff ``G(E) = |L(e^{jθ})| N_dz N_caps = 1``
for some ``E``. With a dead zone ``G`` is 0 for small ``E``; it falls again where the caps
bind. The first crossing is the amplitude an excitation must reach to start a cycle, the last
the cycle's amplitude ``E_c``. The loop is *DF-unstable* iff a cycle exists whose edge-force
amplitude reaches :data:`CYCLE_AMPLITUDE_MIN` (0.5 N, the amplitude the full-loop measurement
resolves, :mod:`oscillation`): a smaller one, bounded by the follower's acceleration
limit, is reported (``cycle_amplitude_n``) but counted as stable. With the acceleration cap the
cycle's amplitude stops growing with the gain at about ``(4/π) k a / ω²`` (``k`` the loop's
cloth stiffness, ``a`` the limit, ``ω`` the cycle's frequency). Without dead zone and caps
``G = |L|`` and the existence test is the linear gain margin. ``G`` grows with the gain scale
(``s · N_sat(s x)`` is non-decreasing), so the DF boundary is found by bisection. The arm's own
speed limits are left out.

*Operating point.* A follower with hand feed-forward (the MPC, the original) moves with the
hand by itself, so the force error oscillates about zero, inside the dead zone, and the
closed forms above apply. The admittance-only follower is dragged by the tension: while the
person carries at ``v`` its law runs at ``v`` on an error ``δ + D v / s`` beyond the dead zone
(:func:`operating_bias`). About that bias a small oscillation sees the dead zone's full slope
and the speed cap's headroom ``max_speed − v``; their gains are then the first harmonics of
the biased maps, computed by quadrature (:func:`first_harmonic_gain`), and small cycles obey
the linear boundary.

This is the standard first-harmonic approximation (each nonlinearity's gain taken at the
amplitude the linear path hands it); it is checked against the full closed loop by
``--validate-full`` (:mod:`full`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.analysis.stability import loop_response, margins
from drake_fold.analysis.stability.models import (
    LoopParameters,
    force_filter_block,
    force_law_block,
)

#: Edge-force amplitudes searched [N] (log grid).
AMPLITUDES = np.geomspace(1e-3, 1e3, 1200)
#: A limit cycle counts as an instability from this edge-force amplitude on [N] (the full-loop
#: measurement's ``AMPLITUDE_MIN``).
CYCLE_AMPLITUDE_MIN = 0.5


def dead_zone_gain(amplitude: np.ndarray, width: float, gating: bool = False) -> np.ndarray:
    """DF of a dead zone of ``width`` for a sine of ``amplitude`` (same unit) [-].

    ``gating``: the signal passes whole beyond the width (else it is shortened by it).
    """
    a = np.asarray(amplitude, dtype=float)
    if width <= 0.0:
        return np.ones_like(a)
    r = np.clip(width / np.maximum(a, 1e-300), 0.0, 1.0)
    root = r * np.sqrt(1.0 - r * r)
    n = 1.0 - (2.0 / math.pi) * (np.arcsin(r) + (-root if gating else root))
    return np.where(a > width, n, 0.0)


def saturation_gain(amplitude: np.ndarray, limit: float) -> np.ndarray:
    """DF of a saturation at ``±limit`` for a sine of ``amplitude`` (same unit); ``limit`` ≤ 0
    means no saturation [-]."""
    a = np.asarray(amplitude, dtype=float)
    if limit <= 0.0:
        return np.ones_like(a)
    rho = np.clip(limit / np.maximum(a, 1e-300), 0.0, 1.0)
    n = (2.0 / math.pi) * (np.arcsin(rho) + rho * np.sqrt(1.0 - rho * rho))
    return np.where(a > limit, n, 1.0)


@dataclasses.dataclass(frozen=True)
class DfResult:
    """The first-harmonic balance of one loop.

    Attributes:
        unstable: a limit cycle of at least :data:`CYCLE_AMPLITUDE_MIN` exists.
        cycle: a limit cycle of any amplitude exists (``max G ≥ 1``).
        max_gain: ``max_E G(E)`` [-].
        frequency_hz: the phase crossover used [Hz] (nan: none, the loop cannot oscillate).
        start_amplitude_n: smallest edge-force amplitude with ``G ≥ 1`` [N] (None: stable).
        cycle_amplitude_n: largest such amplitude, the limit cycle's [N] (None: stable).
    """

    unstable: bool
    cycle: bool
    max_gain: float
    frequency_hz: float
    start_amplitude_n: float | None
    cycle_amplitude_n: float | None


def first_harmonic_gain(fun, bias: float, amplitude: np.ndarray, samples: int = 512
                        ) -> np.ndarray:
    """``(1/(πA)) ∫ f(b + A sin θ) sin θ dθ`` over one period: the DF of the static map ``fun``
    for a sine of ``amplitude`` about ``bias`` (midpoint rule; exact for trigonometric
    polynomials of degree < ``samples``) [-]."""
    a = np.asarray(amplitude, dtype=float)
    th = (np.arange(samples) + 0.5) * (2.0 * math.pi / samples)
    s = np.sin(th)
    y = fun(bias + a[:, None] * s[None, :])
    return (y * s[None, :]).mean(axis=1) * 2.0 / np.maximum(a, 1e-300)


def _dead_zone(width: float):
    return lambda x: np.sign(x) * np.maximum(np.abs(x) - width, 0.0)


def _clip(limit: float):
    return lambda x: np.clip(x, -limit, limit)


def operating_bias(p: LoopParameters, carry_speed: float) -> tuple[float, float]:
    """(force error [N], law speed [m/s]) about which the loop oscillates while the person
    carries at ``carry_speed`` [m/s]. A follower with hand feed-forward moves with the hand
    by itself (both 0); the admittance-only follower is dragged by the tension, so its law
    runs at the carry speed on an error ``dead_zone + D v / s`` (mass–damper steady state)."""
    if p.hand_feedforward or carry_speed <= 0.0 or p.law != "mass_damper":
        return 0.0, 0.0
    v = float(carry_speed)
    return p.dead_zone + p.damping / p.gain_scale * v, v


def loop_gain_curve(p: LoopParameters, carry_speed: float = 0.0) -> tuple[np.ndarray, float]:
    """``G(E)`` over :data:`AMPLITUDES` and the phase-crossover frequency [Hz] of ``p``, the
    person carrying at ``carry_speed`` [m/s] (:func:`operating_bias`)."""
    m = margins(p)
    if not math.isfinite(m.phase_crossover_hz):
        return np.zeros_like(AMPLITUDES), math.nan
    theta = 2.0 * math.pi * m.phase_crossover_hz * p.period
    z = np.exp(1j * theta)
    loop = abs(loop_response(p, np.array([theta]))[0])
    filt = abs(force_filter_block(p).response(z)[0])
    law = abs(force_law_block(p).response(z)[0])  # offset per force error [m/N]
    diff = abs(1.0 - 1.0 / z)  # one tick's change per unit amplitude [-]
    e_in = filt * AMPLITUDES
    b_e, b_v = operating_bias(p, carry_speed)
    if b_e == 0.0:
        n_dz = dead_zone_gain(e_in, p.dead_zone, gating=p.law == "proportional")
        offset = law * n_dz * e_in  # the law's linear offset amplitude [m]
        return loop * n_dz * saturation_gain(offset, offset_cap(p, diff)), float(
            m.phase_crossover_hz)
    # About a bias (the admittance-only follower): the offset is the motion itself (its cap
    # ends the fold, it does not clip the cycle); the speed cap clips speed b_v + V sin.
    n_dz = first_harmonic_gain(_dead_zone(p.dead_zone), b_e, e_in) if p.dead_zone > 0 \
        else np.ones_like(e_in)
    speed = law * n_dz * e_in * diff / p.period
    n_v = first_harmonic_gain(_clip(p.max_speed), b_v, speed) if p.max_speed > 0 \
        else np.ones_like(e_in)
    accel = speed * n_v * diff / p.period
    n_a = saturation_gain(accel, p.max_acceleration)
    return loop * n_dz * n_v * n_a, float(m.phase_crossover_hz)


def offset_cap(p: LoopParameters, diff: float) -> float:
    """The caps on the law's offset, its speed, its step per tick and the follower's
    acceleration as one cap on the offset's amplitude at the frequency where one tick changes a unit sine by ``diff`` [m] (0: none).

    At one frequency the three are the same sine scaled, so they act as one saturation at the
    tightest of them (a product of their DFs would count the same clipping more than once).
    """
    caps = [c for c in (p.max_offset, p.max_speed * p.period / diff if p.max_speed > 0 else 0.0,
                        p.step_clamp / diff if p.step_clamp > 0 else 0.0,
                        p.max_acceleration * p.period ** 2 / diff ** 2
                        if p.max_acceleration > 0 else 0.0) if c > 0.0]
    return min(caps) if caps else 0.0


def describing_function(p: LoopParameters, carry_speed: float = 0.0) -> DfResult:
    """The first-harmonic balance of the loop ``p``, the person carrying at ``carry_speed``
    [m/s] (module docstring)."""
    g, f_hz = loop_gain_curve(p, carry_speed)
    hit = np.nonzero(g >= 1.0)[0]
    cycle = float(AMPLITUDES[hit[-1]]) if hit.size else None
    return DfResult(cycle is not None and cycle >= CYCLE_AMPLITUDE_MIN, bool(hit.size),
                    float(np.max(g)), f_hz, float(AMPLITUDES[hit[0]]) if hit.size else None,
                    cycle)


def df_critical_gain_scale(p: LoopParameters, carry_speed: float = 0.0, hi: float = 1e4,
                           rel_tol: float = 1e-3) -> float:
    """Smallest gain scale (relative to ``p``'s) with a limit cycle, the person carrying at
    ``carry_speed`` [m/s]; ``inf`` if none up to ``hi``."""

    def unstable(s: float) -> bool:
        return describing_function(p.with_(gain_scale=p.gain_scale * s), carry_speed).unstable

    if not unstable(hi):
        return math.inf
    lo_s, hi_s = 1e-6, hi
    while hi_s / lo_s > 1.0 + rel_tol:
        mid = math.sqrt(lo_s * hi_s)
        lo_s, hi_s = (lo_s, mid) if unstable(mid) else (mid, hi_s)
    return math.sqrt(lo_s * hi_s)
