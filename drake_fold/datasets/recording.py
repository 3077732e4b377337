"""drake_fold session recordings: body frames + F/T samples + optional image paths, as JSONL.

One JSON object per line, each with a ``"type"`` (full description in docs/estimation.md):

* ``{"type": "header", "format": "drake_fold.recording", "version": 1, ...}`` — first line;
  free extra keys (e.g. ``"X_WC": 4×4 list``, ``"notes"``).
* ``{"type": "body_frame", "t": s, "bodies": [{"id": int, "positions": 25×[x, y, z] m,
  "tracking": 25 ints, "hand_left": int, "hand_right": int, "hand_left_confidence": int,
  "hand_right_confidence": int}, ...]}`` — Kinect camera frame C.
* ``{"type": "ft", "t": s, "wrench": [fx, fy, fz, tx, ty, tz] N, N·m (sensor frame),
  "q": 7 rad (optional)}``.
* ``{"type": "image", "t": s, "color": "relative/path.png", "depth": "relative/path.npy"}``
  — paths relative to the recording file; ``depth`` optional.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import IO

import numpy as np

from drake_fold.kinect_bodies import Body, BodyFrame

FORMAT_NAME = "drake_fold.recording"
FORMAT_VERSION = 1


class RecordingFormatError(ValueError):
    """A malformed recording line (the message names the line number)."""


@dataclasses.dataclass
class FtSample:
    """One F/T sample: time [s], wrench (6) [N, N·m] sensor frame, joints q (7) [rad] or None."""

    t: float
    wrench: np.ndarray
    q: np.ndarray | None = None


@dataclasses.dataclass
class ImageRecord:
    """Paths (absolute after reading) of a colour image and an optional depth .npy at time t."""

    t: float
    color: Path
    depth: Path | None = None


@dataclasses.dataclass
class Recording:
    """A session: header dict, body frames, F/T samples and image records (time-ordered)."""

    header: dict
    body_frames: list[BodyFrame]
    ft_samples: list[FtSample]
    images: list[ImageRecord]


def _body_to_json(b: Body) -> dict:
    return {"id": int(b.body_id), "positions": np.round(b.positions, 6).tolist(),
            "tracking": [int(v) for v in b.tracking], "hand_left": int(b.hand_left),
            "hand_right": int(b.hand_right), "hand_left_confidence": int(b.hand_left_confidence),
            "hand_right_confidence": int(b.hand_right_confidence)}


class RecordingWriter:
    """Append-only writer of a JSONL recording (use as a context manager).

    Args:
        path: output file (created or truncated).
        header: extra header keys (JSON-serialisable).
    """

    def __init__(self, path: str | Path, header: dict | None = None) -> None:
        self.path = Path(path)
        self._f: IO[str] = self.path.open("w")
        self._write({"type": "header", "format": FORMAT_NAME, "version": FORMAT_VERSION,
                     **(header or {})})

    def _write(self, obj: dict) -> None:
        self._f.write(json.dumps(obj, separators=(",", ":")) + "\n")

    def body_frame(self, frame: BodyFrame) -> None:
        """Append one body frame."""
        self._write({"type": "body_frame", "t": float(frame.timestamp),
                     "bodies": [_body_to_json(b) for b in frame.bodies]})

    def ft(self, t: float, wrench: np.ndarray, q: np.ndarray | None = None) -> None:
        """Append one F/T sample (wrench [N, N·m] sensor frame; q [rad] optional)."""
        obj = {"type": "ft", "t": float(t), "wrench": [float(v) for v in np.ravel(wrench)]}
        if q is not None:
            obj["q"] = [float(v) for v in np.ravel(q)]
        self._write(obj)

    def image(self, t: float, color: str, depth: str | None = None) -> None:
        """Append an image record (paths relative to the recording file)."""
        obj = {"type": "image", "t": float(t), "color": str(color)}
        if depth is not None:
            obj["depth"] = str(depth)
        self._write(obj)

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _parse_body(d: dict, line: int) -> Body:
    try:
        return Body(body_id=int(d["id"]), positions=np.array(d["positions"], float),
                    tracking=np.array(d["tracking"], int),
                    hand_left=int(d.get("hand_left", 0)), hand_right=int(d.get("hand_right", 0)),
                    hand_left_confidence=int(d.get("hand_left_confidence", 0)),
                    hand_right_confidence=int(d.get("hand_right_confidence", 0)))
    except (KeyError, ValueError, TypeError) as e:
        raise RecordingFormatError(f"line {line}: bad body: {e}") from None


def read_recording(path: str | Path) -> Recording:
    """Read a JSONL recording written by :class:`RecordingWriter` (or by hand).

    Raises:
        RecordingFormatError: not JSON, missing header, unknown type or bad fields.
    """
    path = Path(path)
    header: dict | None = None
    frames, fts, images = [], [], []
    with path.open() as f:
        for n, text in enumerate(f, start=1):
            if not text.strip():
                continue
            try:
                obj = json.loads(text)
            except json.JSONDecodeError as e:
                raise RecordingFormatError(f"line {n}: not JSON: {e}") from None
            kind = obj.get("type") if isinstance(obj, dict) else None
            if header is None:
                if kind != "header" or obj.get("format") != FORMAT_NAME:
                    raise RecordingFormatError(f"line {n}: expected a {FORMAT_NAME} header")
                header = obj
                continue
            try:
                if kind == "body_frame":
                    frames.append(BodyFrame(float(obj["t"]), [_parse_body(b, n)
                                                              for b in obj["bodies"]]))
                elif kind == "ft":
                    w = np.array(obj["wrench"], float).reshape(6)
                    q = np.array(obj["q"], float).reshape(7) if "q" in obj else None
                    fts.append(FtSample(float(obj["t"]), w, q))
                elif kind == "image":
                    depth = path.parent / obj["depth"] if obj.get("depth") else None
                    images.append(ImageRecord(float(obj["t"]), path.parent / obj["color"], depth))
                else:
                    raise RecordingFormatError(f"line {n}: unknown type {kind!r}")
            except (KeyError, ValueError, TypeError) as e:
                raise RecordingFormatError(f"line {n}: bad {kind} record: {e}") from None
    if header is None:
        raise RecordingFormatError(f"{path}: empty recording (no header)")
    return Recording(header, frames, fts, images)
