"""``drake-fold faults``: the fault-injection suite on the simulated cell, one verdict per case."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

#: Columns of the printed table: (header, faults.json key, format).
COLUMNS = (("scenario", "name", "{:<24s}"), ("pass", "passed", "{:<4s}"),
           ("v/vmax", "max_joint_velocity_fraction", "{:>6.3f}"),
           ("ee m/s", "max_ee_speed_mps", "{:>6.3f}"), ("tension N", "max_tension_n", "{:>9.2f}"),
           ("reaction", "reaction", "{:<8s}"), ("expected", "expected_reaction", "{:<8s}"),
           ("ms", "reaction_time_ms", "{:>6.0f}"), ("resumed", "resumed", "{:<7s}"),
           ("log", "log_complete", "{:<4s}"))


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "faults", help="run the fault-injection scenarios and judge each run",
        description="Runs each fault scenario (drake_fold/faults/scenarios.yaml: the two_folds "
                    "scenario plus one injected fault) in closed loop, judges it (no limit "
                    "exceeded, the expected reaction within its deadline, resumed where it "
                    "safely can, complete logs), prints a table and writes DIR/faults.json.")
    p.add_argument("--only", default=None, help="comma-separated scenario names (default: all)")
    p.add_argument("--out", type=Path, default=Path("runs/faults"), help="output folder")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument("--suite", type=Path, default=None, help="suite YAML (default: the shipped one)")
    p.add_argument("--list", action="store_true", help="list the scenarios and exit")
    p.set_defaults(handler=run)


def _cell(value, fmt: str) -> str:
    if isinstance(value, bool):
        return fmt.format("yes" if value else "no")
    if isinstance(value, float) and not math.isfinite(value):
        return fmt.replace("f}", "s}").replace(".0s", "s").replace(".2s", "s").replace(
            ".3s", "s").format("-")
    return fmt.format(value)


def table(entries: list[dict]) -> str:
    """The verdicts as a fixed-width text table (one row per scenario)."""
    head = "  ".join(_cell(h, fmt.replace(".3f", "s").replace(".2f", "s").replace(".0f", "s"))
                     for h, _, fmt in COLUMNS)
    rows = [head, "-" * len(head)]
    for e in entries:
        rows.append("  ".join(_cell(e[k], fmt) for _, k, fmt in COLUMNS))
        if e.get("reasons"):
            rows.append("      why: " + "; ".join(e["reasons"]))
    return "\n".join(rows)


def _json_safe(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    return x


def run(args: argparse.Namespace) -> int:
    from drake_fold.faults.suite import SUITE_PATH, load_cases, run_case, select_cases

    cases = select_cases(load_cases(args.suite or SUITE_PATH), args.only)
    if args.list:
        for c in cases:
            print(f"{c.name:<24s} {c.expect.reaction:<8s} {c.expect.outcome:<7s} {c.description}")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "faults.json"
    entries = []
    wall0 = time.perf_counter()
    for i, case in enumerate(cases, 1):
        print(f"[{i}/{len(cases)}] {case.name}: {case.description}", file=sys.stderr, flush=True)
        entry = run_case(case, args.seed, progress=sys.stderr.isatty())
        entries.append(entry)
        path.write_text(json.dumps(_json_safe(entries), indent=1))
        status = "PASS" if entry["passed"] else "FAIL: " + "; ".join(entry["reasons"])
        print(f"    {status} (reaction {entry['reaction']}, "
              f"{entry['reaction_time_ms']:.0f} ms; {entry['wall_time_s']:.0f} s wall)",
              file=sys.stderr, flush=True)
    print(table(entries))
    passed = sum(e["passed"] for e in entries)
    print(f"{passed}/{len(entries)} passed in {time.perf_counter() - wall0:.0f} s; wrote {path}")
    return 0 if passed == len(entries) else 1
