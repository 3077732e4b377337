"""Time-domain check of the linear predictions: the force loop with its nonlinear pieces.

For a grid of (gain scale, transport delay) points the loop is simulated sample by sample,
vectorised over the grid points, with what the linear model leaves out:

* the cloth goes slack: ``F = k_c · max(h − r, 0)`` (the loop opens);
* the force error's dead zone (vector dead zone for the admittance, the original's per-axis
  rule for the proportional law) and its saturation;
* the admittance's velocity and offset saturation, the proportional law's step clamp;
* the MPC follower's acceleration and speed limits on its first knot;
* the transport delay as a whole-sample ring buffer of the measured force.

The operating point is the fold itself: the person holds the cloth taut at the pretension,
pulls it by ``ΔF`` at ``t = 0`` and then carries it at a constant speed (the followers with
hand feed-forward see the hand's motion, the admittance-only follower is dragged by the
tension), so the force error sits outside the dead zone as in use. A point *converges* if the
cloth is taut at the end and the tension settles: over the last quarter of the run it varies
by less than a tolerance, or by less than half of what it did in the second quarter (a slow
but decaying transient). Otherwise (growth, limit cycle, lost tension) it does not. The prediction is the linear model's spectral radius < 1; ``agreement`` is the fraction of
points where both say the same.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.analysis.stability import spectral_radius
from drake_fold.analysis.stability.models import LoopParameters
from drake_fold.analysis.stability.mpc import MpcGains


@dataclasses.dataclass(frozen=True)
class MpcLimits:
    """The MPC follower's first-knot law and limits for the simulation."""

    gains: MpcGains
    step: float
    max_speed: float
    max_acceleration: float


@dataclasses.dataclass(frozen=True)
class ValidationResult:
    """Outcome of a validation grid."""

    name: str
    gain_scales: np.ndarray
    delays: np.ndarray
    predicted_stable: np.ndarray
    simulated_converged: np.ndarray
    stable_only: np.ndarray

    @property
    def agreement_stable_only(self) -> float:
        """Agreement of the bare ρ < 1 prediction with the simulation."""
        return float(np.mean(self.stable_only == self.simulated_converged))

    @property
    def points(self) -> int:
        """Number of grid points."""
        return int(self.predicted_stable.size)

    @property
    def agreement(self) -> float:
        """Fraction of points where prediction and simulation agree."""
        return float(np.mean(self.predicted_stable == self.simulated_converged))

    def summary(self) -> dict:
        """JSON-ready summary with the mismatching points."""
        bad = np.nonzero(self.predicted_stable != self.simulated_converged)
        return {
            "name": self.name, "points": self.points, "agreement": self.agreement,
            "agreement_stable_only": self.agreement_stable_only,
            "predicted_stable": int(self.predicted_stable.sum()),
            "simulated_converged": int(self.simulated_converged.sum()),
            "mismatches": [{"gain_scale": float(self.gain_scales[i]),
                            "delay_ms": float(self.delays[i] * 1e3),
                            "predicted_stable": bool(self.predicted_stable[i])}
                           for i in bad[0]],
        }


def hand_speed(p: LoopParameters, gain_scales: np.ndarray) -> np.ndarray:
    """Carry speed of the simulated person per point [m/s].

    0.1 m/s, less where a limit would make the operating point unreachable: the original's
    step clamp, and for a follower dragged by the tension alone (no hand feed-forward) the
    admittance speed limit and the force error it needs (``D v / s`` below half the
    saturation).
    """
    v = np.full(np.shape(gain_scales), 0.1)
    if p.step_clamp > 0:
        v = np.minimum(v, 0.6 * p.step_clamp / p.period)
    if not p.hand_feedforward and p.law == "mass_damper":
        if p.max_speed > 0:
            v = np.minimum(v, 0.6 * p.max_speed)
        if p.force_saturation > 0:
            v = np.minimum(v, 0.5 * (p.force_saturation - p.dead_zone) * gain_scales
                           / p.damping)
    return v


def simulate_points(p: LoopParameters, gain_scales: np.ndarray, delays: np.ndarray,
                    mpc: MpcLimits | None, duration: float, pull: float = 4.0,
                    linear: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Simulate the nonlinear loop at each (gain scale, delay) point.

    Args:
        p: loop parameters (its own gain scale and delay are replaced per point).
        gain_scales: factor on the force law per point [-].
        delays: transport delay per point [s] (rounded to whole samples).
        mpc: the MPC follower's law and limits, or None for a pass-through follower.
        duration: simulated time [s].
        pull: tension step the person applies at t = 0 [N].
        linear: drop every nonlinearity (slack, dead zone, saturations, clamps, MPC limits):
            the linear model's own time response.

    Returns:
        ``(converged (bool per point), tension history (steps, points) [N])``.
    """
    s = np.asarray(gain_scales, dtype=float)
    d = np.rint(np.asarray(delays, dtype=float) / p.period).astype(int)
    n_pts, T = s.size, p.period
    vh = hand_speed(p, s)
    if not p.hand_feedforward and p.max_offset > 0:
        # the offset is the whole motion: stop before the offset limit ends the fold
        duration = min(duration, 0.8 * p.max_offset / float(np.max(vh)))
    steps = max(int(math.ceil(duration / T)), 20)
    kc, F0 = p.cloth_stiffness, p.pretension
    h0 = (F0 + pull) / kc  # hand position at t = 0; r = 0 with h = F0/kc is the rest state
    big = math.inf
    dz = 0.0 if linear else p.dead_zone
    sat = big if linear or p.force_saturation <= 0 else p.force_saturation
    vmax = big if linear or p.max_speed <= 0 else p.max_speed
    amax_off = big if linear or p.max_offset <= 0 else p.max_offset
    clamp = big if linear or p.step_clamp <= 0 else p.step_clamp
    alpha = 1.0 if p.filter_cutoff <= 0 else T / (T + 1.0 / (2 * math.pi * p.filter_cutoff))
    beta = math.exp(-T / p.krc_time_constant) if p.krc_time_constant > 0 else 0.0
    smoother = _Bank(p.sensor_filter, n_pts, F0) if p.sensor_filter is not None else None
    servo = _Bank(p.servo, n_pts, 0.0) if p.servo is not None else None
    ring = np.full((int(d.max()) + 1, n_pts), F0)
    r = np.zeros(n_pts)
    a = np.zeros(n_pts)
    v = np.zeros(n_pts)
    ff = np.full(n_pts, F0)
    p0 = np.zeros(n_pts)
    v0 = np.zeros(n_pts)
    hist = np.empty((steps, n_pts))
    cols = np.arange(n_pts)
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps):
            h = h0 + vh * k * T
            F = kc * (h - r) if linear else kc * np.maximum(h - r, 0.0)
            hist[k] = F
            ring[k % ring.shape[0]] = F
            Fm = ring[(k - d) % ring.shape[0], cols]
            if smoother is not None:
                Fm = smoother.step(Fm)
            ff = ff + alpha * (Fm - ff)
            e = ff - F0
            if p.law == "mass_damper":
                e = np.clip(np.sign(e) * np.maximum(np.abs(e) - dz, 0.0), -sat, sat)
                M, D, K = p.mass / s, p.damping / s, p.stiffness / s
                v = np.clip((M * v + T * (e - K * a)) / (M + T * D), -vmax, vmax)
                a = a + T * v
                out = np.abs(a) > amax_off
                a = np.clip(a, -amax_off, amax_off)
                v = np.where(out & (v * a > 0), 0.0, v)
            elif p.law == "proportional":
                e = np.clip(np.where(np.abs(e) > dz, e, 0.0), -sat, sat)
                a = a + np.clip(s * p.kp * e, -clamp, clamp)
            ref = a + (vh * k * T if p.hand_feedforward else 0.0)
            if mpc is None:
                u = ref
            else:
                g = mpc.gains
                v1 = g.a_p * p0 + g.a_v * v0 + g.a_r * ref + g.a_rv * (
                    vh if p.hand_feedforward else 0.0)
                if not linear:
                    dv = mpc.max_acceleration * mpc.step
                    v1 = np.clip(np.clip(v1, v0 - dv, v0 + dv), -mpc.max_speed, mpc.max_speed)
                v0n = v0 + min(T / mpc.step, 1.0) * (v1 - v0)
                p0 = p0 + 0.5 * T * (v0 + v0n)
                v0 = v0n
                u = p0
            if servo is None:
                r = beta * r + (1.0 - beta) * u
            else:
                servo.step(u)
                r = servo.output()
    def spread(x: np.ndarray) -> np.ndarray:
        ok = np.all(np.isfinite(x), axis=0)
        return np.where(ok, np.ptp(np.nan_to_num(x, nan=0.0, posinf=1e9, neginf=-1e9),
                                   axis=0), np.inf)

    tail, mid = spread(hist[int(0.75 * steps):]), spread(hist[int(0.25 * steps):steps // 2])
    tol = max(0.02 * pull, 0.05)
    taut = np.isfinite(hist[-1]) & (hist[-1] > 0.0)
    settled = (tail < tol) | (tail < 0.5 * mid)
    return taut & np.isfinite(tail) & settled, hist


class _Bank:
    """One LTI block (:class:`~drake_fold.analysis.stability.lti.Lti`) per grid point, stepped
    together; started at rest at the constant input ``u0``."""

    def __init__(self, lti, n_pts: int, u0: float) -> None:
        self.A, self.B, self.C, self.D = lti.A, lti.B[:, 0], lti.C[0], lti.D
        n = lti.order
        rest = n and u0 != 0.0
        x0 = np.linalg.solve(np.eye(n) - self.A, self.B * u0) if rest else np.zeros(n)
        self.x = np.repeat(x0[:, None], n_pts, axis=1)

    def output(self) -> np.ndarray:
        """``C x`` (the strictly proper part's output)."""
        return self.C @ self.x

    def step(self, u: np.ndarray) -> np.ndarray:
        """Output ``C x + D u``, then ``x ← A x + B u``."""
        y = self.C @ self.x + self.D * u
        self.x = self.A @ self.x + self.B[:, None] * u[None, :]
        return y


def validate_grid(p: LoopParameters, gain_scales: np.ndarray, delays: np.ndarray,
                  mpc: MpcLimits | None, duration: float, pull: float = 4.0
                  ) -> ValidationResult:
    """Predict and simulate every (gain scale, delay) pair of the grid.

    The prediction is the linear model's: *converges* iff the closed loop's spectral radius
    is < 1 **and** the linear time response keeps the cloth taut (its tension never falls
    below zero by more than 1 % of the pull; a slack cloth opens the loop, so an overshooting
    but stable law still loses the cloth). ``stable_only`` keeps the bare ρ < 1 prediction.

    Args:
        p: base loop parameters.
        gain_scales, delays: grid axes [-], [s]; the grid is their outer product.
        mpc: MPC follower limits or None.
        duration: simulated time per point [s].
        pull: tension step of the person [N].
    """
    G, Dl = np.meshgrid(np.asarray(gain_scales, float), np.asarray(delays, float))
    G, Dl = G.ravel(), Dl.ravel()
    Dl = np.rint(Dl / p.period) * p.period
    stable = np.array([spectral_radius(p.with_(gain_scale=g, sensor_delay=dl, link_delay=0.0,
                                               krc_delay=0.0)) < 1.0
                       for g, dl in zip(G, Dl, strict=True)])
    _, lin = simulate_points(p, G, Dl, mpc, duration, pull, linear=True)
    with np.errstate(invalid="ignore"):
        taut = np.nan_to_num(np.min(lin, axis=0), nan=-np.inf) >= -0.01 * pull
    sim, _ = simulate_points(p, G, Dl, mpc, duration, pull)
    return ValidationResult(p.name, G, Dl, stable & taut, sim, stable)
