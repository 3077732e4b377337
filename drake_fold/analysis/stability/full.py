"""Validation of the stability analysis against the full closed loop (``--validate-full``).

Per preset, a grid of probes (:mod:`full_runs`) is placed around the boundaries the
analysis predicts for the probe's plant (the scenario with fold 1's held edge along W y):

* gain line, no added latency: ``gain_scale = f · s*`` for ``f`` in :data:`GAIN_FACTORS`
  (``s*``: the linear analysis' critical gain scale), and ``f · s_DF`` for ``f`` in
  :data:`DF_FACTORS` where the describing function (:mod:`describing`: the law's
  dead zone and caps) puts a finite boundary ``s_DF`` within :data:`DF_LINE_MAX` · s* that
  is not s* itself (more than :data:`DF_DISTINCT` from it);
* delay line, at ``gain_scale = DELAY_LINE_GAIN · s*``: ``added latency = f · d*`` for ``f``
  in :data:`DELAY_FACTORS` (``d*``: the linear critical extra latency), where ``d*`` fits
  the control horizon; otherwise (the original's 0.89 s tick) more gain points instead; and
  ``f · d_DF`` for ``f`` in :data:`DF_FACTORS` where the describing function's delay
  boundary ``d_DF`` is finite, not ``d*`` itself and fits the horizon;
* *linear* probes (presets with a dead zone, not the original's follower): the law's dead
  zone removed and its caps raised (:func:`stability_full_runs.linearised_preset`), gain
  ``f · s*_lin`` for ``f`` in :data:`LINEAR_FACTORS` — the loop the linear model describes.

Each probe is measured by :func:`stability_oscillation.measure`; a probe whose fold 1 never
reached Collaborate (the task held or aborted before) is listed under ``no_collaborate`` and
left out of the counts. Each probe is measured along the axis its loop closes along (the held
edge, W y; for the admittance-only follower the fold axis, W x). The *prediction* of a probe is
the describing function's (a limit cycle of at least 0.5 N edge force exists); without dead
zone and caps it is the linear one (spectral radius ≥ 1), which
is also reported (``predicted_unstable_linear``, ``agreement_linear_model``). *Agreement* is
the fraction of probes whose observed verdict equals the prediction. The observed boundary on
a line is the geometric mean of the largest stable and the smallest unstable probe when the
line brackets one; a boundary error is ``predicted / observed − 1``.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
import time

import numpy as np

from drake_fold.analysis.stability import critical_gain_scale, spectral_radius
from drake_fold.analysis.stability.describing import describing_function, df_critical_gain_scale
from drake_fold.analysis.stability.full_runs import (
    check_gain_scale,
    check_latency,
    linearised_preset,
    probe_scenario,
    run_probe,
)
from drake_fold.analysis.stability.oscillation import measure
from drake_fold.analysis.stability.plant import fold_edges, parameters_from_scenario

GAIN_FACTORS = (0.4, 0.7, 1.4, 2.0)
DELAY_FACTORS = (0.4, 0.7, 1.4, 2.0)
EXTRA_GAIN_FACTORS = (0.55, 0.85, 1.2, 3.0)
DELAY_LINE_GAIN = 0.7
#: Gain points around the DF boundary ``s_DF`` of the shipped law (where it is finite and
#: within :data:`DF_LINE_MAX` · s*), and of the linear probes around ``s*``.
DF_FACTORS = (0.7, 1.4)
DF_LINE_MAX = 20.0
LINEAR_FACTORS = (0.7, 1.4, 2.0)
#: A DF boundary within this fraction of s* gets no line of its own (the gain line has it).
DF_DISTINCT = 0.05
#: Carry speed of the probe's operator per follower [m/s] (Collaborate ≈ 6 s, original ≈ 10 s).
PROBE_SPEED = {"mpc": 0.05, "admittance": 0.05, "original": 0.03}


@dataclasses.dataclass(frozen=True)
class Probe:
    """One grid point."""

    preset: str
    line: str
    gain_scale: float
    added_latency: float
    family: str = "shipped"


def probe_loop(scenario, preset, gain_scale: float = 1.0, added_latency: float = 0.0):
    """The analysis' loop parameters of a probe (fold 1's held edge of the probe scenario)."""
    sc = probe_scenario(scenario, preset, added_latency, 0.05)
    edge = next(e for e in fold_edges(sc) if e.fold == 1)
    return parameters_from_scenario(sc, preset, edge, gain_scale=gain_scale)


def critical_added_latency(scenario, preset, gain_scale: float, hi: float,
                           describing: bool = False) -> float:
    """Smallest extra arm latency [s] ≤ ``hi`` that makes the probe's loop unstable (bisection,
    plant-step resolution): by the spectral radius, or with ``describing`` by the
    describing function; ``inf`` if stable up to ``hi``."""
    ts = float(scenario.plant_config.time_step)

    def unstable(d: float) -> bool:
        p = probe_loop(scenario, preset, gain_scale, d)
        if describing:
            return describing_function(p, PROBE_SPEED[preset.follower]).unstable
        return spectral_radius(p) >= 1.0

    if not unstable(hi):
        return math.inf
    lo_d, hi_d = 0.0, hi
    while hi_d - lo_d > ts:
        mid = 0.5 * (lo_d + hi_d)
        lo_d, hi_d = (lo_d, mid) if unstable(mid) else (mid, hi_d)
    return hi_d


def design_grid(scenario, preset) -> tuple[list[Probe], dict]:
    """The probes of one preset and the predicted boundaries (module docstring)."""
    base = probe_loop(scenario, preset)
    s_star = critical_gain_scale(base)
    if not math.isfinite(s_star):
        raise ValueError(f"{preset.name}: the analysis predicts no gain limit (law off?)")
    s_df = df_critical_gain_scale(base, PROBE_SPEED[preset.follower], hi=DF_LINE_MAX * s_star)
    probes = [Probe(preset.name, "gain", f * s_star, 0.0) for f in GAIN_FACTORS]
    if math.isfinite(s_df) and abs(s_df / s_star - 1.0) > DF_DISTINCT:
        probes += [Probe(preset.name, "gain", f * s_df, 0.0) for f in DF_FACTORS]
    horizon = preset.mpc.horizon * preset.mpc.step
    hi = (0.95 * horizon - scenario.arm.command_latency) / max(DELAY_FACTORS)
    g_d = DELAY_LINE_GAIN * s_star
    d_star = critical_added_latency(scenario, preset, g_d, hi)
    d_df = critical_added_latency(scenario, preset, g_d, max(DELAY_FACTORS) * hi,
                                  describing=True)
    if math.isfinite(d_star):
        probes += [Probe(preset.name, "delay", g_d, f * d_star) for f in DELAY_FACTORS]
        room = 0.95 * horizon - scenario.arm.command_latency
        if (math.isfinite(d_df) and abs(d_df / d_star - 1.0) > DF_DISTINCT
                and max(DF_FACTORS) * d_df <= room):
            probes += [Probe(preset.name, "delay", g_d, f * d_df) for f in DF_FACTORS]
    else:
        probes += [Probe(preset.name, "gain", f * s_star, 0.0) for f in EXTRA_GAIN_FACTORS]
    lin = linearised_preset(preset)
    s_lin = critical_gain_scale(probe_loop(scenario, lin))
    has_nonlinearity = preset.admittance.dead_zone > 0.0
    if preset.follower != "original" and has_nonlinearity and math.isfinite(s_lin):
        probes += [Probe(preset.name, "gain", f * s_lin, 0.0, "linear") for f in LINEAR_FACTORS]
    return probes, {"critical_gain_scale": s_star, "df_critical_gain_scale": s_df,
                    "delay_line_gain_scale": g_d, "critical_added_latency_s": d_star,
                    "df_critical_added_latency_s": d_df, "linear_critical_gain_scale": s_lin}


def loop_axis_W(p) -> np.ndarray:
    """The W axis a probe's force loop closes along: its held edge (W y), or for the
    admittance-only follower the fold axis (W x)."""
    edge = np.array([0.0, 1.0, 0.0])
    return np.array([-edge[1], edge[0], 0.0]) if p.loop_axis == "fold" else edge


def _run_one(args) -> dict:
    scenario, preset, probe = args
    if probe.family == "linear":
        preset = linearised_preset(preset)
    p = probe_loop(scenario, preset, probe.gain_scale, probe.added_latency)
    rho = spectral_radius(p)
    df = describing_function(p, PROBE_SPEED[preset.follower])
    speed = PROBE_SPEED[preset.follower]
    w0 = time.perf_counter()
    run = run_probe(scenario, preset, probe.gain_scale, probe.added_latency, speed)
    stopped = bool(run.safety_causes)
    osc = measure(run.t, run.force_W, loop_axis_W(p), run.collaborate, p.period, stopped)
    return {"preset": probe.preset, "family": probe.family, "line": probe.line,
            "gain_scale": probe.gain_scale, "added_latency_ms": probe.added_latency * 1e3,
            "predicted_spectral_radius": rho, "predicted_unstable_linear": bool(rho >= 1.0),
            "predicted_unstable": df.unstable, "df_cycle": df.cycle,
            "df_max_gain": df.max_gain, "df_cycle_amplitude_n": df.cycle_amplitude_n,
            "loop_axis": p.loop_axis, "cloth_stiffness_n_per_m": p.cloth_stiffness,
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


def _boundary_error(predicted: float, observed: dict) -> float | None:
    """``predicted / observed − 1`` where both are finite (None otherwise)."""
    est = observed["estimate"]
    if est is None or not math.isfinite(predicted):
        return None
    return predicted / est - 1.0


def _agreement(rows: list[dict], key: str) -> float:
    return float(np.mean([r[key] == r["unstable"] for r in rows])) if rows else math.nan


def _preset_entry(pr, every: list[dict], d: dict) -> dict:
    """One preset's ``per_preset`` entry (module docstring)."""
    rs = [r for r in every if r["valid"]]
    shipped = [r for r in rs if r["family"] == "shipped"]
    linear = [r for r in rs if r["family"] == "linear"]
    obs_g = _observed_boundary([r for r in shipped if r["line"] == "gain"], "gain_scale")
    entry = {"name": pr.name, "points": len(rs), "agreement": _agreement(rs, "predicted_unstable"),
             "agreement_linear_model": _agreement(rs, "predicted_unstable_linear"),
             "no_collaborate": [{"gain_scale": r["gain_scale"], "added_latency_ms":
                                 r["added_latency_ms"], "final_phase": r["final_phase"]}
                                for r in every if not r["valid"]],
             "predicted_critical_gain_scale": d["critical_gain_scale"],
             "df_critical_gain_scale": _finite(d["df_critical_gain_scale"]),
             "observed_gain_boundary": obs_g,
             "gain_boundary_error": _boundary_error(d["df_critical_gain_scale"], obs_g),
             "linear_gain_boundary_error": _boundary_error(d["critical_gain_scale"], obs_g),
             "probes": sorted(every, key=lambda r: (r["family"], r["line"], r["gain_scale"],
                                                 r["added_latency_ms"]))}
    if linear:
        obs_l = _observed_boundary(linear, "gain_scale")
        entry.update({"linear_probe_critical_gain_scale": d["linear_critical_gain_scale"],
                      "observed_linear_probe_gain_boundary": obs_l,
                      "linear_probe_gain_boundary_error":
                          _boundary_error(d["linear_critical_gain_scale"], obs_l)})
    delay_line = [r for r in shipped if r["line"] == "delay"]
    if delay_line:
        obs_d = _observed_boundary(delay_line, "added_latency_ms")
        pred = d["critical_added_latency_s"] * 1e3
        pred_df = d["df_critical_added_latency_s"] * 1e3
        entry.update({"delay_line_gain_scale": d["delay_line_gain_scale"],
                      "predicted_critical_added_latency_ms": pred,
                      "df_critical_added_latency_ms": _finite(pred_df),
                      "observed_delay_boundary_ms": obs_d,
                      "delay_boundary_error": _boundary_error(pred_df, obs_d),
                      "linear_delay_boundary_error": _boundary_error(pred, obs_d)})
    return entry


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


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
        for n, r in enumerate(pool.imap_unordered(_run_one, jobs), 1):
            sigma = r["growth_rate_per_s"]
            amp = r["amplitude_max_n"]
            log(f"  [{n}/{len(jobs)}] {r['preset']:<18} {r['family']:<7} {r['line']:<5} "
                f"gain x{r['gain_scale']:<8.3f} +{r['added_latency_ms']:6.1f} ms  predicted "
                f"{'unstable' if r['predicted_unstable'] else 'stable':<8} (linear "
                f"{'unstable' if r['predicted_unstable_linear'] else 'stable':<8}) observed "
                f"{'unstable' if r['unstable'] else 'stable':<8} sigma "
                f"{sigma if sigma is not None else float('nan'):6.2f}/s "
                f"amp {amp if amp is not None else float('nan'):5.2f} N "
                f"({r['wall_time_s']:.0f} s)")
            results.append(r)
    for r in results:  # a probe whose fold never reached Collaborate says nothing of the loop
        r["valid"] = r["collaborate_s"] is not None
    per = [_preset_entry(pr, [r for r in results if r["preset"] == pr.name], designs[pr.name])
           for pr in presets]
    valid = [r for r in results if r["valid"]]
    return {"points": len(valid), "agreement": _agreement(valid, "predicted_unstable"),
            "agreement_linear_model": _agreement(valid, "predicted_unstable_linear"),
            "per_preset": per, "scenario": scenario.name,
            "arm_command_latency_ms": scenario.arm.command_latency * 1e3}
