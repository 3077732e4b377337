"""The stability report of every controller preset: table, maps, validation, cross-check.

:func:`stability_report` is what ``drake-fold analyze stability`` runs; it returns the
``stability.json`` content. Maps use the frequency-domain critical gain (``10^{GM/20}``) per
command rate or per delay, which :func:`~drake_fold.analysis.stability.critical_gain_scale`
(eigenvalue bisection) confirms in the tests.
"""

from __future__ import annotations

import math

import numpy as np

from drake_fold.analysis.stability import analyze, margins
from drake_fold.analysis.stability.cloth import cloth_stiffness_range
from drake_fold.analysis.stability.crosscheck import cross_check
from drake_fold.analysis.stability.describing import df_critical_gain_scale
from drake_fold.analysis.stability.models import LoopParameters
from drake_fold.analysis.stability.mpc import unconstrained_mpc_gains
from drake_fold.analysis.stability.presets import loop_period, parameters_from_preset
from drake_fold.analysis.stability.validation import MpcLimits, validate_grid


def mpc_limits(preset) -> MpcLimits | None:
    """The MPC follower's law and limits for the time-domain validation (None: no MPC)."""
    if preset.follower != "mpc":
        return None
    m = preset.mpc
    g = unconstrained_mpc_gains(m.horizon, m.step, m.position_weight, m.velocity_weight,
                                m.acceleration_weight, m.terminal_weight)
    return MpcLimits(g, m.step, m.max_speed, m.max_acceleration)


def critical_scale(p: LoopParameters) -> float:
    """Gain scale at the stability limit from the gain margin (``inf`` if none)."""
    gm = margins(p).gain_margin_db
    return p.gain_scale * 10.0 ** (gm / 20.0) if math.isfinite(gm) else math.inf


def _budget_factory(preset, cloth_stiffness: float, delay_ms: float | None):
    def make(period=None, delay_ms_=None):
        d = delay_ms if delay_ms_ is None else delay_ms_
        return parameters_from_preset(preset, cloth_stiffness, d, period=period)
    return make


def rate_map(preset, cloth_stiffness: float, rates_hz: np.ndarray,
             delay_ms: float | None = None, make=None) -> dict:
    """Critical force-law gain per command rate (the (gain, rate) stability map).

    ``make(period=, delay_ms_=)`` builds the loop (default: the preset's budget model).

    Returns:
        ``{"rates_hz", "critical_velocity_gain_mm_s_n", "preset_rate_hz",
        "preset_velocity_gain_mm_s_n"}``; a gain below the critical one is stable.
    """
    make = make or _budget_factory(preset, cloth_stiffness, delay_ms)
    crit = []
    for f in rates_hz:
        p = make(period=1.0 / f)
        crit.append(critical_scale(p) * p.velocity_gain * 1e3)
    p0 = make()
    return {"rates_hz": [float(f) for f in rates_hz],
            "critical_velocity_gain_mm_s_n": [_num(c) for c in crit],
            "preset_rate_hz": 1.0 / p0.period,
            "preset_velocity_gain_mm_s_n": p0.velocity_gain * 1e3}


def delay_map(preset, cloth_stiffness: float, delays_ms: np.ndarray, make=None) -> dict:
    """Critical force-law gain per transport delay (the (gain, delay) stability map)."""
    make = make or _budget_factory(preset, cloth_stiffness, None)
    crit = []
    for d in delays_ms:
        p = make(delay_ms_=float(d))
        crit.append(critical_scale(p) * p.velocity_gain * 1e3)
    p0 = make()
    return {"delays_ms": [float(d) for d in delays_ms],
            "critical_velocity_gain_mm_s_n": [_num(c) for c in crit],
            "preset_delay_ms": p0.loop_delay * 1e3,
            "preset_velocity_gain_mm_s_n": p0.velocity_gain * 1e3}


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def validation_axes(p: LoopParameters, points_per_axis: int = 10
                    ) -> tuple[np.ndarray, np.ndarray, float]:
    """Gain-scale and delay axes and the simulated duration of a preset's validation grid."""
    if p.period >= 0.1:  # slow command loop (the original): 0..4 whole ticks of delay
        gains = np.geomspace(0.3, 10.0, 2 * points_per_axis)
        return gains, np.arange(max(points_per_axis // 2, 1)) * p.period, 60.0 * p.period
    gains = np.geomspace(0.3, 10.0, points_per_axis)
    return gains, np.linspace(0.0, 0.4, points_per_axis), 16.0


def gain_boundaries(p: LoopParameters, carry_speed: float) -> dict:
    """The linear and the describing-function critical gain scales of ``p`` [-] (None:
    none up to 1000× the linear one, or no force law), the person carrying at
    ``carry_speed`` [m/s]."""
    s_lin = critical_scale(p)
    if not math.isfinite(s_lin):
        return {"critical_gain_scale": None, "df_critical_gain_scale": None}
    s_df = df_critical_gain_scale(p, carry_speed, hi=1e3 * s_lin)
    return {"critical_gain_scale": s_lin, "df_critical_gain_scale": _num(s_df),
            "df_carry_speed_mps": carry_speed}


def stability_report(presets: list, cloth_stiffness: float | None = None,
                     delay_ms: float | None = None, validation_points_per_axis: int = 10,
                     maps: bool = True, scenario=None) -> dict:
    """Run the whole analysis for a list of loaded presets.

    Args:
        presets: :class:`~drake_fold.control.presets.ControllerPreset` objects.
        cloth_stiffness: held-edge stiffness [N/m]; None = the worst-case held edge.
        delay_ms: transport delay override [ms]; None = what the scenario (or, without one,
            the preset's assumed budget) gives.
        validation_points_per_axis: grid size per axis (points = its square per preset).
        maps: also compute the stability maps.
        scenario: the :class:`~drake_fold.scenario.Scenario` whose plant is analysed
            (:mod:`plant`); None = the default cloth and the assumed delay budget.
    """
    cloth = cloth_stiffness_range()
    edges = []
    if scenario is not None:
        from drake_fold.analysis.stability.plant import fold_edges, parameters_from_scenario

        edges = fold_edges(scenario)
        worst = max(edges, key=lambda e: e.stiffness)
        k_c = worst.stiffness if cloth_stiffness is None else float(cloth_stiffness)
    else:
        k_c = cloth.nominal if cloth_stiffness is None else float(cloth_stiffness)
    entries, checks, vals, map_data = [], [], [], {}
    for pr in presets:
        if scenario is not None:
            # (no override: the worst edge's own stiffness, or for the admittance-only
            # follower its carry stiffness along the fold axis)
            def make(period=None, delay_ms_=None, k=cloth_stiffness, _pr=pr):
                d = delay_ms if delay_ms_ is None else delay_ms_
                return parameters_from_scenario(scenario, _pr, worst, cloth_stiffness=k,
                                                delay=None if d is None else d * 1e-3,
                                                period=period)
            over_k = [e.stiffness for e in edges]
        else:
            make = _budget_factory(pr, k_c, delay_ms)
            over_k = [cloth.minimum, cloth.edge_x, cloth.edge_y, cloth.maximum]
        p = make()
        res = analyze(p)
        entry = res.summary()
        entry["loop_axis"] = p.loop_axis
        if scenario is not None:
            over = [analyze(parameters_from_scenario(
                scenario, pr, e, delay=None if delay_ms is None else delay_ms * 1e-3))
                for e in edges]
        else:
            over = [analyze(parameters_from_preset(pr, k, delay_ms)) for k in over_k]
        entry["stable_over_cloth_range"] = bool(all(r.stable for r in over))
        entry.update(gain_boundaries(p, 0.0 if scenario is None
                                     else float(scenario.operator.fold_speed)))
        entries.append(entry)
        checks.append(cross_check(pr, p).summary())
        gains, delays, duration = validation_axes(p, validation_points_per_axis)
        v = validate_grid(p, gains, delays, mpc_limits(pr), duration)
        vals.append(v)
        if maps:
            rates = np.geomspace(0.25, 1000.0, 40) if pr.follower == "original" else \
                np.geomspace(5.0, 2000.0, 40)
            dmax = 6.0 * loop_period(pr) * 1e3 if pr.follower == "original" else 600.0
            map_data[pr.name] = {"rate": rate_map(pr, k_c, rates, delay_ms, make=make),
                                 "delay": delay_map(pr, k_c, np.linspace(0.0, dmax, 41),
                                                    make=make)}
    points = sum(v.points for v in vals)
    agree = sum(v.agreement * v.points for v in vals) / max(points, 1)
    out = {
        "cloth": {"nominal_n_per_m": k_c, "edge_x_n_per_m": cloth.edge_x,
                  "edge_y_n_per_m": cloth.edge_y, "minimum_n_per_m": cloth.minimum,
                  "maximum_n_per_m": cloth.maximum},
        "presets": entries,
        "validation": {"points": points, "agreement": agree,
                       "per_preset": [v.summary() for v in vals]},
        "cross_check": checks,
        "maps": map_data,
    }
    if scenario is not None:
        out["scenario"] = scenario.name
        out["cloth"]["held_edges"] = [{"fold": e.fold, "along": e.along, "length_m": e.length,
                                       "layers": e.layers, "stiffness_n_per_m": e.stiffness}
                                      for e in edges]
    return out


def format_table(report: dict) -> str:
    """The printed table: preset, stable, GM dB, PM °, delay margin ms, spectral radius."""

    def f(x, fmt):
        return "inf" if x is None else format(x, fmt)

    lines = [f"{'preset':<12} {'stable':<6} {'GM [dB]':>8} {'PM [deg]':>9} "
             f"{'DM [ms]':>9} {'rho':>9} {'rate [Hz]':>9} {'passive<[Hz]':>12} "
             f"{'s* lin':>8} {'s* DF':>8}"]
    for e in report["presets"]:
        lines.append(
            f"{e['name']:<12} {'yes' if e['stable'] else 'NO':<6} "
            f"{f(e['gain_margin_db'], '8.2f'):>8} {f(e['phase_margin_deg'], '9.1f'):>9} "
            f"{f(e['delay_margin_ms'], '9.1f'):>9} {e['spectral_radius']:>9.6f} "
            f"{e['command_rate_hz']:>9.3f} {e['passive_up_to_hz']:>12.3f} "
            f"{f(e.get('critical_gain_scale'), '8.2f'):>8} "
            f"{f(e.get('df_critical_gain_scale'), '8.2f'):>8}")
    v = report["validation"]
    c = report["cloth"]
    if "held_edges" in c:
        ks = [e["stiffness_n_per_m"] for e in c["held_edges"]]
        lines.append(f"cloth stiffness {c['nominal_n_per_m']:.1f} N/m (scenario "
                     f"{report.get('scenario')}: held edges {min(ks):.1f}-{max(ks):.1f} N/m)")
    else:
        lines.append(f"cloth stiffness {c['nominal_n_per_m']:.1f} N/m (default cloth range "
                     f"{c['minimum_n_per_m']:.1f}-{c['maximum_n_per_m']:.1f} N/m)")
    lines.append(f"validation: {v['points']} points, agreement {v['agreement']:.3f}")
    return "\n".join(lines)
