"""Layout sweep: does the cell fold wherever the reach map says it can, and refuse elsewhere?

Cloth centres on a grid over the table (x 0.45 / 0.60 / 0.75 m, y −0.15 / 0 / 0.15 m), sizes
0.3 × 0.5, 0.4 × 0.4 and 0.5 × 0.7 m, yaw 0° and 30°: 54 layouts of the ``two_folds`` cell
(operator, seed and everything else as shipped). On that table every cloth that fits has a
reachable plan for the person's corner, so three *far* layouts (54–56) move the table, the
Kinect and the person 0.33 m further out and put a 0.3 × 0.5 m cloth at x = 1.05 m, beyond the
arm's reach: they exercise the refusal (each run stops 20 s in). Per layout:

* ``valid``: the Scenario loads (a cloth off the table, on the base or out of the Kinect's view
  is a configuration error and is not run);
* ``map_feasible``: :func:`drake_fold.analysis.reach_map.layout_verdict` — every corner and
  edge mid-point a fold may hand the robot is reachable (grasp, travel, pre-grasp, lift, place);
* the closed-loop run (``run_simulation``, default preset): folds completed, RMS following
  error per fold, Decide's reach verdict per fold (``reachable``: the person's plan;
  ``re-planned``: the other fold direction; ``refused``) and how long after its Decide a
  refusal came, and whether any approach timed out (the failure the reach check exists to
  prevent).

Writes ``layout_sweep.json`` and prints a table. Run from the repository root:
``python benchmarks/layout_sweep.py [--jobs 2] [--out DIR] [--seed 0] [--only K,K,...]``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

CENTRES_X = (0.45, 0.60, 0.75)
CENTRES_Y = (-0.15, 0.0, 0.15)
SIZES = ((0.3, 0.5), (0.4, 0.4), (0.5, 0.7))
YAWS = (0.0, 30.0)
#: The far layouts: table, Kinect and person moved out by FAR_SHIFT [m], cloth centres [m].
FAR_SHIFT = 0.33
FAR_CENTRES = ((1.05, -0.2), (1.05, 0.0), (1.05, 0.2))
FAR_DURATION = 20.0


def layouts() -> list[dict]:
    """The swept layouts, in a fixed order."""
    grid = [{"centre": [x, y], "size": list(size), "yaw_deg": yaw}
            for size, yaw, x, y in itertools.product(SIZES, YAWS, CENTRES_X, CENTRES_Y)]
    far = [{"centre": list(c), "size": [0.3, 0.5], "yaw_deg": 0.0, "far": True}
           for c in FAR_CENTRES]
    return grid + far


def scenario_for(layout: dict, seed: int):
    """The two_folds Scenario with this layout (raises ConfigError for an unusable one)."""
    from drake_fold.config.validation import validate
    from drake_fold.scenario import load_scenario

    s = load_scenario("two_folds")
    s.seed = seed
    s.cell.fabric_center_xy = list(layout["centre"])
    s.cell.fabric_yaw_deg = float(layout["yaw_deg"])
    s.fabric.size = list(layout["size"])
    if layout.get("far"):
        c = s.cell
        c.table_center_xy = [c.table_center_xy[0] + FAR_SHIFT, c.table_center_xy[1]]
        c.kinect_position = [c.kinect_position[0] + FAR_SHIFT, *c.kinect_position[1:]]
        op = s.operator
        op.standing_position = [op.standing_position[0] + FAR_SHIFT, *op.standing_position[1:]]
        s.duration_limit = FAR_DURATION
    s.name = "layout_sweep"
    validate(s)
    return s


def run_layout(index: int, layout: dict, seed: int) -> dict:
    """One layout: validity, the reach map's verdict and the closed-loop run."""
    from drake_fold.analysis.reach_map import layout_verdict
    from drake_fold.config.validation import ConfigError
    from drake_fold.control.presets import load_preset
    from drake_fold.control.reach import ReachModel
    from drake_fold.decision.phases import Phase
    from drake_fold.report import compute_metrics
    from drake_fold.simulation import run_simulation

    out = {"index": index, **layout, "valid": True}
    try:
        scenario = scenario_for(layout, seed)
    except ConfigError as e:
        return {**out, "valid": False, "why": str(e)}
    preset = load_preset(scenario.controller)
    feasible, why = layout_verdict(ReachModel(scenario, preset.reach), scenario)
    out.update(map_feasible=feasible, map_why=why)
    t0 = time.perf_counter()
    result = run_simulation(scenario, preset, progress=False, record=False)
    m = compute_metrics(result)
    events = result.task_events
    decide_t = [e["t"] for e in events if e["to"] == Phase.Decide.name]
    refusals = [e for e in events if e["from"] == Phase.Decide.name and "refused" in e["reason"]]
    refusal_delay = []
    for e in refusals:
        before = [t for t in decide_t if t <= e["t"] + 1e-9]
        refusal_delay.append(e["t"] - before[-1] if before else float("nan"))
    decide = []
    for e in events:
        if e["from"] != Phase.Decide.name:
            continue
        if "refused" in e["reason"]:
            decide.append("refused")
        elif e["to"] == Phase.RobotApproach.name:
            decide.append("re-planned" if "re-planned" in e["reason"] else "reachable")
    out.update(
        decide=decide,
        folds_completed=sum(1 for f in m["folds"] if f["completed"]),
        completed=bool(m["completed"]),
        following_error_cm=[f["following_error_cm"]["rms"] for f in m["folds"]],
        refused=[e["reason"] for e in refusals], refusal_delay_s=refusal_delay,
        approach_timeouts=sum(1 for e in events if "pre-grasp pose not reached" in e["reason"]),
        last_event=events[-1]["reason"] if events else "",
        wall_s=time.perf_counter() - t0)
    return out


def summary(rows: list[dict]) -> dict:
    """The shares the reach issue asks for, by the map's verdict and by Decide's."""
    valid = [r for r in rows if r["valid"]]
    feas = [r for r in valid if r["map_feasible"]]
    infeas = [r for r in valid if not r["map_feasible"]]
    done = [r for r in feas if r["completed"]]
    refused_in_time = [r for r in infeas if r["refused"] and max(r["refusal_delay_s"]) <= 1.0]
    accepted = [r for r in valid if r["decide"] and not r["refused"]]
    refused = [r for r in valid if r["refused"]]
    return {"decide_accepted": len(accepted),
            "decide_accepted_completed": sum(1 for r in accepted if r["completed"]),
            "decide_accepted_completed_share":
                sum(1 for r in accepted if r["completed"]) / len(accepted) if accepted else None,
            "decide_refused": len(refused),
            "decide_refused_within_1s": sum(1 for r in refused
                                            if max(r["refusal_delay_s"]) <= 1.0),
            "layouts": len(rows), "valid": len(valid), "map_feasible": len(feas),
            "feasible_completed": len(done),
            "feasible_completed_share": len(done) / len(feas) if feas else None,
            "map_infeasible": len(infeas),
            "infeasible_refused_within_1s": len(refused_in_time),
            "infeasible_completed": sum(1 for r in infeas if r["completed"]),
            "approach_timeouts": sum(r.get("approach_timeouts", 0) for r in valid),
            "refusals_later_than_1s": sum(1 for r in valid for d in r.get("refusal_delay_s", [])
                                          if not d <= 1.0)}


def table(rows: list[dict]) -> str:
    """A markdown table of the rows."""
    lines = ["| # | centre [m] | size [m] | yaw | map | Decide | folds | RMS per fold [cm] | "
             "refused (after Decide) | note |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: r["index"]):
        c, s = r["centre"], r["size"]
        far = " (far)" if r.get("far") else ""
        head = f"| {r['index']} | ({c[0]:.2f}, {c[1]:+.2f}){far} | {s[0]:.1f} × {s[1]:.1f} | " \
               f"{r['yaw_deg']:.0f}° |"
        if not r["valid"]:
            lines.append(f"{head} invalid | – | – | – | – | {r['why'][:70]} |")
            continue
        rms = ", ".join(f"{e:.2f}" for e in r["following_error_cm"] if e == e)
        ref = ", ".join(f"{d:.2f} s" for d in r["refusal_delay_s"]) or "–"
        note = "" if r["completed"] else r["last_event"][:70]
        lines.append(f"{head} {'feasible' if r['map_feasible'] else 'infeasible'} | "
                     f"{', '.join(r['decide']) or '–'} | {r['folds_completed']}/2 | {rms or '–'} | {ref} | {note} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=1, help="parallel runs")
    ap.add_argument("--seed", type=int, default=0, help="operator/sensor seed of every run")
    ap.add_argument("--out", type=Path, default=Path("layout_sweep"), help="output folder")
    ap.add_argument("--only", default="", help="comma-separated layout indices")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error("--jobs: must be >= 1")
    todo = list(enumerate(layouts()))
    if args.only:
        keep = {int(k) for k in args.only.split(",")}
        todo = [(i, lay) for i, lay in todo if i in keep]
    args.out.mkdir(parents=True, exist_ok=True)
    rows, t0 = [], time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_layout, i, lay, args.seed) for i, lay in todo]
        for n, fut in enumerate(as_completed(futures), 1):
            r = fut.result()
            rows.append(r)
            state = ("invalid" if not r["valid"] else
                     f"map {'ok' if r['map_feasible'] else 'no'}, folds {r['folds_completed']}/2"
                     + (", refused" if r["refused"] else ""))
            print(f"[{n}/{len(todo)}] layout {r['index']}: {state} "
                  f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
            data = {"seed": args.seed, "summary": summary(rows), "layouts": rows}
            (args.out / "layout_sweep.json").write_text(json.dumps(data, indent=1))
    print(table(rows))
    print(json.dumps(summary(rows), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
