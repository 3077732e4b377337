"""``drake-fold bench``: the control loop's timings and the simulation's real-time factor.

The measurements are in :mod:`drake_fold.analysis.benchmark` (controller) and
:mod:`drake_fold.analysis.benchmark_sim` (simulation), imported when the command runs.
"""

from __future__ import annotations

from pathlib import Path

from drake_fold.cli_args import number


def _print_control(result: dict) -> None:
    sched = result["scheduling"]
    print(f"scheduling: {sched['policy']}"
          + (f" priority {sched['priority']}" if sched["priority"] else "")
          + (f", pinned to CPU {sched['cpu']}" if sched["cpu"] is not None else ", not pinned")
          + (f" ({sched['detail']})" if sched["detail"] else ""))
    for key in ("diff_ik_ms", "mpc_ms", "controller_tick_ms", "controller_tick_unpreempted_ms",
                "core_chain_tick_ms"):
        s = result[key]
        if s is not None:
            print(f"{key:30s} p50 {s['p50']:.3f}  p99 {s['p99']:.3f}  max {s['max']:.3f}")
    print(f"controller periods preempted by the OS: {100 * result['controller_tick_preempted']:.1f}%")
    ref = result["host_reference_ms"]
    print(f"host reference (a fixed workload timed between the periods: how fast this host runs "
          f"now) p50 {ref['p50']:.3f} ms; controller_tick p99 / reference p50 = "
          f"{result['controller_tick_ms']['p99'] / ref['p50']:.1f}")
    print("controller_tick: the controller Diagram over one period (phases "
          f"{result['controller_tick']['phases']}); core_chain_tick: the pure cores only ("
          + ", ".join(result["tick_parts"]) + ")")
    if result["tick_parts_missing"]:
        print("not in the core chain:", "; ".join(result["tick_parts_missing"]))


def _print_simulation(sim: dict) -> None:
    print(f"simulation: {sim['scenario']} 0-{sim['stretch_s']:g} s in {sim['wall_s']:.1f} s of "
          f"wall time: real-time factor {sim['real_time_factor']:.2f}")
    print("  share of the simulator's time (profiled run, "
          f"{sim['profiled_wall_s']:.1f} s): "
          + ", ".join(f"{k} {100 * v:.1f}%" for k, v in list(sim["shares"].items())[:12]))


def _handler(args) -> int:
    import json
    import os

    from drake_fold.cli_args import check_out_dir
    from drake_fold.control.presets import load_preset

    check_out_dir(args.out, force=True)
    load_preset(args.preset)  # a bad name fails before the timings
    if "simulation" in args.sections:
        from drake_fold.scenario import load_scenario

        load_scenario(args.scenario)  # as must a bad scenario
    out = Path(args.out)
    result: dict = {}
    if "control" in args.sections:
        from drake_fold.analysis.benchmark import run_bench

        result = run_bench(out, args.preset, args.ticks, realtime=args.realtime)
        _print_control(result)
    if "simulation" in args.sections:
        from drake_fold.analysis.benchmark_sim import bench_simulation

        print(f"simulation: timing {args.sim_seconds:g} s of {args.scenario} (two runs) ...",
              flush=True)
        result["simulation"] = bench_simulation(args.scenario, args.sim_seconds)
        _print_simulation(result["simulation"])
    result.setdefault("load_average", list(os.getloadavg()))
    print("load average (1/5/15 min): " + " ".join(f"{x:.2f}" for x in result["load_average"])
          + f" on {os.cpu_count()} cores")
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(result, indent=2))
    print(f"wrote {out / 'bench.json'}")
    return 0


def _sections(text: str) -> list[str]:
    import argparse

    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [n for n in names if n not in ("control", "simulation")]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"expected control and/or simulation, got {text!r}")
    return names


def register(subparsers) -> None:
    """Add the ``bench`` sub-command."""
    p = subparsers.add_parser("bench", help="time the control loop and the simulation")
    p.add_argument("--out", default="bench_out", help="output folder for bench.json")
    p.add_argument("--sections", type=_sections, default=["control", "simulation"],
                   help="what to time, comma-separated: control (diff-IK, MPC, a controller "
                        "tick), simulation (the cell's real-time factor; two runs of "
                        "--sim-seconds) (default: both)")
    p.add_argument("--preset", default="default", help="controller preset name or YAML path")
    p.add_argument("--ticks", type=number(100, 1_000_000, integer=True), default=5000,
                   help="ticks per timing (100..1e6)")
    p.add_argument("--scenario", default="two_folds",
                   help="scenario of the simulation section (name or YAML path)")
    p.add_argument("--sim-seconds", type=number(1.0, 600.0), default=24.0,
                   help="simulated stretch from t = 0 of the simulation section [s] (1..600)")
    p.add_argument("--realtime", action="store_true",
                   help="time the loops pinned to one CPU under SCHED_FIFO, as `drake-fold "
                        "hardware run --realtime` runs the control loop (needs root or an "
                        "rtprio limit; default: ordinary threads)")
    p.set_defaults(handler=_handler)
