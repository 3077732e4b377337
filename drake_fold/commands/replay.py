"""``drake-fold replay FILE [--format jsonl|ntu|keraal] [--preset NAME] --out DIR``.

Runs a recorded body stream through the hand tracker (and the hand-state fusion) and writes
``DIR/estimates.csv`` (t, joint, raw_x, raw_y, raw_z, est_x, est_y, est_z [m, camera frame],
result, hand_state, tracking_lost) and ``DIR/raw_vs_filtered.png`` (HandRight per axis).

A JSONL recording cut short (a truncated or garbled line) keeps the frames before that line,
with a warning. Frames whose timestamp does not advance are not used (the tracker takes frames
in time order) and are counted in a warning; the summary line gives the frames used. A stream
without a frame, or whose tracked joints are never finite, is refused (exit 2, nothing written).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from drake_fold.cli_args import CliError, OutputFolder, check_out_dir, input_file
from drake_fold.config.estimation import TRACKER_PRESETS, tracker_preset
from drake_fold.kinect_bodies import BodyFrame, JointType


def _warn(msg: str) -> None:
    print(f"drake-fold: warning: replay: {msg}", file=sys.stderr)


def _read_jsonl_prefix(path: Path) -> list[BodyFrame]:
    """A JSONL recording's frames; one cut short keeps the frames before its bad line."""
    import re
    import tempfile

    from drake_fold.datasets.recording import RecordingFormatError, read_recording

    try:
        return read_recording(path).body_frames
    except RecordingFormatError as e:
        m = re.match(r"line (\d+):", str(e))
        if m is None or int(m.group(1)) <= 1:
            raise
        bad = int(m.group(1))
        lines = path.read_text().splitlines(keepends=True)[:bad - 1]
        with tempfile.NamedTemporaryFile("w", suffix=".jsonl", delete=False) as f:
            f.writelines(lines)
        try:
            frames = read_recording(f.name).body_frames
        finally:
            Path(f.name).unlink()
        _warn(f"{path}: {e}; kept the {len(frames)} frames before line {bad}")
        return frames


def load_frames(path: Path, fmt: str) -> list[BodyFrame]:
    """Body frames of a recording in one of the supported formats."""
    if fmt == "jsonl":
        return _read_jsonl_prefix(path)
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


def check_stream(frames: list[BodyFrame], path: Path) -> None:
    """Refuse a stream with no frame or no finite tracked joint; warn on time going backwards.

    Raises:
        CliError: nothing to replay.
    """
    # (imported here: filterpy takes a second to import, and `replay --help` needs none of it)
    from drake_fold.estimation.hand_tracker_core import TRACKED_JOINTS

    if not frames:
        raise CliError(f"{path}: no body frames")
    finite = any(np.all(np.isfinite(b.positions[int(j)])) for f in frames for b in f.bodies
                 for j in TRACKED_JOINTS)
    if not finite:
        raise CliError(f"{path}: {len(frames)} frames, no finite position of a tracked joint "
                       "(empty or all-NaN stream)")
    t = np.array([f.timestamp for f in frames], float)
    back = int(np.sum(np.diff(t) <= 0.0)) if t.size > 1 else 0
    if back:
        k = int(np.argmax(np.diff(t) <= 0.0)) + 1
        _warn(f"{path}: timestamps do not advance at {back} of {len(frames)} frames (first at "
              f"frame {k}: {t[k - 1]:.6f} -> {t[k]:.6f} s); those frames are not used")


def replay(frames: list[BodyFrame], preset: str, out: Path) -> tuple[Path, int]:
    """Filter the frames and write estimates.csv and the plot.

    Returns:
        (the CSV path, the number of frames the tracker used).
    """
    from drake_fold.estimation.hand_tracker_core import TRACKED_JOINTS, HandTrackerCore

    out.mkdir(parents=True, exist_ok=True)
    core = HandTrackerCore(tracker_preset(preset))
    rows = []
    used = 0
    for frame in frames:
        if not core.process(frame):
            continue
        used += 1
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
    return csv_path, used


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
    path = input_file(args.file, "recording")
    out = check_out_dir(args.out, force=True)
    frames = load_frames(path, args.format or _guess_format(path))
    check_stream(frames, path)
    with OutputFolder(out) as folder:
        _, used = replay(frames, args.preset, folder.path)
    print(f"wrote {out / 'estimates.csv'} and {out / 'raw_vs_filtered.png'} "
          f"({used} of {len(frames)} frames used)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="run a recorded body stream through the tracker")
    p.add_argument("file")
    p.add_argument("--format", choices=("jsonl", "ntu", "keraal"),
                   help="input format (default: from the extension; .txt = keraal)")
    p.add_argument("--preset", default="tuned", choices=TRACKER_PRESETS)
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(handler=run)
