"""Controller comparison from per-run ``metrics.json`` dictionaries (pure functions).

A comparison that cannot flatter: every figure is over the folds it names. Per preset the RMS
following errors are over the folds that preset completed; the ratios between presets are over
the *paired* folds only (same seed, same fold index, completed by both), and every fold a
preset did not complete is listed, never averaged away.
"""

from __future__ import annotations

import math

import numpy as np

#: The per-fold error figures compared (keys of a fold in metrics.json).
ERROR_KEYS = ("following_error_cm", "following_error_vs_estimate_cm")
#: A preset is usable at an operator speed when it completes every fold with at most this
#: RMS following error against the true hand [cm].
USABLE_RMS_CM = 1.0


def _rms(fold: dict, key: str) -> float:
    v = fold.get(key)
    v = v.get("rms") if isinstance(v, dict) else v
    return float(v) if v is not None and math.isfinite(float(v)) else float("nan")


def rms_over(values: list[float]) -> float:
    """Root mean square [cm] of per-fold RMS errors [cm] (NaN when empty)."""
    v = np.asarray([x for x in values if math.isfinite(x)], float)
    return float(np.sqrt(np.mean(v ** 2))) if v.size else float("nan")


def fold_records(runs: dict[int, dict]) -> dict[tuple[int, int], dict]:
    """``(seed, fold index) → fold`` of one preset's runs (``seed → metrics``)."""
    return {(seed, int(f["index"])): f for seed, m in runs.items() for f in m["folds"]}


def preset_summary(runs: dict[int, dict]) -> dict:
    """One preset over its runs (``seed → metrics``): counts, RMS errors over its completed
    folds, the folds it did not complete, and the safety and accuracy figures."""
    folds = fold_records(runs)
    done = [f for f in folds.values() if f.get("completed")]
    out = {"runs": len(runs), "folds_total": len(folds), "folds_completed": len(done),
           "completed_fraction": float(np.mean([bool(m["completed"]) for m in runs.values()]))
           if runs else float("nan"),
           "failed_folds": [{"seed": s, "fold": i} for (s, i), f in sorted(folds.items())
                            if not f.get("completed")]}
    for key in ERROR_KEYS:
        out[key] = {"rms": rms_over([_rms(f, key) for f in done]), "folds": len(done)}
    acc = [float(f["fold_accuracy_cm"]) for f in done
           if f.get("fold_accuracy_cm") is not None and math.isfinite(f["fold_accuracy_cm"])]
    out["fold_accuracy_cm_mean"] = float(np.mean(acc)) if acc else float("nan")
    speeds = [float(f["operator_speed_cm_s"]) for f in done
              if f.get("operator_speed_cm_s") is not None
              and math.isfinite(f["operator_speed_cm_s"])]
    out["operator_speed_cm_s_mean"] = float(np.mean(speeds)) if speeds else float("nan")
    by_fold: dict[int, list[float]] = {}
    for (_, i), f in sorted(folds.items()):
        r, h = f.get("robot_travel_cm"), f.get("hand_travel_cm")
        if (f.get("completed") and r is not None and h is not None and math.isfinite(r)
                and math.isfinite(h) and h > 0):
            by_fold.setdefault(int(i), []).append(r / h)
    ratios = [x for v in by_fold.values() for x in v]
    out["robot_to_hand_travel_min"] = float(min(ratios)) if ratios else float("nan")
    # fold number (1-based) -> mean over the seeds of robot / hand travel along the fold axis
    out["robot_to_hand_travel_mean_by_fold"] = {str(i + 1): float(np.mean(v))
                                                for i, v in sorted(by_fold.items())}
    safety = [m.get("safety", {}) for m in runs.values()]
    out["safety_events_total"] = int(sum(len(s.get("events", [])) for s in safety))
    out["max_ee_speed_mps"] = float(max((s.get("max_ee_speed_mps", 0.0) for s in safety),
                                        default=float("nan")))
    out["max_tension_n_mean"] = float(np.mean([s.get("max_tension_n", float("nan"))
                                               for s in safety])) if safety else float("nan")
    return out


def paired(runs_a: dict[int, dict], runs_b: dict[int, dict]) -> dict:
    """Baseline ``a`` against ``b`` over the folds both completed (same seed and fold index).

    Returns ``folds`` (the paired ``[seed, fold]`` list), per metric the RMS of each preset over
    them and the ratio ``a / b`` (> 1: ``b`` follows more closely), and the folds only one of
    them completed.
    """
    fa, fb = fold_records(runs_a), fold_records(runs_b)
    keys = sorted(k for k in fa.keys() & fb.keys()
                  if fa[k].get("completed") and fb[k].get("completed"))
    out = {"folds": [list(k) for k in keys],
           "only_baseline_completed": [list(k) for k in sorted(fa.keys() & fb.keys())
                                       if fa[k].get("completed") and not fb[k].get("completed")],
           "only_other_completed": [list(k) for k in sorted(fa.keys() & fb.keys())
                                    if fb[k].get("completed") and not fa[k].get("completed")]}
    for key in ERROR_KEYS:
        a = rms_over([_rms(fa[k], key) for k in keys])
        b = rms_over([_rms(fb[k], key) for k in keys])
        out[key] = {"baseline_rms": a, "other_rms": b,
                    "ratio": a / b if b > 0 and math.isfinite(a) else float("nan")}
    return out


def usable(summary: dict) -> bool:
    """Every fold completed and RMS ≤ :data:`USABLE_RMS_CM` against the true hand."""
    return (summary["folds_total"] > 0 and summary["folds_completed"] == summary["folds_total"]
            and summary["following_error_cm"]["rms"] <= USABLE_RMS_CM)


def usable_speed(sweep: list[dict], name: str) -> float | None:
    """The fastest swept operator speed [m/s] at which preset ``name`` is :func:`usable`."""
    ok = [row["operator_speed_m_s"] for row in sweep if usable(row["presets"][name])]
    return max(ok) if ok else None


def plot_speed_sweep(sweep: list[dict], names: list[str], path) -> None:
    """``speed_sweep.png``: RMS following error (true hand, and against the estimate) against
    the operator's carry speed per preset; filled markers where every fold completed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    speeds = [row["operator_speed_m_s"] for row in sweep]
    for ax, key, title in zip(axes, ERROR_KEYS, ("vs the true hand", "vs the Kalman estimate"),
                              strict=True):
        for n in names:
            rms = [row["presets"][n][key]["rms"] for row in sweep]
            line, = ax.plot(speeds, rms, "-", label=n)
            for v, r, row in zip(speeds, rms, sweep, strict=True):
                s = row["presets"][n]
                full = s["folds_completed"] == s["folds_total"] and s["folds_total"] > 0
                ax.plot([v], [r if math.isfinite(r) else 0.0], "o" if math.isfinite(r) else "x",
                        color=line.get_color(), markerfacecolor=line.get_color() if full
                        else "white")
                ax.annotate(f"{s['folds_completed']}/{s['folds_total']}", (v, r if
                            math.isfinite(r) else 0.0), textcoords="offset points",
                            xytext=(4, 4), fontsize=7, color=line.get_color())
        ax.axhline(USABLE_RMS_CM, color="grey", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_xticks(speeds, [f"{v:g}" for v in speeds])
        ax.xaxis.set_minor_formatter(plt.NullFormatter())
        ax.set_xlabel("operator carry speed [m/s]")
        ax.set_ylabel("following error RMS [cm]")
        ax.set_title(f"following error {title}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(title="preset (filled: all folds completed; n/N folds)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
