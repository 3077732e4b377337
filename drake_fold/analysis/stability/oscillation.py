"""Growth rate and amplitude of the edge-force oscillation of one full-loop run.

Method (docs/stability.md, "Full-loop validation"):

1. signal: the controller's filtered force in W projected on the held edge's axis, sampled
   at the run's log period, inside fold 1's Collaborate after a settling time ``skip``;
2. oscillation: the signal minus its centred moving average over ``W_d = max(1 s, 3 T)``
   (``T`` the force loop's command period), which removes the slow tension trend of the fold;
3. envelope: the RMS of the oscillation in consecutive windows of ``W_r = max(0.5 s, 2 T)``;
4. growth rate ``σ`` [1/s]: least-squares slope of ``ln RMS`` over the window centres
   (a linear mode ``e^{σt}`` has exactly this slope); amplitude: ``√2 ·`` the last window's RMS
   and the largest one [N];
5. verdict *unstable* when the safety supervisor stopped the arm during Collaborate, or the
   oscillation grows (``σ > sigma_min`` and last amplitude ``> amplitude_min``), or it is a
   sustained large oscillation (largest amplitude ``> amplitude_limit``: a limit cycle that
   the loop's saturations bound).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

#: Defaults of the verdict (see the module docstring).
SIGMA_MIN = 0.3  # [1/s]: doubles in < 2.3 s
AMPLITUDE_MIN = 0.5  # [N]
AMPLITUDE_LIMIT = 2.5  # [N]
SKIP = 0.5  # [s]


@dataclasses.dataclass(frozen=True)
class Oscillation:
    """Measured oscillation of one run (see the module docstring)."""

    growth_rate: float
    amplitude_last: float
    amplitude_max: float
    windows: int
    stopped: bool
    unstable: bool

    def summary(self) -> dict:
        """JSON-ready."""
        return {"growth_rate_per_s": _f(self.growth_rate), "amplitude_last_n":
                _f(self.amplitude_last), "amplitude_max_n": _f(self.amplitude_max),
                "windows": self.windows, "safety_stop": self.stopped,
                "unstable": self.unstable}


def _f(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples (shorter windows at the ends)."""
    n = max(int(n), 1)
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(x.size)
    lo = np.clip(i - n // 2, 0, x.size)
    hi = np.clip(i - n // 2 + n, 0, x.size)
    return (c[hi] - c[lo]) / np.maximum(hi - lo, 1)


def measure(t: np.ndarray, force_W: np.ndarray, axis_W: np.ndarray,
            window: tuple[float, float] | None, loop_period: float, stopped: bool = False,
            skip: float = SKIP, sigma_min: float = SIGMA_MIN,
            amplitude_min: float = AMPLITUDE_MIN, amplitude_limit: float = AMPLITUDE_LIMIT
            ) -> Oscillation:
    """Growth rate and amplitude of the edge-force oscillation (module docstring).

    Args:
        t: sample times [s].
        force_W: force in W per sample (n, 3) [N].
        axis_W: the held edge's direction in W.
        window: (start, end) of Collaborate [s]; None = it never started (no verdict on the
            loop: counted unstable only if the arm was stopped).
        loop_period: the force loop's command period T [s].
        stopped: the safety supervisor stopped the arm during the window.
    """
    nan = math.nan
    if window is None:
        return Oscillation(nan, nan, nan, 0, stopped, stopped)
    axis = np.asarray(axis_W, float) / np.linalg.norm(axis_W)
    m = (t >= window[0] + skip) & (t <= window[1])
    x = np.asarray(force_W, float)[m] @ axis
    x = x[np.isfinite(x)]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.02
    wd = max(1.0, 3.0 * loop_period)
    wr = max(0.5, 2.0 * loop_period)
    nr = max(int(round(wr / dt)), 2)
    nw = x.size // nr
    if nw < 2:
        return Oscillation(nan, nan, nan, nw, stopped, stopped)
    osc = x - moving_average(x, int(round(wd / dt)))
    rms = np.sqrt(np.mean(osc[:nw * nr].reshape(nw, nr) ** 2, axis=1))
    centres = (np.arange(nw) + 0.5) * nr * dt
    sigma = float(np.polyfit(centres, np.log(np.maximum(rms, 1e-6)), 1)[0])
    a_last, a_max = math.sqrt(2.0) * float(rms[-1]), math.sqrt(2.0) * float(rms.max())
    unstable = bool(stopped or (sigma > sigma_min and a_last > amplitude_min)
                    or a_max > amplitude_limit)
    return Oscillation(sigma, a_last, a_max, int(nw), bool(stopped), unstable)
