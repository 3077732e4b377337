"""``drake-fold faults``: the fault-injection suite on the simulated cell, one verdict per case."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from drake_fold.cli_args import number

#: Columns of the printed table: (header, faults.json key, format).
COLUMNS = (("scenario", "name", "{:<28s}"), ("seed", "seed", "{:>4}"), ("pass", "passed", "{:<4s}"),
           ("v/vmax", "max_joint_velocity_fraction", "{:>6.3f}"),
           ("ee m/s", "max_ee_speed_mps", "{:>6.3f}"), ("tension N", "max_tension_n", "{:>9.2f}"),
           ("reaction", "reaction", "{:<8s}"), ("expected", "expected_reaction", "{:<8s}"),
           ("ms", "reaction_time_ms", "{:>6.0f}"), ("resumed", "resumed", "{:<7s}"),
           ("log", "log_complete", "{:<4s}"))


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "faults", help="run the fault-injection scenarios and judge each run",
        description="Runs each fault scenario (drake_fold/faults/scenarios.yaml: the two_folds "
                    "scenario plus one injected fault) in closed loop with each of its seeds, "
                    "judges it (no limit exceeded, grasp point within 0.25 m/s, the expected "
                    "reaction within its deadline, the expected behaviour, resumed where it "
                    "safely can, complete logs), prints a table and writes DIR/faults.json.")
    p.add_argument("--only", default=None, help="comma-separated scenario names (default: all)")
    p.add_argument("--out", type=Path, default=Path("runs/faults"), help="output folder")
    p.add_argument("--force", action="store_true", help="replace a non-empty --out")
    p.add_argument("--seeds", default=None,
                   help="seeds for every case, e.g. 0-2 or 4 (default: each case's, 0,1,2)")
    p.add_argument("--seed", type=number(0, 2**32 - 1, integer=True), default=None,
                   help="one seed for every case (same as --seeds N)")
    p.add_argument("--jobs", type=number(1, 64, integer=True), default=1,
                   help="runs in parallel processes (default 1)")
    p.add_argument("--suite", type=Path, default=None, help="suite YAML (default: the shipped one)")
    p.add_argument("--from-start", action="store_true",
                   help="simulate every run from t = 0 (default: runs of a seed start from "
                        "one shared fault-free run stopped just before the robot's first "
                        "lift, drake_fold/branching.py)")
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


def _reference_key(case, seed: int) -> tuple[str, int]:
    import dataclasses

    from drake_fold.faults.suite import reference_faults
    from drake_fold.provenance import config_digest

    return config_digest(dataclasses.replace(case.scenario, faults=reference_faults(case),
                                             name="")), int(seed)


def _reference(case, seed: int, branched: bool):
    from drake_fold.faults.suite import reference_run

    return reference_run(case, seed, branched)


def _case_run(case, seed: int, reference, branched: bool):
    from drake_fold.faults.suite import run_case

    return run_case(case, seed, progress=False, reference=reference, branched=branched)


def deadline_review(entries: list[dict], tick_ms: float) -> dict:
    """Per case: its deadline [ms], the slowest measured reaction over its seeds [ms] and
    their ratio (a deadline should be at most twice the slowest reaction seen). A reaction
    faster than one control tick ``tick_ms`` [ms] (the same tick) counts as one tick: no
    deadline can be tighter."""
    out: dict = {}
    for e in entries:
        r = out.setdefault(e["name"], {"deadline_ms": e["deadline_ms"], "seeds": [],
                                       "reaction_ms": [], "passed": True})
        r["seeds"].append(e["seed"])
        r["reaction_ms"].append(e["reaction_time_ms"])
        r["passed"] = r["passed"] and e["passed"]
    for r in out.values():
        finite = [x for x in r["reaction_ms"] if isinstance(x, float) and math.isfinite(x)]
        r["max_reaction_ms"] = max(finite) if finite else math.nan
        r["deadline_over_max_reaction"] = (r["deadline_ms"] / max(r["max_reaction_ms"], tick_ms)
                                           if finite else math.nan)
    return out


def run(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from drake_fold.cli_args import CliError, OutputFolder, check_out_dir, write_text_atomic
    from drake_fold.commands.compare import parse_seeds
    from drake_fold.faults.suite import (
        SUITE_PATH,
        folds_judged,
        load_cases,
        reference_faults,
        select_cases,
    )
    from drake_fold.scenario import load_scenario

    if args.suite is not None and not args.suite.is_file():
        raise CliError(f"--suite {args.suite}: no such file")
    seeds = None
    if args.seeds is not None:
        try:
            seeds = parse_seeds(args.seeds)
        except ValueError as e:
            raise CliError(f"--seeds: {e}") from None
    elif args.seed is not None:
        seeds = [args.seed]
    cases = select_cases(load_cases(args.suite or SUITE_PATH), args.only)
    if args.list:
        for c in cases:
            print(f"{c.name:<28s} {c.expect.reaction:<8s} {c.expect.outcome:<7s} "
                  f"seeds {','.join(str(s) for s in (seeds or c.seeds))}  {c.description}")
        return 0
    check_out_dir(args.out, force=args.force)
    runs = [(c, s) for c in cases for s in (seeds or c.seeds)]
    refs_needed = {}
    for c, s in runs:
        if c.expect.needs_reference:
            refs_needed.setdefault(_reference_key(c, s), (c, s))
    wall0 = time.perf_counter()
    entries: list[dict] = []
    with OutputFolder(args.out) as folder:
        partial = folder.path / "faults.json"
        pool = ProcessPoolExecutor(max_workers=args.jobs) if args.jobs > 1 else None
        try:
            submit = (pool.submit if pool else lambda fn, *a: _Done(fn(*a)))
            refs = {}
            for k, (c, s) in refs_needed.items():
                what = ("its spiked frames without a hand" if reference_faults(c)
                        else "without its fault")
                print(f"[reference] {c.name} scenario, {what}, seed {s}", file=sys.stderr,
                      flush=True)
                refs[k] = submit(_reference, c, s, not args.from_start)
            # The longest runs (faults in a later fold) first, those that need no reference
            # while the references run: fewer idle workers at the end.
            order = sorted(runs, key=lambda r: (r[0].expect.needs_reference, -folds_judged(r[0])))
            futures = []
            for c, s in order:
                ref = refs[_reference_key(c, s)].result() if c.expect.needs_reference else None
                if pool is None:
                    print(f"[{len(futures) + 1}/{len(runs)}] {c.name} seed {s}: {c.description}",
                          file=sys.stderr, flush=True)
                futures.append(submit(_case_run, c, s, ref, not args.from_start))
                if pool is None:
                    _report(futures[-1].result(), entries, partial, len(runs))
            if pool is not None:
                for f in futures:
                    _report(f.result(), entries, partial, len(runs))
        finally:
            if pool is not None:
                pool.shutdown(cancel_futures=True)
        rank = {(c.name, s): i for i, (c, s) in enumerate(runs)}
        entries.sort(key=lambda e: rank[(e["name"], e["seed"])])
        review = deadline_review(entries, 1e3 * load_scenario().control_period)
        write_text_atomic(partial, json.dumps(_json_safe(entries), indent=1))
        write_text_atomic(folder.path / "deadlines.json", json.dumps(_json_safe(review), indent=1))
    print(table(entries))
    for name, r in review.items():
        ratio = r["deadline_over_max_reaction"]
        if math.isfinite(ratio) and ratio > 2.0:
            print(f"note: {name}: deadline {r['deadline_ms']:.0f} ms is {ratio:.1f}x its slowest "
                  f"reaction ({r['max_reaction_ms']:.0f} ms)")
    passed = sum(e["passed"] for e in entries)
    print(f"{passed}/{len(entries)} passed ({len(review)} scenarios) in "
          f"{time.perf_counter() - wall0:.0f} s; wrote {args.out / 'faults.json'} and "
          f"{args.out / 'deadlines.json'}")
    return 0 if passed == len(entries) else 1


class _Done:
    """A finished result with the Future interface (the serial path)."""

    def __init__(self, value) -> None:
        self._value = value

    def result(self):
        return self._value


def _report(entry: dict, entries: list, partial: Path, total: int) -> None:
    from drake_fold.cli_args import write_text_atomic

    entries.append(entry)
    write_text_atomic(partial, json.dumps(_json_safe(entries), indent=1))
    status = "PASS" if entry["passed"] else "FAIL: " + "; ".join(entry["reasons"])
    print(f"    [{len(entries)}/{total}] {entry['name']} seed {entry['seed']}: {status} "
          f"(reaction {entry['reaction']}, {entry['reaction_time_ms']:.0f} ms; "
          f"{entry['wall_time_s']:.0f} s wall)", file=sys.stderr, flush=True)
