"""Run report: ``metrics.json``, the plots, ``log.npz``, ``events.jsonl`` and ``replay.html``.

Every figure in ``metrics.json`` is recomputed here from the logged series (see
:func:`compute_metrics`), so tests can check the file against the logs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from drake_fold.analysis.metrics import (
    along_axis_error,
    error_stats_cm,
    mean_speed_cm_s,
    tick_stats_ms,
    travel_along_axis_cm,
)
from drake_fold.decision.phases import Phase

#: After a fold's release, the cloth is given this long to settle before its corners count [s].
SETTLE_AFTER_RELEASE = 0.5


def _fold_mask(logs: dict, fold: int, phase: Phase) -> np.ndarray:
    return (np.round(logs["phase"][:, 0]) == int(phase)) & (np.round(logs["fold_index"][:, 0]) == fold)


def _fold_window(logs: dict, fold: int) -> tuple[int, int] | None:
    """Sample range [start, stop) from this fold's Decide to the end of its Release."""
    fi = np.round(logs["fold_index"][:, 0])
    ph = np.round(logs["phase"][:, 0])
    idx = np.flatnonzero((fi == fold) & (ph >= int(Phase.Decide)) & (ph <= int(Phase.Release)))
    if idx.size == 0:
        return None
    return int(idx[0]), int(idx[-1]) + 1


def _folds_completed(task_events: list[dict]) -> int:
    n = 0
    for e in task_events:
        if e["from"] == "Release" and e["to"] in ("Setup", "Done"):
            n += 1
    return n


def fold_metrics(logs: dict, fold: int, labels: dict, completed: bool) -> dict:
    """Metrics of one fold (see module docstring of :mod:`drake_fold.report`)."""
    t = logs["t"]
    collab = _fold_mask(logs, fold, Phase.Collaborate)
    window = _fold_window(logs, fold)
    plan = logs["plan"]
    out = {"index": fold, **{k: labels.get(k) for k in ("human_corner", "robot_start_corner",
                                                        "robot_end_corner")},
           "grasp_success": False, "robot_corner_correct": False, "completed": completed, "duration_s": float("nan"),
           "following_error_cm": error_stats_cm([]),
           "following_error_vs_estimate_cm": error_stats_cm([]),
           "fold_accuracy_cm": float("nan"), "max_tension_n": float("nan"),
           "hand_travel_cm": float("nan"), "robot_travel_cm": float("nan"),
           "operator_speed_cm_s": float("nan")}
    if window is not None:
        out["duration_s"] = float(t[window[1] - 1] - t[window[0]])
    if not np.any(collab):
        return out
    held = logs["grasp_held"][collab, 0] >= 0
    out["grasp_success"] = bool(np.mean(held) > 0.9)
    out["robot_corner_correct"] = robot_corner_correct(logs, collab)
    axis = plan[collab, 0:3]
    ee = logs["ee_W"][collab]
    err = along_axis_error(ee, logs["hand_true_W"][collab], axis)
    out["following_error_cm"] = error_stats_cm(err)
    # Travel along the fold axis during Collaborate (the paper: robot 245 of the hand's
    # 250 mm, 340 of 350 mm) and the true hand's mean speed then.
    out["hand_travel_cm"] = travel_along_axis_cm(logs["hand_true_W"][collab], axis)
    out["robot_travel_cm"] = travel_along_axis_cm(ee, axis)
    out["operator_speed_cm_s"] = mean_speed_cm_s(logs["hand_true_W"][collab], t[collab])
    # Against the estimate, as the paper measured it: the tracker's HandRight joint, less its
    # offset from the true pinch point over the fold's first second (a median: one spiky
    # sample at the fold's start would otherwise shift the whole fold).
    out["following_error_vs_estimate_cm"] = error_stats_cm(
        along_axis_error(ee, estimate_rebased(logs, collab), axis))
    tension = np.linalg.norm(logs["attachment_forces"][collab, 0:3], axis=1)
    out["max_tension_n"] = float(np.max(tension))
    out["fold_accuracy_cm"] = fold_accuracy_cm(logs, fold, collab)
    return out


#: The estimate's offset from the true pinch point is taken over this much of Collaborate [s].
ESTIMATE_OFFSET_WINDOW = 1.0


def estimate_rebased(logs: dict, collab: np.ndarray) -> np.ndarray:
    """The hand estimate during Collaborate (N, 3) [m], less its offset from the true pinch
    point: the per-axis median of ``hand_est_W − hand_true_W`` over the first
    :data:`ESTIMATE_OFFSET_WINDOW` of the fold (the joint the Kinect reports is not the point
    that holds the cloth). NaN where the estimate is."""
    t = logs["t"][collab]
    est, true = logs["hand_est_W"][collab], logs["hand_true_W"][collab]
    first = t <= t[0] + ESTIMATE_OFFSET_WINDOW
    d = est[first] - true[first]
    d = d[np.all(np.isfinite(d), axis=1)]
    offset = np.median(d, axis=0) if len(d) else np.full(3, np.nan)
    return est - offset


#: Columns of the operator's own fold corners A, D, B, C in the ``operator`` truth log.
OPERATOR_CORNERS = slice(4, 16)


def robot_corner_correct(logs: dict, collab: np.ndarray) -> bool:
    """Did the task pick the corners the operator meant the robot to take and bring it to?

    At the start of the fold's collaboration, the fold plan's robot start and end corners are
    compared, in the table plane, with the simulated operator's own four fold corners (its
    script's A, D, B, C, ground truth from the cloth as it lies): the start must be nearest to
    B and the end nearest to C. A corner position off by a few centimetres (a fold-2 plan made
    from the fold geometry while the cloth lies a little elsewhere) still names the right
    corner; a plan from a corner the person did not mean names another.
    """
    k = int(np.flatnonzero(collab)[0])
    start, end = logs["plan"][k, 6:9], logs["plan"][k, 9:12]
    meant = logs["operator"][k, OPERATOR_CORNERS].reshape(4, 3)
    if not (np.all(np.isfinite(start)) and np.all(np.isfinite(end))
            and np.all(np.isfinite(meant))):
        return False

    def nearest(p: np.ndarray) -> int:
        return int(np.argmin(np.linalg.norm(meant[:, :2] - p[:2], axis=1)))

    return nearest(start) == 2 and nearest(end) == 3


def fold_accuracy_cm(logs: dict, fold: int, collab: np.ndarray) -> float:
    """Mean table-plane distance [cm] of the two moved corners from their targets, after the
    fold's release has settled (the particles each partner held at the end of Collaborate)."""
    idx = np.flatnonzero(collab)
    last = idx[-1]
    robot_p, human_p = int(logs["grasp_held"][last, 0]), int(logs["grasp_held"][last, 1])
    release = _fold_mask(logs, fold, Phase.Release)
    t_end = logs["t"][np.flatnonzero(release)[-1]] if np.any(release) else logs["t"][last]
    pt = logs["particles_t"]
    k = int(np.searchsorted(pt, t_end + SETTLE_AFTER_RELEASE))
    k = min(k, len(pt) - 1)
    x = logs["particles"][k].reshape(-1, 3)
    plan = logs["plan"][last]
    d = []
    for p_idx, target in ((robot_p, plan[9:12]), (human_p, plan[12:15])):
        if p_idx >= 0 and np.all(np.isfinite(target)):
            d.append(np.linalg.norm(x[p_idx, :2] - target[:2]))
    return float(100 * np.mean(d)) if d else float("nan")


def compute_metrics(result) -> dict:
    """The ``metrics.json`` dictionary of a :class:`~drake_fold.simulation.RunResult`."""
    logs = result.logs
    folds_done = _folds_completed(result.task_events)
    n_folds = result.scenario.task.folds
    folds = [fold_metrics(logs, i, result.fold_labels.get(i, {}), folds_done > i)
             for i in range(n_folds)]
    # Estimation: the tracker's HandRight against the operator's true HandRight joint.
    valid = np.all(np.isfinite(logs["hand_est_W"]), axis=1) & (logs["hand_tracking_lost"][:, 0] < 0.5)
    est_err = np.linalg.norm(logs["hand_est_W"][valid] - logs["hand_joint_true_W"][valid], axis=1)
    raw_ok = np.all(np.isfinite(logs["hand_raw_W"]), axis=1)
    raw_err = np.linalg.norm(logs["hand_raw_W"][raw_ok] - logs["hand_joint_true_W"][raw_ok], axis=1)
    t = logs["t"]
    ee = logs["ee_W"]
    ee_speed = np.linalg.norm(np.diff(ee, axis=0), axis=1) / np.maximum(np.diff(t), 1e-9)
    tension_all = np.linalg.norm(logs["attachment_forces"][:, 0:3], axis=1)
    from drake_fold.provenance import run_provenance

    return {
        "scenario": result.scenario.name,
        "controller": result.preset.name,
        "seed": int(result.scenario.seed),
        "interrupted": bool(getattr(result, "interrupted", False)),
        "provenance": run_provenance(result.scenario, result.preset),
        "completed": bool(folds_done >= n_folds and result.final_phase == int(Phase.Done)),
        "folds": folds,
        "estimation": {"hand_rms_error_cm": error_stats_cm(est_err)["rms"],
                       "kinect_raw_rms_error_cm": error_stats_cm(raw_err)["rms"]},
        "control": {"period_s": float(result.preset.period), "tick_ms": tick_stats_ms(result.tick_s),
                    "tick_samples": int(np.size(result.tick_s))},
        "safety": {"events": result.safety_events,
                   "ee_speed_limit_mps": float(result.preset.safety.ee_speed_limit),
                   "ee_speed_override": result.preset.safety.ee_speed_override or None,
                   "max_joint_velocity_fraction": float(np.max(np.abs(logs["v"])
                                                                 / result.scenario.arm.spec.v_max)),
                   "max_ee_speed_mps": float(np.max(ee_speed)) if ee_speed.size else 0.0,
                   "max_tension_n": float(np.max(tension_all))},
        "sim": {"sim_time_s": float(result.sim_time), "wall_time_s": float(result.wall_time),
                "realtime_factor": float(result.sim_time / max(result.wall_time, 1e-9))},
        "task_events": result.task_events,
    }


def write_report(result, out: Path, *, plots: bool = True) -> dict:
    """Write every output file of a run into the folder ``out``; returns the metrics.

    The files are written into a temporary sibling folder which is then renamed to ``out``
    (:class:`drake_fold.cli_args.OutputFolder`), ``metrics.json`` last: a folder under the final
    name is one complete run, and an older run in ``out`` is replaced as a whole. An
    interrupted run (``result.interrupted``) writes the plots it can make and lists the others
    under ``plots_skipped``.
    """
    from drake_fold.cli_args import OutputFolder

    metrics = compute_metrics(result)
    with OutputFolder(out) as folder:
        tmp = folder.path
        np.savez_compressed(tmp / "log.npz", **result.logs)
        with open(tmp / "events.jsonl", "w") as f:
            for e in result.task_events:
                f.write(json.dumps({"kind": "phase", **e}) + "\n")
            for e in result.safety_events:
                f.write(json.dumps({"kind": "safety", **e}) + "\n")
        if result.replay_html is not None:
            (tmp / "replay.html").write_text(result.replay_html)
        if plots:
            from drake_fold.report_plots import write_plots

            if metrics["interrupted"]:
                try:
                    write_plots(result.logs, metrics, tmp)
                except Exception as e:  # a run stopped early may lack what a plot needs
                    metrics["plots_skipped"] = f"{type(e).__name__}: {e}"
            else:
                write_plots(result.logs, metrics, tmp)
        (tmp / "metrics.json").write_text(json.dumps(_json_safe(metrics), indent=2))
    return metrics


def _json_safe(x):
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, np.floating | np.integer):
        return _json_safe(x.item())
    return x


def summary_table(metrics: dict) -> str:
    """A short human-readable summary of a run."""
    lines = [f"scenario {metrics['scenario']}  controller {metrics['controller']}  "
             f"seed {metrics['seed']}  completed: {metrics['completed']}",
             f"{'fold':>4} {'human':>5} {'robot':>9} {'grasp':>5} {'done':>5} {'time s':>7} "
             f"{'err rms cm':>10} {'err max cm':>10} {'vs est cm':>9} {'accuracy cm':>11} "
             f"{'tension N':>9}"]
    for f in metrics["folds"]:
        fe = f["following_error_cm"]
        lines.append(
            f"{f['index'] + 1:>4} {str(f['human_corner']):>5} "
            f"{str(f['robot_start_corner']) + '→' + str(f['robot_end_corner']):>9} "
            f"{'yes' if f['grasp_success'] else 'no':>5} {'yes' if f['completed'] else 'no':>5} "
            f"{f['duration_s']:7.1f} {fe['rms']:10.2f} {fe['max']:10.2f} "
            f"{f['following_error_vs_estimate_cm']['rms']:9.2f} {f['fold_accuracy_cm']:11.2f} "
            f"{f['max_tension_n']:9.2f}")
    e, c, s, sim = metrics["estimation"], metrics["control"], metrics["safety"], metrics["sim"]
    lines.append(f"hand tracking RMS {e['hand_rms_error_cm']:.2f} cm (raw Kinect "
                 f"{e['kinect_raw_rms_error_cm']:.2f} cm);  controller period p50/p99/max "
                 f"{c['tick_ms']['p50']:.2f}/{c['tick_ms']['p99']:.2f}/{c['tick_ms']['max']:.2f} ms "
                 f"at {1 / c['period_s']:.0f} Hz (one period from each of "
                 f"{c.get('tick_samples', '?')} states of the run; the steady loop: drake-fold bench)")
    lines.append(f"safety events {len(s['events'])};  max joint speed "
                 f"{100 * s['max_joint_velocity_fraction']:.0f}% of limit;  max ee speed "
                 f"{s['max_ee_speed_mps']:.3f} m/s;  max tension {s['max_tension_n']:.2f} N")
    lines.append(f"simulated {sim['sim_time_s']:.1f} s in {sim['wall_time_s']:.1f} s wall "
                 f"({sim['realtime_factor']:.2f}× real time)")
    return "\n".join(lines)
