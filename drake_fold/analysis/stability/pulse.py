"""Pulse response of the full closed loop: which way the force loop closes, and how it rings.

A probe (:func:`~.stability_full_runs.run_probe`: the real cell, fold 1 carried at the probe
speed) is run twice from the same seed: once as it is (the *twin*) and once with a force pulse
added to the F/T reading (the ``ft_spike`` fault: ``magnitude`` [N] on sensor axis ``axis`` for
``duration`` [s], ``start`` [s] after the robot first holds its corner lifted). The simulation
is deterministic, so until the pulse the two runs are identical, and after it their difference
is the loop's response to the pulse alone: the fold's own motion and tension, which swamp a
small oscillation in one run, cancel. The difference stays clean for about a second; after
that contact events (the sheet touching the table) make the runs drift apart.

What it measures (:class:`PulseResponse`): the grasp point's displacement and the controller's
filtered force, pulse run minus twin, in W, from the pulse's start.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: Defaults of a pulse: 5 N for 0.1 s, 1.5 s after the lift (inside fold 1's Collaborate).
MAGNITUDE = 5.0  # [N]
DURATION = 0.1  # [s]
START = 1.5  # [s]
#: The difference is read over this long after the pulse starts [s].
WINDOW = 1.0


@dataclasses.dataclass(frozen=True)
class PulseResponse:
    """Pulse run minus twin run, from the pulse's start.

    Attributes:
        t: time since the pulse started [s].
        ee_W: grasp-point displacement (n, 3) [m].
        force_W: the controller's filtered force (n, 3) [N] (the pulse itself included).
        collaborate: whether both runs were in fold 1's Collaborate at the pulse.
    """

    t: np.ndarray
    ee_W: np.ndarray
    force_W: np.ndarray
    collaborate: bool

    def peak_displacement(self, axis_W) -> float:
        """Largest |displacement| along ``axis_W`` [m]."""
        a = np.asarray(axis_W, float) / np.linalg.norm(axis_W)
        return float(np.max(np.abs(self.ee_W @ a))) if self.t.size else 0.0


def twin_run(scenario, preset, gain_scale: float, speed: float):
    """The probe without a pulse (:func:`pulse_response`'s twin; reusable for several pulses
    of the same probe)."""
    from drake_fold.analysis.stability.full_runs import run_probe

    return run_probe(dataclasses.replace(scenario, faults=[]), preset, gain_scale, 0.0, speed)


def pulse_response(scenario, preset, gain_scale: float, axis: int, speed: float,
                   magnitude: float = MAGNITUDE, duration: float = DURATION,
                   start: float = START, window: float = WINDOW, twin=None) -> PulseResponse:
    """The loop's response to a force pulse (module docstring).

    Args:
        scenario: the probe's base scenario (``full_runs.probe_scenario`` is applied).
        preset: the controller preset.
        gain_scale: the force law's scale (``scaled_preset``) [-].
        axis: F/T sensor axis of the pulse (0..2 force x, y, z).
        speed: the operator's carry speed [m/s].
        magnitude, duration, start: the pulse [N, s, s].
        window: how long after the pulse start to keep [s].
        twin: the probe's :func:`twin_run` (default: run it here).
    """
    from drake_fold.analysis.stability.full_runs import run_probe
    from drake_fold.config.faults import FaultConfig

    pulse = FaultConfig(kind="ft_spike", trigger="grasped", start=float(start),
                        duration=float(duration), magnitude=float(magnitude), axis=int(axis))
    if twin is None:
        twin = twin_run(scenario, preset, gain_scale, speed)
    kicked = run_probe(dataclasses.replace(scenario, faults=[pulse]), preset, gain_scale, 0.0,
                       speed)
    runs = [twin, kicked]
    n = min(twin.t.size, kicked.t.size)
    d_ee = kicked.ee_W[:n] - twin.ee_W[:n]
    d_f = kicked.force_W[:n] - twin.force_W[:n]
    moved = np.nonzero(np.any(d_f != 0.0, axis=1))[0]
    if not moved.size:
        empty = np.zeros((0, 3))
        return PulseResponse(np.zeros(0), empty, empty, False)
    i0 = int(moved[0])
    t = kicked.t[i0:n] - kicked.t[i0]
    keep = t <= window
    t0 = float(kicked.t[i0])
    inside = all(r.collaborate is not None and r.collaborate[0] <= t0 <= r.collaborate[1]
                 for r in runs)
    return PulseResponse(t[keep], d_ee[i0:n][keep], d_f[i0:n][keep], inside)
