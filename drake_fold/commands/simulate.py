"""``drake-fold simulate``: the whole cell in simulation, two folds, with its report."""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate", help="run the simulated cell (both folds) and write its report",
        description="Builds the sim station and the controller from the Scenario, runs until the "
                    "task is done (or the time limit), prints a summary and writes metrics.json, "
                    "plots, log.npz, events.jsonl and replay.html into --out.")
    p.add_argument("--scenario", default="two_folds", help="shipped scenario name or YAML path")
    p.add_argument("--controller", default=None,
                   help="controller preset name or YAML path (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/<timestamp>)")
    p.add_argument("--meshcat", action="store_true", help="print the Meshcat URL and show it live")
    p.add_argument("--realtime", action="store_true", help="run at wall-clock speed")
    p.add_argument("--duration", type=float, default=None, help="time limit [s] (default: scenario)")
    p.add_argument("--no-replay", action="store_true", help="skip the Meshcat recording")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from pydrake.geometry import Meshcat

    from drake_fold.control.presets import load_preset
    from drake_fold.report import summary_table, write_report
    from drake_fold.scenario import check_scenario, load_scenario
    from drake_fold.simulation import run_simulation

    scenario = load_scenario(args.scenario)
    if args.seed is not None:
        scenario.seed = args.seed
    if args.duration is not None:
        scenario.duration_limit = args.duration
    check_scenario(scenario)
    preset = load_preset(args.controller or scenario.controller)
    out = args.out or Path("runs") / datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    meshcat = None
    if args.meshcat or not args.no_replay:
        meshcat = Meshcat()
        if args.meshcat:
            print(f"Meshcat: {meshcat.web_url()}", flush=True)
    print(f"simulating {scenario.name} (seed {scenario.seed}) with controller {preset.name}; "
          f"output in {out}", file=sys.stderr)
    result = run_simulation(scenario, preset, meshcat=meshcat, realtime=args.realtime,
                            record=not args.no_replay)
    metrics = write_report(result, out)
    print(summary_table(metrics))
    print(f"wrote {out}/metrics.json, paths.png, error.png, forces.png, phases.png, log.npz, "
          f"events.jsonl{', replay.html' if result.replay_html else ''}")
    return 0 if metrics["completed"] else 1
