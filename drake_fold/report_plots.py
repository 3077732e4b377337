"""The run's plots: paths (the paper's Fig. 9), following error (Fig. 10), forces, phases."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drake_fold.analysis.metrics import along_axis_error, segments  # noqa: E402
from drake_fold.decision.phases import Phase  # noqa: E402


def _shade_collaborate(ax, logs: dict) -> None:
    t = logs["t"]
    for a, b in segments(np.round(logs["phase"][:, 0]) == int(Phase.Collaborate)):
        ax.axvspan(t[a], t[b - 1], color="0.9", zorder=0)


def write_plots(logs: dict, metrics: dict, out: Path) -> list[Path]:
    """Write paths.png, error.png, forces.png and phases.png into ``out``."""
    t = logs["t"]
    files = []

    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for k, ax in enumerate(axes):
        _shade_collaborate(ax, logs)
        ax.plot(t, logs["hand_raw_W"][:, k], ".", ms=2, color="tab:gray", label="hand, raw Kinect")
        ax.plot(t, logs["hand_est_W"][:, k], color="tab:orange", label="hand, Kalman")
        ax.plot(t, logs["hand_true_W"][:, k], "--", color="tab:green", lw=1, label="hand, true pinch")
        ax.plot(t, logs["ee_W"][:, k], color="tab:blue", label="robot corner")
        ax.set_ylabel(f"{'xyz'[k]} [m]")
    axes[0].legend(loc="upper right", fontsize=8, ncol=4)
    axes[0].set_title("Paths of the hand and the robot (grey: collaborating)")
    axes[-1].set_xlabel("time [s]")
    files.append(_save(fig, out / "paths.png"))

    fig, ax = plt.subplots(figsize=(10, 4))
    collab = np.round(logs["phase"][:, 0]) == int(Phase.Collaborate)
    err = np.full(len(t), np.nan)
    if np.any(collab):
        err[collab] = along_axis_error(logs["ee_W"][collab], logs["hand_true_W"][collab],
                                       logs["plan"][collab, 0:3])
    ax.plot(t, 100 * err, color="tab:red")
    for f in metrics["folds"]:
        ax.axhline(f["following_error_cm"]["rms"] or 0, ls=":", lw=1, color="0.5")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("error along the fold axis [cm]")
    ax.set_title("Following error: robot corner vs the operator's hand (collaboration only)")
    ax.grid(alpha=0.3)
    files.append(_save(fig, out / "error.png"))

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    _shade_collaborate(axes[0], logs)
    for k, c in enumerate("xyz"):
        axes[0].plot(t, logs["force_W"][:, k], label=f"f{c} (filtered, W)")
    axes[0].set_ylabel("force on gripper [N]")
    axes[0].legend(fontsize=8)
    _shade_collaborate(axes[1], logs)
    axes[1].plot(t, np.linalg.norm(logs["attachment_forces"][:, 0:3], axis=1), color="tab:purple",
                 label="cloth tension at the robot's grasp (truth)")
    axes[1].set_ylabel("tension [N]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(fontsize=8)
    files.append(_save(fig, out / "forces.png"))

    fig, ax = plt.subplots(figsize=(10, 3.5))
    ax.step(t, logs["phase"][:, 0], where="post", color="k")
    ax.set_yticks([p.value for p in Phase], [p.name for p in Phase], fontsize=8)
    ax.plot(t, logs["safety_status"][:, 0] * 0 + np.where(logs["safety_status"][:, 0] > 0, 8.5, np.nan),
            "|", color="tab:red", label="safety hold/abort")
    ax.set_xlabel("time [s]")
    ax.set_title("Task phases")
    ax.grid(alpha=0.3)
    files.append(_save(fig, out / "phases.png"))
    return files


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
