"""Reader for NTU RGB+D ``.skeleton`` files (Kinect v2 bodies as text).

Format (hardware-protocols.md §4): the frame count; then per frame the body count and per body
a line ``bodyID clippedEdges handLeftConfidence handLeftState handRightConfidence
handRightState isRestricted leanX leanY trackingState``, the joint count (25), and per joint
``x y z depthX depthY colorX colorY orientW orientX orientY orientZ trackingState``.
Positions are metres in Kinect camera space. The files carry no timestamps: frames are
assigned ``t = i / rate`` (30 Hz).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame


class SkeletonFormatError(ValueError):
    """The file is not a well-formed NTU .skeleton file (message names the line)."""


def parse_ntu_skeleton(text: str, rate: float = 30.0) -> list[BodyFrame]:
    """Parse the text of an NTU ``.skeleton`` file.

    Args:
        text: file contents.
        rate: frame rate used for the timestamps [Hz].

    Returns:
        One BodyFrame per frame, ``timestamp = i / rate`` [s].

    Raises:
        SkeletonFormatError: truncated file, bad counts or non-numeric values.
    """
    if not rate > 0:
        raise ValueError(f"rate must be > 0, got {rate}")
    lines = [ln.strip() for ln in text.splitlines()]
    pos = 0

    def next_fields(n_min: int, what: str) -> list[str]:
        nonlocal pos
        while pos < len(lines) and not lines[pos]:
            pos += 1
        if pos >= len(lines):
            raise SkeletonFormatError(f"line {pos + 1}: unexpected end of file, expected {what}")
        fields = lines[pos].split()
        pos += 1
        if len(fields) < n_min:
            raise SkeletonFormatError(f"line {pos}: expected {what} ({n_min} values), got "
                                      f"{len(fields)}")
        return fields

    def to_int(s: str, what: str) -> int:
        try:
            return int(s)
        except ValueError:
            raise SkeletonFormatError(f"line {pos}: {what} is not an integer: {s!r}") from None

    n_frames = to_int(next_fields(1, "frame count")[0], "frame count")
    frames: list[BodyFrame] = []
    for i in range(n_frames):
        n_bodies = to_int(next_fields(1, "body count")[0], "body count")
        if not 0 <= n_bodies <= 6:
            raise SkeletonFormatError(f"line {pos}: body count {n_bodies} outside 0..6")
        bodies = []
        for _ in range(n_bodies):
            info = next_fields(10, "body info")
            n_joints = to_int(next_fields(1, "joint count")[0], "joint count")
            if n_joints != NUM_JOINTS:
                raise SkeletonFormatError(f"line {pos}: joint count {n_joints}, expected 25")
            positions = np.zeros((NUM_JOINTS, 3))
            tracking = np.zeros(NUM_JOINTS, dtype=int)
            for j in range(NUM_JOINTS):
                f = next_fields(12, "joint values")
                try:
                    positions[j] = [float(f[0]), float(f[1]), float(f[2])]
                    tracking[j] = int(f[11])
                except ValueError:
                    raise SkeletonFormatError(f"line {pos}: non-numeric joint values") from None
            bodies.append(Body(
                body_id=to_int(info[0], "bodyID"), positions=positions, tracking=tracking,
                hand_left_confidence=to_int(info[2], "handLeftConfidence"),
                hand_left=to_int(info[3], "handLeftState"),
                hand_right_confidence=to_int(info[4], "handRightConfidence"),
                hand_right=to_int(info[5], "handRightState")))
        frames.append(BodyFrame(timestamp=i / rate, bodies=bodies))
    return frames


def load_ntu_skeleton(path: str | Path, rate: float = 30.0) -> list[BodyFrame]:
    """Read an NTU RGB+D ``.skeleton`` file (see :func:`parse_ntu_skeleton`)."""
    return parse_ntu_skeleton(Path(path).read_text(), rate)


def format_ntu_skeleton(frames: list[BodyFrame]) -> str:
    """Write frames in the NTU ``.skeleton`` text format (pixel and orientation fields are 0)."""
    out = [str(len(frames))]
    for frame in frames:
        out.append(str(len(frame.bodies)))
        for b in frame.bodies:
            out.append(f"{b.body_id} 0 {int(b.hand_left_confidence)} {int(b.hand_left)} "
                       f"{int(b.hand_right_confidence)} {int(b.hand_right)} 0 0 0 2")
            out.append(str(NUM_JOINTS))
            for j in range(NUM_JOINTS):
                x, y, z = b.positions[j]
                out.append(f"{x:.7g} {y:.7g} {z:.7g} 0 0 0 0 0 0 0 0 {int(b.tracking[j])}")
    return "\n".join(out) + "\n"
