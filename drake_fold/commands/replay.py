"""``drake-fold replay FILE [--format jsonl|ntu|keraal] [--preset NAME] --out DIR``.

Runs a recorded body stream through the hand tracker (and the hand-state fusion) and writes
``DIR/estimates.csv`` (t, joint, raw_x, raw_y, raw_z, est_x, est_y, est_z [m, camera frame],
result, hand_state, tracking_lost) and ``DIR/raw_vs_filtered.png`` (HandRight per axis).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from drake_fold.body import BodyFrame, JointType
from drake_fold.config.estimation import TRACKER_PRESETS, tracker_preset
from drake_fold.estimation.hand_tracker_core import TRACKED_JOINTS, HandTrackerCore


def load_frames(path: Path, fmt: str) -> list[BodyFrame]:
    """Body frames of a recording in one of the supported formats."""
    if fmt == "jsonl":
        from drake_fold.datasets.recording import read_recording
        return read_recording(path).body_frames
    if fmt == "ntu":
        from drake_fold.datasets.ntu import load_ntu_skeleton
        return load_ntu_skeleton(path)
    if fmt == "keraal":
        from drake_fold.datasets.keraal import load_kinect
        from drake_fold.estimation.keraal_eval import kinect_frames
        return kinect_frames(load_kinect(path))
    raise ValueError(f"unknown format {fmt!r}")


def _guess_format(path: Path) -> str:
    if path.suffix == ".jsonl":
        return "jsonl"
    if path.suffix == ".skeleton":
        return "ntu"
    return "keraal"


def replay(frames: list[BodyFrame], preset: str, out: Path) -> Path:
    """Filter the frames and write estimates.csv and the plot; returns the CSV path."""
    out.mkdir(parents=True, exist_ok=True)
    core = HandTrackerCore(tracker_preset(preset))
    rows = []
    for frame in frames:
        if not core.process(frame):
            continue
        e = core.estimate()
        for j in TRACKED_JOINTS:
            raw, est = core.raw[j], core.filters[j].position()
            rows.append([f"{frame.timestamp:.6f}", j.name, *(f"{v:.6f}" for v in raw),
                         *(f"{v:.6f}" for v in est), core.results[j].name, int(e.hand_state),
                         int(e.tracking_lost)])
    csv_path = out / "estimates.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "joint", "raw_x", "raw_y", "raw_z", "est_x", "est_y", "est_z",
                    "result", "hand_state", "tracking_lost"])
        w.writerows(rows)
    _plot(rows, out / "raw_vs_filtered.png", preset)
    return csv_path


def _plot(rows: list, path: Path, preset: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    hand = [r for r in rows if r[1] == JointType.HandRight.name]
    t = np.array([float(r[0]) for r in hand])
    raw = np.array([[float(v) for v in r[2:5]] for r in hand]).reshape(-1, 3)
    est = np.array([[float(v) for v in r[5:8]] for r in hand]).reshape(-1, 3)
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
    for k, ax in enumerate(axes):
        ax.plot(t, raw[:, k], ".", ms=3, color="0.5", label="raw Kinect")
        ax.plot(t, est[:, k], "-", color="C0", label=f"filtered ({preset})")
        ax.set_ylabel(f"{'xyz'[k]} [m]")
    axes[0].legend(loc="best")
    axes[0].set_title("HandRight, camera frame")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run(args) -> int:
    path = Path(args.file)
    if not path.is_file():
        print(f"replay: no such file {path}", file=sys.stderr)
        return 2
    try:
        frames = load_frames(path, args.format or _guess_format(path))
        csv_path = replay(frames, args.preset, Path(args.out))
    except ValueError as e:
        print(f"replay: {e}", file=sys.stderr)
        return 1
    print(f"wrote {csv_path} and {csv_path.parent / 'raw_vs_filtered.png'} ({len(frames)} frames)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="run a recorded body stream through the tracker")
    p.add_argument("file")
    p.add_argument("--format", choices=("jsonl", "ntu", "keraal"),
                   help="input format (default: from the extension; .txt = keraal)")
    p.add_argument("--preset", default="tuned", choices=TRACKER_PRESETS)
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(handler=run)
