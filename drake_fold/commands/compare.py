"""``drake-fold compare``: controller presets side by side on the same seeds."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def parse_seeds(text: str) -> list[int]:
    """Seeds from '1-10', '1,3,5' or '4' (inclusive ranges).

    Raises:
        ValueError: malformed text or an empty/negative range.
    """
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if "-" in part:
            a, b = (int(x) for x in part.split("-", 1))
            if b < a or a < 0:
                raise ValueError(f"bad seed range {part!r}")
            seeds += list(range(a, b + 1))
        elif part:
            seeds.append(int(part))
    if not seeds:
        raise ValueError(f"no seeds in {text!r}")
    return seeds


def register(subparsers) -> None:
    p = subparsers.add_parser("compare", help="run controller presets on the same seeds and compare")
    p.add_argument("--controllers", default="original,default",
                   help="comma-separated preset names or YAML paths (the first is the baseline)")
    p.add_argument("--seeds", default="1-10", help="seeds, e.g. 1-10 or 1,4,7")
    p.add_argument("--scenario", default="two_folds", help="shipped scenario name or YAML path")
    p.add_argument("--out", type=Path, default=Path("runs/compare"), help="output folder")
    p.add_argument("--resume", action="store_true",
                   help="reuse runs already in --out (PRESET/seed_N/metrics.json) instead of "
                        "running them again (an interrupted or split comparison)")
    p.add_argument("--jobs", type=int, default=1,
                   help="simulations run in parallel processes (default 1)")
    p.set_defaults(handler=run)


def _run_one(scenario_name: str, preset_name: str, seed: int) -> tuple[dict, float]:
    """One simulation (in a worker process when --jobs > 1): (metrics, wall time [s])."""
    from drake_fold.control.presets import load_preset
    from drake_fold.report import compute_metrics
    from drake_fold.scenario import load_scenario
    from drake_fold.simulation import run_simulation

    scenario = load_scenario(scenario_name)
    scenario.seed = seed
    result = run_simulation(scenario, load_preset(preset_name), record=False, progress=False)
    return compute_metrics(result), float(result.wall_time)


def _fold_values(metrics: dict, key: str) -> list[float]:
    vals = []
    for f in metrics["folds"]:
        v = f[key]["rms"] if isinstance(f[key], dict) else f[key]
        if v is not None and np.isfinite(v):
            vals.append(float(v))
    return vals


def summarise(per_run: list[dict]) -> dict:
    """Per-preset means over runs: following error (RMS over the collaborating folds), fold
    accuracy, completion, tension."""
    errs, accs, tens = [], [], []
    for m in per_run:
        errs += _fold_values(m, "following_error_cm")
        accs += _fold_values(m, "fold_accuracy_cm")
        tens.append(m["safety"]["max_tension_n"])
    first = [m["folds"][0] for m in per_run if m["folds"]]
    return {"runs": len(per_run),
            "completed_fraction": float(np.mean([m["completed"] for m in per_run])),
            "folds_completed": int(sum(f["completed"] for m in per_run for f in m["folds"])),
            "first_grasp_correct_corner": int(sum(bool(f.get("robot_corner_correct")) and
                                                  bool(f["grasp_success"]) for f in first)),
            "folds_grasp_correct_corner": int(sum(
                bool(f.get("robot_corner_correct")) and bool(f["grasp_success"])
                for m in per_run for f in m["folds"])),
            "max_joint_velocity_fraction": float(max(
                m["safety"]["max_joint_velocity_fraction"] for m in per_run)),
            "max_ee_speed_mps": float(max(m["safety"]["max_ee_speed_mps"] for m in per_run)),
            "folds_with_collaboration": len(errs),
            "following_error_rms_cm_mean": float(np.mean(errs)) if errs else float("nan"),
            "fold_accuracy_cm_mean": float(np.mean(accs)) if accs else float("nan"),
            "max_tension_n_mean": float(np.mean(tens)),
            "safety_events_total": int(sum(len(m["safety"]["events"]) for m in per_run))}


def run(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from drake_fold.control.presets import load_preset
    from drake_fold.report import _json_safe

    names = [n.strip() for n in args.controllers.split(",") if n.strip()]
    seeds = parse_seeds(args.seeds)
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    presets = {n: load_preset(n) for n in names}  # fail early on a bad name
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict[tuple[str, int], dict] = {}
    todo = []
    for seed in seeds:
        for name in names:
            path = args.out / presets[name].name / f"seed_{seed}" / "metrics.json"
            if args.resume and path.is_file():
                results[(name, seed)] = json.loads(path.read_text())
                print(f"reused {path}", file=sys.stderr, flush=True)
            else:
                todo.append((name, seed))

    def record(name: str, seed: int, m: dict, wall: float, k: int) -> None:
        run_dir = args.out / presets[name].name / f"seed_{seed}"
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "metrics.json").write_text(json.dumps(_json_safe(m), indent=2))
        results[(name, seed)] = m
        errs = _fold_values(m, "following_error_cm")
        print(f"[{k}/{len(todo)}] {name} seed {seed}: completed {m['completed']}, following "
              f"error RMS per fold {[round(e, 2) for e in errs]} cm, wall {wall:.0f} s",
              file=sys.stderr, flush=True)

    if args.jobs == 1:
        for k, (name, seed) in enumerate(todo, 1):
            print(f"[{k}/{len(todo)}] {name} seed {seed} ...", file=sys.stderr, flush=True)
            record(name, seed, *_run_one(args.scenario, name, seed), k)
    elif todo:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = {pool.submit(_run_one, args.scenario, n, s): (n, s) for n, s in todo}
            for k, fut in enumerate(futures, 1):
                name, seed = futures[fut]
                record(name, seed, *fut.result(), k)
    runs: dict[str, list[dict]] = {n: [] for n in names}
    for seed in seeds:
        for name in names:
            m = dict(results[(name, seed)])
            m.pop("task_events", None)
            runs[name].append(m)
    summary = {n: summarise(runs[n]) for n in names}
    base = names[0]
    ratios = {n: summary[base]["following_error_rms_cm_mean"] / summary[n]["following_error_rms_cm_mean"]
              for n in names[1:]}
    report = {"scenario": args.scenario, "seeds": seeds, "baseline": base, "presets": summary,
              "following_error_ratio_vs_baseline": ratios, "runs": runs}
    (args.out / "comparison.json").write_text(json.dumps(_json_safe(report), indent=2))
    print(f"{'preset':<12} {'runs':>4} {'completed':>9} {'folds':>5} {'1st corner':>10} "
          f"{'err rms cm':>10} {'accuracy cm':>11} {'tension N':>9} {'safety ev':>9}")
    for n in names:
        s = summary[n]
        print(f"{n:<12} {s['runs']:>4} {s['completed_fraction']:>9.2f} "
              f"{s['folds_completed']:>5} {s['first_grasp_correct_corner']:>10} "
              f"{s['following_error_rms_cm_mean']:>10.2f} "
              f"{s['fold_accuracy_cm_mean']:>11.2f} {s['max_tension_n_mean']:>9.2f} "
              f"{s['safety_events_total']:>9}")
    for n, r in ratios.items():
        print(f"following error ratio {base} / {n}: {r:.2f}×")
    print(f"wrote {args.out / 'comparison.json'}")
    return 0
