"""Validation of the stability analysis against the full closed loop (``--validate-full``).

Per preset, a grid of probes (:mod:`stability_full_runs`) is placed around the boundary the
analysis predicts for the probe's plant (the scenario with fold 1's held edge along W y):

* gain line, no added latency: ``gain_scale = f · s*`` for ``f`` in :data:`GAIN_FACTORS`
  (``s*``: the predicted critical gain scale);
* delay line, at ``gain_scale = DELAY_LINE_GAIN · s*``: ``added latency = f · d*`` for ``f``
  in :data:`DELAY_FACTORS` (``d*``: the predicted critical extra latency), where ``d*`` fits
  the control horizon; otherwise (the original's 0.89 s tick) more gain points instead.

Each probe is measured by :func:`stability_oscillation.measure`; a probe whose fold 1 never
reached Collaborate (the task held or aborted before) is listed under ``no_collaborate`` and
left out of the counts. *Agreement* is the fraction of the other probes whose verdict (unstable or not) equals the prediction (spectral radius ≥ 1). The
observed boundary on a line is the geometric mean of the largest stable and the smallest
unstable probe when the line brackets one; the boundary error is ``predicted / observed − 1``.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
import time

import numpy as np

from drake_fold.analysis.stability import critical_gain_scale, spectral_radius
from drake_fold.analysis.stability_full_runs import (
    check_gain_scale,
    check_latency,
    probe_scenario,
    run_probe,
)
from drake_fold.analysis.stability_oscillation import measure
from drake_fold.analysis.stability_plant import fold_edges, parameters_from_scenario

GAIN_FACTORS = (0.4, 0.7, 1.4, 2.0)
DELAY_FACTORS = (0.4, 0.7, 1.4, 2.0)
EXTRA_GAIN_FACTORS = (0.55, 0.85, 1.2, 3.0)
DELAY_LINE_GAIN = 0.7
#: Carry speed of the probe's operator per follower [m/s] (Collaborate ≈ 6 s, original ≈ 10 s).
PROBE_SPEED = {"mpc": 0.05, "admittance": 0.05, "original": 0.03}


@dataclasses.dataclass(frozen=True)
class Probe:
    """One grid point."""

    preset: str
    line: str
    gain_scale: float
    added_latency: float


def probe_loop(scenario, preset, gain_scale: float = 1.0, added_latency: float = 0.0):
    """The analysis' loop parameters of a probe (fold 1's held edge of the probe scenario)."""
    sc = probe_scenario(scenario, preset, added_latency, 0.05)
    edge = next(e for e in fold_edges(sc) if e.fold == 1)
    return parameters_from_scenario(sc, preset, edge, gain_scale=gain_scale)


def critical_added_latency(scenario, preset, gain_scale: float, hi: float) -> float:
    """Smallest extra arm latency [s] ≤ ``hi`` that makes the probe's loop unstable (bisection
    on the spectral radius, plant-step resolution); ``inf`` if stable up to ``hi``."""
    ts = float(scenario.plant_config.time_step)

    def unstable(d: float) -> bool:
        return spectral_radius(probe_loop(scenario, preset, gain_scale, d)) >= 1.0

    if not unstable(hi):
        return math.inf
    lo_d, hi_d = 0.0, hi
    while hi_d - lo_d > ts:
        mid = 0.5 * (lo_d + hi_d)
        lo_d, hi_d = (lo_d, mid) if unstable(mid) else (mid, hi_d)
    return hi_d


def design_grid(scenario, preset) -> tuple[list[Probe], dict]:
    """The probes of one preset and the predicted boundary (module docstring)."""
    s_star = critical_gain_scale(probe_loop(scenario, preset))
    if not math.isfinite(s_star):
        raise ValueError(f"{preset.name}: the analysis predicts no gain limit (law off?)")
    probes = [Probe(preset.name, "gain", f * s_star, 0.0) for f in GAIN_FACTORS]
    horizon = preset.mpc.horizon * preset.mpc.step
    hi = 0.95 * horizon - scenario.arm.command_latency
    g_d = DELAY_LINE_GAIN * s_star
    d_star = critical_added_latency(scenario, preset, g_d, hi / max(DELAY_FACTORS))
    if math.isfinite(d_star):
        probes += [Probe(preset.name, "delay", g_d, f * d_star) for f in DELAY_FACTORS]
    else:
        probes += [Probe(preset.name, "gain", f * s_star, 0.0) for f in EXTRA_GAIN_FACTORS]
    return probes, {"critical_gain_scale": s_star, "delay_line_gain_scale": g_d,
                    "critical_added_latency_s": d_star}


def _run_one(args) -> dict:
    scenario, preset, probe = args
    p = probe_loop(scenario, preset, probe.gain_scale, probe.added_latency)
    rho = spectral_radius(p)
    speed = PROBE_SPEED[preset.follower]
    w0 = time.perf_counter()
    run = run_probe(scenario, preset, probe.gain_scale, probe.added_latency, speed)
    stopped = bool(run.safety_causes)
    osc = measure(run.t, run.force_W, np.array([0.0, 1.0, 0.0]), run.collaborate, p.period,
                  stopped)
    return {"preset": probe.preset, "line": probe.line, "gain_scale": probe.gain_scale,
            "added_latency_ms": probe.added_latency * 1e3,
            "predicted_spectral_radius": rho, "predicted_unstable": bool(rho >= 1.0),
            "predicted_growth_rate_per_s": math.log(max(rho, 1e-300)) / p.period,
            "collaborate_s": None if run.collaborate is None else
            [run.collaborate[0], run.collaborate[1]],
            "safety_causes": run.safety_causes, "final_phase": run.final_phase,
            "wall_time_s": time.perf_counter() - w0, **osc.summary()}


def _observed_boundary(points: list[dict], key: str) -> dict:
    pts = sorted(points, key=lambda r: r[key])
    stable = [r[key] for r in pts if not r["unstable"]]
    unstable = [r[key] for r in pts if r["unstable"]]
    lo = max(stable) if stable else None
    hi = min([u for u in unstable if lo is None or u > lo], default=None)
    monotone = not (stable and unstable and min(unstable) < max(stable))
    bracketed = lo is not None and hi is not None and lo > 0
    est = math.sqrt(lo * hi) if bracketed else None
    return {"largest_stable": lo, "smallest_unstable": hi, "estimate": est,
            "monotone": monotone}


def validate_full(scenario, presets: list, workers: int = 2, log=print) -> dict:
    """Run every probe of every preset; the ``validation_full`` entry of stability.json."""
    jobs, designs = [], {}
    for pr in presets:
        check_latency(scenario.arm.command_latency, pr, "arm latency")
        probes, design = design_grid(scenario, pr)
        for pb in probes:
            check_gain_scale(pb.gain_scale)
        designs[pr.name] = design
        jobs += [(scenario, pr, pb) for pb in probes]
    log(f"validate-full: {len(jobs)} probes on {workers} worker(s)")
    ctx = mp.get_context("spawn")
    results = []
    with ctx.Pool(max(1, int(workers))) as pool:
        for r in pool.imap_unordered(_run_one, jobs):
            log(f"  {r['preset']:<18} {r['line']:<5} gain x{r['gain_scale']:<8.3f} "
                f"+{r['added_latency_ms']:6.1f} ms  predicted "
                f"{'unstable' if r['predicted_unstable'] else 'stable':<8} observed "
                f"{'unstable' if r['unstable'] else 'stable':<8} sigma "
                f"{r['growth_rate_per_s'] if r['growth_rate_per_s'] is not None else float('nan'):6.2f}/s "
                f"amp {r['amplitude_max_n'] if r['amplitude_max_n'] is not None else float('nan'):5.2f} N "
                f"({r['wall_time_s']:.0f} s)")
            results.append(r)
    for r in results:  # a probe whose fold never reached Collaborate says nothing of the loop
        r["valid"] = r["collaborate_s"] is not None
    per = []
    for pr in presets:
        every = [r for r in results if r["preset"] == pr.name]
        rs = [r for r in every if r["valid"]]
        agree = float(np.mean([r["predicted_unstable"] == r["unstable"] for r in rs])) \
            if rs else math.nan
        d = designs[pr.name]
        gain_line = [r for r in rs if r["line"] == "gain"]
        delay_line = [r for r in rs if r["line"] == "delay"]
        obs_g = _observed_boundary(gain_line, "gain_scale")
        err_g = (d["critical_gain_scale"] / obs_g["estimate"] - 1.0) if obs_g["estimate"] else None
        entry = {"name": pr.name, "points": len(rs), "agreement": agree,
                 "no_collaborate": [{"gain_scale": r["gain_scale"], "added_latency_ms":
                                     r["added_latency_ms"], "final_phase": r["final_phase"]}
                                    for r in every if not r["valid"]],
                 "predicted_critical_gain_scale": d["critical_gain_scale"],
                 "observed_gain_boundary": obs_g, "gain_boundary_error": err_g,
                 "probes": sorted(every, key=lambda r: (r["line"], r["gain_scale"],
                                                     r["added_latency_ms"]))}
        if delay_line:
            obs_d = _observed_boundary(delay_line, "added_latency_ms")
            pred = d["critical_added_latency_s"] * 1e3
            entry.update({"delay_line_gain_scale": d["delay_line_gain_scale"],
                          "predicted_critical_added_latency_ms": pred,
                          "observed_delay_boundary_ms": obs_d,
                          "delay_boundary_error": (pred / obs_d["estimate"] - 1.0)
                          if obs_d["estimate"] else None})
        per.append(entry)
    valid = [r for r in results if r["valid"]]
    n = len(valid)
    agreement = float(np.mean([r["predicted_unstable"] == r["unstable"] for r in valid])) \
        if valid else math.nan
    return {"points": n, "agreement": agreement, "per_preset": per,
            "scenario": scenario.name, "arm_command_latency_ms":
            scenario.arm.command_latency * 1e3}
