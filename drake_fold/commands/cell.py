"""``drake-fold cell``: write a Meshcat HTML (and a PNG render) of the cell."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("cell", help="write a Meshcat HTML and a PNG of the cell models")
    p.add_argument("--scenario", default="two_folds", help="shipped scenario name or YAML path")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--no-png", action="store_true", help="skip the VTK render")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from drake_fold.scenario import load_scenario
    from drake_fold.station.cell_view import write_cell_view

    scenario = load_scenario(args.scenario)
    files = write_cell_view(scenario, args.out, png=not args.no_png)
    for kind, path in files.items():
        print(f"{kind}: {path}")
    return 0
