"""Stability figures of the force loop: poles, gain/phase/delay margins, passivity.

All figures come from :func:`~drake_fold.analysis.stability.models.open_loop` (the linear
discrete-time loop at the command period). Conventions:

* **spectral radius**: the largest |eigenvalue| of the closed loop (stable iff < 1);
* **gain margin**: the factor on the force law (its ``gain_scale``) at which the loop becomes
  unstable, ``1 / max |L|`` over the phase crossovers (``L`` real and negative), in dB;
* **phase margin**: the smallest ``180° + ∠L`` over the gain crossovers (``|L| = 1``);
* **delay margin**: the extra transport delay the loop tolerates, ``min PM_i / ω_i`` over the
  gain crossovers [s] (0 if the loop is unstable, ∞ if ``|L| < 1`` everywhere);
* **passivity**: the robot's driving-point admittance at the grasp point,
  ``Y(z) = v / F`` (velocity per force, delays and robot lag included), is positive real if
  ``Re Y(e^{jωT}) ≥ 0`` for all ``ω`` up to Nyquist; then the robot coupled to any passive
  person and cloth is stable. The band where it is passive is reported.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import brentq

from drake_fold.analysis.stability.lti import (
    negative_feedback_matrix,
    series,
)
from drake_fold.analysis.stability.models import (
    LoopParameters,
    force_filter_block,
    force_law_block,
    open_loop,
    robot_block,
)

_N_GRID = 4000


@dataclasses.dataclass(frozen=True)
class Margins:
    """Classical margins of one loop (``inf`` when there is no crossover)."""

    gain_margin_db: float
    phase_margin_deg: float
    delay_margin: float
    gain_crossover_hz: float
    phase_crossover_hz: float


@dataclasses.dataclass(frozen=True)
class Passivity:
    """Positive-real test of the robot's driving-point admittance ``Y = v / F``.

    Attributes:
        passive: ``Re Y ≥ 0`` over the whole band up to Nyquist.
        passive_up_to_hz: the lowest frequency where ``Re Y`` turns negative (Nyquist if never).
        min_real: the smallest ``Re Y`` [m/(N·s)].
        law_passive: the force law alone (no delays, no robot lag) is positive real.
    """

    passive: bool
    passive_up_to_hz: float
    min_real: float
    law_passive: bool


@dataclasses.dataclass(frozen=True)
class StabilityResult:
    """Everything reported for one preset."""

    name: str
    stable: bool
    spectral_radius: float
    margins: Margins
    passivity: Passivity
    parameters: LoopParameters

    def summary(self) -> dict:
        """The JSON entry ``{"name","stable","gain_margin_db","phase_margin_deg",
        "delay_margin_ms","spectral_radius"}`` plus details (``inf`` → ``None``)."""
        m, p, q = self.margins, self.passivity, self.parameters
        return {
            "name": self.name,
            "stable": bool(self.stable),
            "gain_margin_db": _finite_or_none(m.gain_margin_db),
            "phase_margin_deg": _finite_or_none(m.phase_margin_deg),
            "delay_margin_ms": _finite_or_none(m.delay_margin * 1e3),
            "spectral_radius": float(self.spectral_radius),
            "gain_crossover_hz": _finite_or_none(m.gain_crossover_hz),
            "passive": bool(p.passive),
            "passive_up_to_hz": float(p.passive_up_to_hz),
            "law_passive": bool(p.law_passive),
            "command_rate_hz": 1.0 / q.period,
            "law": q.law,
            "cloth_stiffness_n_per_m": q.cloth_stiffness,
            "loop_delay_ms": q.loop_delay * 1e3,
            "kinect_latency_ms_feedforward": q.kinect_latency * 1e3,
            "velocity_gain_mm_per_s_per_n": q.velocity_gain * 1e3,
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def closed_loop_matrix(p: LoopParameters) -> np.ndarray:
    """State matrix of the closed force loop (delay line included)."""
    return negative_feedback_matrix(open_loop(p, include_delay=True))


def spectral_radius(p: LoopParameters) -> float:
    """Largest closed-loop |eigenvalue| (stable iff < 1)."""
    ev = np.linalg.eigvals(closed_loop_matrix(p))
    return float(np.max(np.abs(ev))) if ev.size else 0.0


def loop_response(p: LoopParameters, theta: np.ndarray, extra_delay: float = 0.0) -> np.ndarray:
    """``L(e^{jθ})`` at normalised frequencies ``θ = ωT`` [rad/sample].

    The transport delay is applied analytically (``e^{−jθ n}`` and the interpolated fraction),
    ``extra_delay`` [s] as an exact ``e^{−jωτ}``.
    """
    theta = np.asarray(theta, dtype=float)
    z = np.exp(1j * theta)
    rational = open_loop(p, include_delay=False).response(z)
    d = p.loop_delay / p.period
    n = math.floor(d + 1e-9)
    f = d - n
    delay = z ** (-n) * ((1.0 - f) + f / z)
    return rational * delay * np.exp(-1j * theta * extra_delay / p.period)


def _crossings(fun, theta: np.ndarray, values: np.ndarray) -> list[float]:
    idx = np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]
    roots = []
    for i in idx:
        try:
            roots.append(brentq(fun, theta[i], theta[i + 1], xtol=1e-12))
        except ValueError:
            continue
    return roots


def margins(p: LoopParameters) -> Margins:
    """Gain, phase and delay margins of the loop (see the module docstring)."""
    theta = np.unique(np.concatenate([np.geomspace(1e-7, math.pi, _N_GRID),
                                      np.linspace(1e-3, math.pi, _N_GRID)]))
    L = loop_response(p, theta)

    def mag_db(t):
        return 20.0 * math.log10(max(abs(loop_response(p, np.array([t]))[0]), 1e-300))

    def imag(t):
        return float(loop_response(p, np.array([t]))[0].imag)

    mags = 20.0 * np.log10(np.maximum(np.abs(L), 1e-300))
    gc = _crossings(mag_db, theta, mags)
    pc = [t for t in _crossings(imag, theta, L.imag)
          if loop_response(p, np.array([t]))[0].real < 0]
    if L[-1].real < 0 and abs(L[-1].imag) < 1e-9 * max(abs(L[-1]), 1e-300):
        pc.append(math.pi)
    if pc:
        mags_pc = [abs(loop_response(p, np.array([t]))[0]) for t in pc]
        i = int(np.argmax(mags_pc))
        gm_db = -20.0 * math.log10(max(mags_pc[i], 1e-300))
        pc_hz = pc[i] / (2 * math.pi * p.period)
    else:
        gm_db, pc_hz = math.inf, math.nan
    if gc:
        pms, dms = [], []
        for t in gc:
            ang = math.degrees(np.angle(loop_response(p, np.array([t]))[0]))
            pm = (ang + 180.0 + 180.0) % 360.0 - 180.0
            pms.append(pm)
            dms.append(math.radians(pm) / (t / p.period) if pm > 0 else 0.0)
        i = int(np.argmin(pms))
        pm_deg, gc_hz = pms[i], gc[i] / (2 * math.pi * p.period)
        dm = min(dms)
    else:
        pm_deg, gc_hz, dm = math.inf, math.nan, math.inf
    return Margins(gm_db, pm_deg, dm, gc_hz, pc_hz)


def admittance_response(p: LoopParameters, theta: np.ndarray, with_loop_path: bool = True
                        ) -> np.ndarray:
    """Driving-point admittance ``Y(e^{jθ}) = v / F`` of the robot at the grasp point.

    Args:
        p: loop parameters (the cloth stiffness is not used: ``Y`` is the robot's side).
        theta: normalised frequencies [rad/sample].
        with_loop_path: include force filter, follower, delays and robot lag (``False``: the
            force law alone, the commanded offset's velocity).
    """
    z = np.exp(1j * np.asarray(theta, dtype=float))
    if with_loop_path:
        chain = series(force_filter_block(p), force_law_block(p), p.follower.lti(),
                       robot_block(p))
        d = p.loop_delay / p.period
        n = math.floor(d + 1e-9)
        f = d - n
        pos = chain.response(z) * z ** (-n) * ((1.0 - f) + f / z)
    else:
        pos = force_law_block(p).response(z)
    return pos * (1.0 - 1.0 / z) / p.period


def passivity(p: LoopParameters) -> Passivity:
    """Positive-real test of the robot's admittance over ``(0, π/T]``."""
    theta = np.linspace(1e-5, math.pi, _N_GRID)
    re = admittance_response(p, theta).real
    scale = max(np.max(np.abs(re)), 1e-300)
    neg = np.nonzero(re < -1e-9 * scale)[0]
    up_to = theta[neg[0]] / (2 * math.pi * p.period) if neg.size else 0.5 / p.period
    law_re = admittance_response(p, theta, with_loop_path=False).real
    law_ok = bool(np.all(law_re >= -1e-9 * max(np.max(np.abs(law_re)), 1e-300)))
    return Passivity(bool(neg.size == 0), float(up_to), float(np.min(re)), law_ok)


def analyze(p: LoopParameters) -> StabilityResult:
    """Poles, margins and passivity of one loop."""
    rho = spectral_radius(p)
    m = margins(p)
    if rho >= 1.0:
        m = dataclasses.replace(m, delay_margin=0.0)
    return StabilityResult(p.name, bool(rho < 1.0), rho, m, passivity(p), p)


def critical_gain_scale(p: LoopParameters, hi: float = 1e4, tol: float = 1e-4) -> float:
    """Smallest ``gain_scale`` (relative to ``p``'s) that makes the loop unstable, by
    bisection on the spectral radius (independent of the frequency-domain margins).

    Returns ``inf`` if still stable at ``hi``.
    """

    def unstable(s: float) -> bool:
        return spectral_radius(p.with_(gain_scale=p.gain_scale * s)) >= 1.0

    if not unstable(hi):
        return math.inf
    lo_s, hi_s = 0.0, hi
    while hi_s - lo_s > tol * max(hi_s, 1e-12):
        mid = 0.5 * (lo_s + hi_s) if hi_s / max(lo_s, 1e-12) < 4 else math.sqrt(
            max(lo_s, 1e-6) * hi_s)
        if unstable(mid):
            hi_s = mid
        else:
            lo_s = mid
    return 0.5 * (lo_s + hi_s)


def delayed_integrator_gain_limit(d: int) -> float:
    """Closed-form gain limit of ``x[k+1] = x[k] − K x[k−d]``: stable iff ``0 < K < K*``.

    The characteristic polynomial ``z^{d+1} − z^d + K`` has a root on the unit circle when
    ``K = e^{jωd}(1 − e^{jω})`` is real and positive: ``|1 − e^{jω}| = 2 sin(ω/2)`` and
    ``∠ = dω + (ω − π)/2 = 0`` give ``ω = π/(2d+1)`` and ``K* = 2 sin(π / (2(2d+1)))``
    (``d = 0``: ``K* = 2``).
    """
    if d < 0:
        raise ValueError(f"d must be >= 0, got {d}")
    return 2.0 * math.sin(math.pi / (2.0 * (2 * d + 1)))
