"""``drake-fold cell``: write a Meshcat HTML (and a PNG render) of the cell."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    from drake_fold.cli_args import number

    p = subparsers.add_parser("cell", help="write a Meshcat HTML and a PNG of the cell models")
    p.add_argument("--scenario", default="two_folds", help="shipped scenario name or YAML path")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--no-png", action="store_true", help="skip the VTK render")
    p.add_argument("--force", action="store_true", help="replace a non-empty --out")
    p.add_argument("--reach", action="store_true",
                   help="write reach.png instead: where a corner can be grasped, carried and "
                        "released (IK over a grid of the table), the shipped layouts drawn on it")
    p.add_argument("--reach-step", type=number(0.005, 0.2), default=0.05,
                   help="grid step of --reach [m] (default 0.05)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from drake_fold.cli_args import OutputFolder, check_out_dir
    from drake_fold.scenario import load_scenario
    from drake_fold.station.scene_view import write_cell_view

    check_out_dir(args.out, force=args.force)
    scenario = load_scenario(args.scenario)
    if args.reach:
        return _reach(args, scenario)
    with OutputFolder(args.out) as folder:
        files = write_cell_view(scenario, folder.path, png=not args.no_png)
    for kind, path in files.items():
        print(f"{kind}: {args.out / Path(path).name}")
    return 0


def _reach(args: argparse.Namespace, scenario) -> int:
    from drake_fold.analysis.reach_map import plot_reach_map, reach_grid
    from drake_fold.cli_args import OutputFolder
    from drake_fold.control.presets import load_preset
    from drake_fold.control.reach import ReachModel
    from drake_fold.scenario import cloth_corners_xy, load_scenario, shipped_scenarios

    step = args.reach_step
    model = ReachModel(scenario, load_preset(scenario.controller).reach)
    xs, ys, counts = reach_grid(model, scenario, step)
    outlines = {name: cloth_corners_xy(load_scenario(name)) for name in shipped_scenarios()}
    with OutputFolder(args.out) as folder:
        plot_reach_map(xs, ys, counts, scenario, outlines, folder.path / "reach.png")
    share = float((counts == 4).mean())
    print(f"reach.png: {args.out / 'reach.png'} ({100 * share:.0f} % of the table top reachable "
          f"for every corner heading, grid {step:g} m)")
    return 0
