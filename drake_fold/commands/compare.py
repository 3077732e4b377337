"""``drake-fold compare``: controller presets side by side on the same seeds, paired by fold,
optionally over a sweep of the operator's carry speed (:mod:`drake_fold.analysis.comparison`).

Each run is kept as ``OUT[/speed_V]/PRESET/seed_N/metrics.json`` (written atomically), with its
``provenance`` (SHA-256 of the simulated Scenario and of the preset, the code version).
``--resume`` reuses a run only when its file parses and its provenance and seed are those of
the run it stands for now; any other is run again, with a line saying why.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from drake_fold.analysis import comparison
from drake_fold.cli_args import CliError, check_out_dir, number, write_text_atomic

#: Most seeds one comparison takes.
MAX_SEEDS = 10_000


def parse_seeds(text: str) -> list[int]:
    """Seeds from '1-10', '1,3,5' or '4' (inclusive ranges).

    Raises:
        ValueError: malformed text or an empty/negative range.
    """
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                if b < a or a < 0:
                    raise ValueError
                if b - a >= MAX_SEEDS or b > 2**32 - 1:
                    raise ValueError
                seeds += list(range(a, b + 1))
            elif part:
                seeds.append(int(part))
                if not 0 <= seeds[-1] <= 2**32 - 1:
                    raise ValueError
        except ValueError:
            raise ValueError(f"bad seed or seed range {part!r} (seeds 0..2^32-1, ranges "
                             f"A-B with A <= B, at most {MAX_SEEDS})") from None
        if len(seeds) > MAX_SEEDS:
            raise ValueError(f"more than {MAX_SEEDS} seeds in {text!r}")
    if not seeds:
        raise ValueError(f"no seeds in {text!r}")
    return seeds


def parse_speeds(text: str) -> list[float]:
    """Operator carry speeds [m/s] from '0.02,0.05,0.1': each finite and > 0, at most 1 m/s.

    Raises:
        ValueError: an unparsable, non-positive, non-finite or too large value (named).
    """
    speeds = []
    for part in text.split(","):
        part = part.strip()
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f"--operator-speeds: {part!r} is not a number") from None
        if not math.isfinite(v) or v <= 0.0 or v > 1.0:
            raise ValueError(f"--operator-speeds: {part!r} must be a speed in (0, 1] m/s")
        speeds.append(v)
    return speeds


def register(subparsers) -> None:
    p = subparsers.add_parser("compare", help="run controller presets on the same seeds and compare")
    p.add_argument("--controllers", default="original,default",
                   help="comma-separated preset names or YAML paths (the first is the baseline)")
    p.add_argument("--seeds", default="1-10", help="seeds, e.g. 1-10 or 1,4,7")
    p.add_argument("--scenario", default="two_folds", help="shipped scenario name or YAML path")
    p.add_argument("--operator-speeds", default=None, metavar="V1,V2,...",
                   help="sweep the operator's carry speed [m/s] (both folds; the scenario's "
                        "other operator settings kept); writes speed_sweep.png")
    p.add_argument("--out", type=Path, default=Path("runs/compare"), help="output folder")
    p.add_argument("--resume", action="store_true",
                   help="reuse runs already in --out (PRESET/seed_N/metrics.json) instead of "
                        "running them again (an interrupted or split comparison)")
    p.add_argument("--jobs", type=number(1, 64, integer=True), default=1,
                   help="simulations run in parallel processes (default 1)")
    p.add_argument("--force", action="store_true",
                   help="replace a non-empty --out (without --resume)")
    p.set_defaults(handler=run)


def run_scenario(scenario_name: str, seed: int, speed: float | None):
    """The Scenario of one comparison run (the seed and, in a sweep, the carry speed set)."""
    from drake_fold.scenario import load_scenario

    scenario = load_scenario(scenario_name)
    scenario.seed = seed
    if speed is not None:
        scenario.operator.fold_speed = float(speed)
        scenario.operator.fold_speeds = []
    return scenario


def expected_provenance(scenario_name: str, preset, seed: int, speed: float | None) -> dict:
    """The ``provenance`` a run's metrics.json holds when it was made by this code from these
    inputs (:func:`drake_fold.provenance.run_provenance` of the simulated Scenario)."""
    from drake_fold.provenance import run_provenance
    from drake_fold.simulation import effective_scenario

    scenario = effective_scenario(run_scenario(scenario_name, seed, speed), preset)
    return run_provenance(scenario, preset)


def reuse_problem(path: Path, expected: dict, seed: int) -> tuple[dict | None, str]:
    """(the run's metrics, "") when ``path`` can stand for the run, else (None, why not)."""
    try:
        m = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        return None, f"does not parse ({type(e).__name__}: {e})"
    if not isinstance(m, dict) or not isinstance(m.get("folds"), list):
        return None, "is not a run's metrics (no folds)"
    if m.get("interrupted"):
        return None, "is an interrupted run"
    if m.get("seed") != seed:
        return None, f"has seed {m.get('seed')!r}, not {seed}"
    got = m.get("provenance")
    if not isinstance(got, dict):
        return None, "records no provenance (older code)"
    for key, what in (("scenario_sha256", "scenario"), ("preset_sha256", "preset"),
                      ("code_version", "code version")):
        if got.get(key) != expected[key]:
            return None, f"was made with a different {what} ({str(got.get(key))[:16]} vs " \
                         f"{str(expected[key])[:16]})"
    return m, ""


def _run_one(scenario_name: str, preset_name: str, seed: int, speed: float | None
             ) -> tuple[dict, float]:
    """One simulation (in a worker process when --jobs > 1): (metrics, wall time [s])."""
    from drake_fold.control.presets import load_preset
    from drake_fold.report import compute_metrics
    from drake_fold.simulation import run_simulation

    scenario = run_scenario(scenario_name, seed, speed)
    result = run_simulation(scenario, load_preset(preset_name), record=False, progress=False)
    metrics = compute_metrics(result)
    metrics["operator_fold_speed_m_s"] = speed
    return metrics, float(result.wall_time)


def _run_dir(out: Path, speed: float | None, preset: str, seed: int) -> Path:
    base = out if speed is None else out / f"speed_{speed:g}"
    return base / preset / f"seed_{seed}"


def _fmt(x: float, spec: str = ".2f") -> str:
    return format(x, spec) if x is not None and math.isfinite(x) else "—"


def _table(summary: dict, names: list[str]) -> str:
    lines = [f"{'preset':<18} {'runs':>4} {'folds done':>10} {'err rms cm':>10} "
             f"{'vs est cm':>9} {'travel min (mean/fold)':>22} {'op cm/s':>7} {'safety ev':>9}"]
    for n in names:
        s = summary[n]
        means = ", ".join(_fmt(v) for v in s["robot_to_hand_travel_mean_by_fold"].values())
        travel = f"{_fmt(s['robot_to_hand_travel_min'])} ({means})"
        lines.append(f"{n:<18} {s['runs']:>4} {s['folds_completed']:>4}/{s['folds_total']:<5} "
                     f"{_fmt(s['following_error_cm']['rms']):>10} "
                     f"{_fmt(s['following_error_vs_estimate_cm']['rms']):>9} "
                     f"{travel:>22} "
                     f"{_fmt(s['operator_speed_cm_s_mean'], '.1f'):>7} "
                     f"{s['safety_events_total']:>9}")
    return "\n".join(lines)


def _compare(runs: dict[str, dict[int, dict]], names: list[str]) -> dict:
    summary = {n: comparison.preset_summary(runs[n]) for n in names}
    pairs = {n: comparison.paired(runs[names[0]], runs[n]) for n in names[1:]}
    return {"presets": summary, "paired": pairs}


def run(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from drake_fold.control.presets import load_preset
    from drake_fold.report import _json_safe

    try:
        seeds = parse_seeds(args.seeds)
        speeds = parse_speeds(args.operator_speeds) if args.operator_speeds is not None else None
    except ValueError as e:
        raise CliError(str(e) if str(e).startswith("--") else f"--seeds: {e}") from None
    check_out_dir(args.out, force=args.force or args.resume)
    names = [n.strip() for n in args.controllers.split(",") if n.strip()]
    if not names:
        raise CliError(f"--controllers: no preset in {args.controllers!r}")
    presets = {n: load_preset(n) for n in names}  # fail early on a bad name
    from drake_fold.scenario import load_scenario

    load_scenario(args.scenario)  # fail early on a bad scenario
    grid = [None] if speeds is None else speeds
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict[tuple, dict] = {}
    todo = []
    for v in grid:
        for seed in seeds:
            for name in names:
                path = _run_dir(args.out, v, presets[name].name, seed) / "metrics.json"
                if args.resume and path.is_file():
                    m, why = reuse_problem(path, expected_provenance(
                        args.scenario, presets[name], seed, v), seed)
                    if m is not None:
                        results[(v, name, seed)] = m
                        print(f"reused {path}", file=sys.stderr, flush=True)
                        continue
                    print(f"running again: {path} {why}", file=sys.stderr, flush=True)
                todo.append((v, name, seed))

    def record(v, name: str, seed: int, m: dict, wall: float, k: int) -> None:
        run_dir = _run_dir(args.out, v, presets[name].name, seed)
        run_dir.mkdir(parents=True, exist_ok=True)
        write_text_atomic(run_dir / "metrics.json", json.dumps(_json_safe(m), indent=2))
        results[(v, name, seed)] = m
        errs = [round(f["following_error_cm"]["rms"], 2) if f["completed"] else "not done"
                for f in m["folds"]]
        where = "" if v is None else f" at {v:g} m/s"
        print(f"[{k}/{len(todo)}] {name} seed {seed}{where}: completed {m['completed']}, "
              f"following error RMS per fold {errs} cm, wall {wall:.0f} s",
              file=sys.stderr, flush=True)

    if args.jobs == 1:
        for k, (v, name, seed) in enumerate(todo, 1):
            print(f"[{k}/{len(todo)}] {name} seed {seed} ...", file=sys.stderr, flush=True)
            record(v, name, seed, *_run_one(args.scenario, name, seed, v), k)
    elif todo:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = {pool.submit(_run_one, args.scenario, n, s, v): (v, n, s)
                       for v, n, s in todo}
            for k, fut in enumerate(futures, 1):
                v, name, seed = futures[fut]
                record(v, name, seed, *fut.result(), k)

    def runs_at(v) -> dict[str, dict[int, dict]]:
        out = {}
        for n in names:
            out[n] = {}
            for seed in seeds:
                m = dict(results[(v, n, seed)])
                m.pop("task_events", None)
                out[n][seed] = m
        return out

    report = {"scenario": args.scenario, "seeds": seeds, "baseline": names[0],
              "usable_rms_cm": comparison.USABLE_RMS_CM}
    if speeds is None:
        runs = runs_at(None)
        report |= _compare(runs, names)
        report["runs"] = {n: [runs[n][s] for s in seeds] for n in names}
        report["following_error_ratio_vs_baseline"] = {
            n: p["following_error_cm"]["ratio"] for n, p in report["paired"].items()}
        print(_table(report["presets"], names))
        _print_pairs(report["paired"], names[0])
    else:
        sweep = []
        for v in speeds:
            row = {"operator_speed_m_s": v} | _compare(runs_at(v), names)
            sweep.append(row)
            print(f"operator carry speed {v:g} m/s")
            print(_table(row["presets"], names))
            _print_pairs(row["paired"], names[0])
        report["sweep"] = sweep
        report["usable_speed_m_s"] = {n: comparison.usable_speed(sweep, n) for n in names}
        comparison.plot_speed_sweep(sweep, names, args.out / "speed_sweep.png")
        for n, v in report["usable_speed_m_s"].items():
            print(f"usable speed {n}: {'none of the swept' if v is None else f'{v:g} m/s'} "
                  f"(every fold completed, RMS <= {comparison.USABLE_RMS_CM:g} cm vs the "
                  "true hand)")
        print(f"wrote {args.out / 'speed_sweep.png'}")
    write_text_atomic(args.out / "comparison.json", json.dumps(_json_safe(report), indent=2))
    print(f"wrote {args.out / 'comparison.json'}")
    return 0


def _print_pairs(pairs: dict, base: str) -> None:
    for n, p in pairs.items():
        fe, fv = p["following_error_cm"], p["following_error_vs_estimate_cm"]
        print(f"paired folds {base} / {n}: {len(p['folds'])}; following error ratio "
              f"{_fmt(fe['ratio'])}x vs the true hand ({_fmt(fe['baseline_rms'])} / "
              f"{_fmt(fe['other_rms'])} cm), {_fmt(fv['ratio'])}x vs the estimate "
              f"({_fmt(fv['baseline_rms'])} / {_fmt(fv['other_rms'])} cm); completed by "
              f"{base} only {p['only_baseline_completed']}, by {n} only "
              f"{p['only_other_completed']}")
