"""Kinect v2 bodies: BodyFrame ↔ LCM message, and recorded-session readers (pure functions).

Recordings the playback driver understands:

* NTU RGB+D ``.skeleton`` text (hardware-protocols.md §4): frame count; per frame a body
  count; per body an info line, ``25``, and 25 joint lines (x y z in metres, camera space,
  ..., trackingState last). No timestamps: frames are 30 Hz.
* KERAAL Kinect ``.txt`` rows (25 joints × 7 values, ≈30 Hz, no tracking state): via
  :mod:`drake_fold.datasets.keraal`.
* drake_fold session recordings ``.jsonl`` (:mod:`drake_fold.datasets.recording`): their
  ``body_frame`` lines with their own timestamps.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from drake_fold.drivers.lcmtypes import lcmt_df_kinect_bodies
from drake_fold.kinect_bodies import MAX_BODIES, NUM_JOINTS, Body, BodyFrame, TrackingState

#: Kinect v2 body frame rate [Hz].
KINECT_RATE = 30.0


class KinectFormatError(ValueError):
    """A body message or a recording is malformed."""


def body_frame_to_lcm(frame: BodyFrame, utime: int | None = None) -> lcmt_df_kinect_bodies:
    """LCM message of a BodyFrame (``utime`` defaults to the host wall clock [µs])."""
    if len(frame.bodies) > MAX_BODIES:
        raise KinectFormatError(f"{len(frame.bodies)} bodies exceed the Kinect's {MAX_BODIES}")
    msg = lcmt_df_kinect_bodies()
    msg.utime = int(time.time() * 1e6) if utime is None else int(utime)
    msg.timestamp = float(frame.timestamp)
    msg.num_bodies = len(frame.bodies)
    msg.body_id = [int(b.body_id) for b in frame.bodies]
    msg.position = [b.positions.tolist() for b in frame.bodies]
    msg.tracking = [[int(t) for t in b.tracking] for b in frame.bodies]
    msg.hand_left = [int(b.hand_left) for b in frame.bodies]
    msg.hand_right = [int(b.hand_right) for b in frame.bodies]
    msg.hand_left_confidence = [int(b.hand_left_confidence) for b in frame.bodies]
    msg.hand_right_confidence = [int(b.hand_right_confidence) for b in frame.bodies]
    return msg


def lcm_to_body_frame(msg: lcmt_df_kinect_bodies) -> BodyFrame:
    """BodyFrame of an LCM message; non-finite joints are marked NotTracked.

    Raises:
        KinectFormatError: body count or enum values out of range.
    """
    if not 0 <= msg.num_bodies <= MAX_BODIES:
        raise KinectFormatError(f"num_bodies {msg.num_bodies} outside 0..{MAX_BODIES}")
    bodies = []
    for i in range(msg.num_bodies):
        p = np.array(msg.position[i], dtype=float).reshape(NUM_JOINTS, 3)
        tr = np.array(msg.tracking[i], dtype=int).reshape(NUM_JOINTS)
        if np.any((tr < 0) | (tr > 2)):
            raise KinectFormatError(f"body {i}: tracking state outside 0..2")
        bad = ~np.all(np.isfinite(p), axis=1)
        tr[bad] = TrackingState.NotTracked
        p[bad] = 0.0
        for name, v in (("hand_left", msg.hand_left[i]), ("hand_right", msg.hand_right[i])):
            if not 0 <= v <= 4:
                raise KinectFormatError(f"body {i}: {name} {v} outside 0..4")
        bodies.append(Body(body_id=int(msg.body_id[i]), positions=p, tracking=tr,
                           hand_left=int(msg.hand_left[i]), hand_right=int(msg.hand_right[i]),
                           hand_left_confidence=int(msg.hand_left_confidence[i]),
                           hand_right_confidence=int(msg.hand_right_confidence[i])))
    return BodyFrame(timestamp=float(msg.timestamp), bodies=bodies)


def parse_ntu_skeleton(text: str, rate: float = KINECT_RATE) -> list[BodyFrame]:
    """BodyFrames of an NTU RGB+D ``.skeleton`` file's text (timestamps k / rate [s]).

    Raises:
        KinectFormatError: naming the line where the text stops matching the format.
    """
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    pos = 0

    def take(what: str) -> list[str]:
        nonlocal pos
        if pos >= len(lines):
            raise KinectFormatError(f"line {pos + 1}: file ends where {what} was expected")
        pos += 1
        return lines[pos - 1].split()

    def as_int(tokens: list[str], what: str) -> int:
        if len(tokens) != 1:
            raise KinectFormatError(f"line {pos}: expected {what}, got {' '.join(tokens)!r}")
        try:
            return int(tokens[0])
        except ValueError:
            raise KinectFormatError(f"line {pos}: {what} is not an integer") from None

    frames = []
    n_frames = as_int(take("the frame count"), "the frame count")
    for k in range(n_frames):
        n_bodies = as_int(take(f"frame {k}'s body count"), "a body count")
        if not 0 <= n_bodies <= MAX_BODIES:
            raise KinectFormatError(f"line {pos}: {n_bodies} bodies outside 0..{MAX_BODIES}")
        bodies = []
        for _ in range(n_bodies):
            info = take("a body info line")
            if len(info) != 10:
                raise KinectFormatError(f"line {pos}: body info needs 10 fields, got {len(info)}")
            try:
                body_id = int(info[0])
                hl_conf, hl, hr_conf, hr = (int(x) for x in info[2:6])
            except ValueError:
                raise KinectFormatError(f"line {pos}: body info is not numeric") from None
            if as_int(take("the joint count"), "the joint count") != NUM_JOINTS:
                raise KinectFormatError(f"line {pos}: joint count must be {NUM_JOINTS}")
            p = np.zeros((NUM_JOINTS, 3))
            tr = np.zeros(NUM_JOINTS, dtype=int)
            for j in range(NUM_JOINTS):
                fields = take(f"joint {j}")
                if len(fields) != 12:
                    raise KinectFormatError(f"line {pos}: joint line needs 12 fields")
                try:
                    p[j] = [float(x) for x in fields[:3]]
                    tr[j] = int(fields[11])
                except ValueError:
                    raise KinectFormatError(f"line {pos}: joint line is not numeric") from None
                if not np.all(np.isfinite(p[j])) or not 0 <= tr[j] <= 2:
                    raise KinectFormatError(f"line {pos}: bad joint position or state")
            bodies.append(Body(body_id, p, tr, hl, hr, min(hl_conf, 1), min(hr_conf, 1)))
        frames.append(BodyFrame(timestamp=k / rate, bodies=bodies))
    return frames


def keraal_frames(path: str | Path, rate: float = KINECT_RATE) -> list[BodyFrame]:
    """BodyFrames of a KERAAL Kinect file: one body, all joints Tracked, k / rate [s]."""
    from drake_fold.datasets.keraal import load_kinect

    positions = load_kinect(path)
    tracked = np.full(NUM_JOINTS, int(TrackingState.Tracked))
    return [BodyFrame(k / rate, [Body(1, p, tracked.copy())]) for k, p in enumerate(positions)]


def load_recording(path: str | Path) -> list[BodyFrame]:
    """BodyFrames of a recorded session (``.skeleton`` NTU, KERAAL ``.txt``, or ``.jsonl``)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"recording not found: {p}")
    if p.suffix == ".jsonl":
        from drake_fold.datasets.recording import read_recording

        return read_recording(p).body_frames
    if p.suffix == ".skeleton":
        return parse_ntu_skeleton(p.read_text())
    if p.suffix == ".txt":
        return keraal_frames(p)
    raise KinectFormatError(f"{p}: unknown recording format (.skeleton, KERAAL .txt, .jsonl)")


def playback_schedule(frames: Iterable[BodyFrame], rate_scale: float = 1.0) -> list[float]:
    """Wall-clock offsets [s] from the first frame at which each frame is due."""
    if not rate_scale > 0:
        raise KinectFormatError("rate_scale must be > 0")
    ts = [f.timestamp for f in frames]
    if not ts:
        return []
    if any(b < a for a, b in zip(ts, ts[1:], strict=False)):
        raise KinectFormatError("recording timestamps go backwards")
    return [(t - ts[0]) / rate_scale for t in ts]
