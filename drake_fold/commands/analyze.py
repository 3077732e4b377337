"""``drake-fold analyze stability``: margins, delay limits and stability maps of the presets."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from drake_fold.cli_args import OutputFolder, check_out_dir, number


def register(subparsers) -> None:
    """Add ``analyze`` (with the ``stability`` analysis) to the CLI."""
    p = subparsers.add_parser("analyze", help="offline analyses of the controller presets")
    sub = p.add_subparsers(dest="analysis", metavar="ANALYSIS")
    s = sub.add_parser("stability", help="force-loop margins, delay limits, stability maps")
    s.add_argument("--controller", default=None,
                   help="preset name or YAML path (default: every preset in controllers/)")
    s.add_argument("--cloth-stiffness", type=number(0.0, 1e6, lo_open=True), default=None,
                   metavar="N/m",
                   help="held-edge tension stiffness (default: the scenario's stiffest held "
                        "edge)")
    s.add_argument("--delay-ms", type=number(0.0, 500.0), default=None, metavar="D",
                   help="transport delay in the force loop, 0..500 ms (default: the "
                        "scenario's F/T sample-and-hold + arm command latency)")
    s.add_argument("--out", default="stability_report", metavar="DIR",
                   help="folder for stability.json and the PNG maps")
    s.add_argument("--grid", type=number(2, 60, integer=True), default=10, metavar="N",
                   help="validation grid points per axis (N*N per preset, 2..60)")
    s.add_argument("--scenario", default="two_folds",
                   help="scenario whose plant is analysed (latency, servo, F/T rate, cloth); "
                        "shipped name or YAML path (default two_folds)")
    s.add_argument("--validate-full", action="store_true",
                   help="also run the full closed loop (drake-fold simulate, cut to fold 1) "
                        "on a grid of gain scales and added latencies around the predicted "
                        "boundaries of each preset with a force law (and with its dead zone "
                        "removed), scored against the describing-function prediction; adds "
                        "validation_full (about 9 min on 2 cores)")
    s.add_argument("--workers", type=number(1, 64, integer=True), default=2, metavar="N",
                   help="parallel simulations for --validate-full (default 2)")
    s.add_argument("--force", action="store_true", help="replace a non-empty --out")
    s.add_argument("--no-plots", action="store_true", help="skip the maps and their PNGs")
    s.set_defaults(handler=run_stability)
    p.set_defaults(handler=lambda args: (p.print_help(), 2)[1])


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def format_full(full: dict) -> str:
    """Lines of the full-loop validation: agreement and boundary errors per preset."""

    def pct(x):
        return "n/a (not bracketed)" if x is None else f"{100.0 * x:+.0f} %"

    def scale(x):
        return "none" if x is None else f"x{x:.2f}"

    lines = [f"validation_full: {full['points']} full-loop probes, agreement "
             f"{full['agreement']:.3f} (describing function; linear model "
             f"{full['agreement_linear_model']:.3f})"]
    for e in full["per_preset"]:
        line = (f"  {e['name']:<18} agreement {e['agreement']:.3f} ({e['points']} points); "
                f"gain boundary: linear x{e['predicted_critical_gain_scale']:.2f}, DF "
                f"{scale(e['df_critical_gain_scale'])}, error {pct(e['gain_boundary_error'])}")
        if "linear_probe_gain_boundary_error" in e:
            line += (f"; linearised law: predicted x{e['linear_probe_critical_gain_scale']:.2f}"
                     f", error {pct(e['linear_probe_gain_boundary_error'])}")
        if "delay_boundary_error" in e:
            df = e["df_critical_added_latency_ms"]
            line += (f"; delay boundary at x{e['delay_line_gain_scale']:.2f}: linear "
                     f"+{e['predicted_critical_added_latency_ms']:.0f} ms, DF "
                     f"{'none' if df is None else f'+{df:.0f} ms'}, error "
                     f"{pct(e['delay_boundary_error'])}")
        lines.append(line)
    return "\n".join(lines)


def run_stability(args: argparse.Namespace) -> int:
    """Handler of ``drake-fold analyze stability``."""
    from drake_fold.analysis.stability.full_runs import check_latency
    from drake_fold.analysis.stability.plots import plot_maps
    from drake_fold.analysis.stability.report import format_table, stability_report
    from drake_fold.control.presets import list_presets, load_preset
    from drake_fold.scenario import check_scenario, load_scenario

    out = check_out_dir(args.out, force=args.force)
    scenario = load_scenario(args.scenario)
    check_scenario(scenario)
    names = [args.controller] if args.controller else list_presets()
    presets = [load_preset(n) for n in names]
    for pr in presets:
        check_latency(scenario.arm.command_latency, pr, "arm.command_latency")
    report = stability_report(presets, args.cloth_stiffness, args.delay_ms,
                              validation_points_per_axis=args.grid, maps=not args.no_plots,
                              scenario=scenario)
    print(format_table(report))
    if args.validate_full:
        from drake_fold.analysis.stability.full import validate_full

        looped = [pr for pr in presets if pr.admittance.law != "off"]
        full = validate_full(scenario, looped, workers=args.workers)
        report["validation_full"] = full
        print(format_full(full))
    with OutputFolder(out) as folder:
        written = [] if args.no_plots else plot_maps(report, folder.path)
        (folder.path / "stability.json").write_text(json.dumps(_clean(report), indent=2))
    for path in [*written, folder.path / "stability.json"]:
        print(f"wrote {out / Path(path).name}")
    return 0
