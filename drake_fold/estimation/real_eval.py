"""Score hand-tracker presets on real Kinect recordings (the ``eval-tracker`` benchmark).

A recording is a HandRight track from a real Kinect v2. Where a motion-capture truth exists
(Keraal: Vicon right-hand target, registered by :func:`~.keraal_eval.register_trial` on the raw
track), errors are against it; otherwise against a zero-phase Gaussian-smoothed copy of the raw
track (σ = ``SMOOTH_SIGMA`` frames; NaN frames left out). Per preset:

* ``rms``, ``median``, ``worst``: distance to the reference over the scored frames [m];
* ``jitter``: RMS second difference of the estimate over that of the raw track [-];
* ``lag``: delay of the estimate behind the raw track [frames] (least squares over shifts in
  0.1-frame steps, :func:`~.keraal_eval.estimate_lag`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d

from drake_fold.config.estimation import TrackerConfig
from drake_fold.datasets.keraal import load_kinect, load_vicon
from drake_fold.estimation.hand_tracker_core import filter_positions
from drake_fold.estimation.keraal_eval import estimate_lag, kinect_frames, register_trial
from drake_fold.kinect_bodies import BodyFrame, JointType

SMOOTH_SIGMA = 2.0
MIN_FRAMES = 10


class UnscorableRecordingError(ValueError):
    """A recording that cannot be scored (the message names the file and the problem)."""


@dataclasses.dataclass
class RealRecording:
    """A real body stream and how to score it.

    Attributes:
        name: label (file name).
        frames: the body frames.
        reference: "vicon" or "smoothed".
        score_index: frame indices scored.
        reference_C: (n, 3) reference positions in the camera frame at those frames [m] (for
            Vicon: mapped back through the registration).
    """

    name: str
    frames: list[BodyFrame]
    reference: str
    score_index: np.ndarray
    reference_C: np.ndarray


def hand_track(frames: list[BodyFrame]) -> np.ndarray:
    """(N, 3) raw HandRight of the first body per frame [m]; NaN where there is none."""
    out = np.full((len(frames), 3), np.nan)
    for i, f in enumerate(frames):
        if f.bodies:
            out[i] = f.bodies[0].positions[int(JointType.HandRight)]
    return out


def check_frames(name: str, frames: list[BodyFrame]) -> np.ndarray:
    """The raw HandRight track after the bad-input checks.

    Raises:
        UnscorableRecordingError: fewer than MIN_FRAMES frames, timestamps going backwards, no body or
            no finite right hand in any frame.
    """
    if len(frames) < MIN_FRAMES:
        raise UnscorableRecordingError(f"{name}: {len(frames)} frames (need at least {MIN_FRAMES})")
    t = np.array([f.timestamp for f in frames], float)
    back = np.flatnonzero(np.diff(t) <= 0.0)
    if back.size:
        raise UnscorableRecordingError(f"{name}: timestamps go backwards or repeat at frame "
                               f"{int(back[0]) + 1} ({t[back[0]]:.4f} → {t[back[0] + 1]:.4f} s)")
    raw = hand_track(frames)
    if not any(f.bodies for f in frames):
        raise UnscorableRecordingError(f"{name}: no body in any frame (no right hand)")
    ok = np.all(np.isfinite(raw), axis=1)
    if ok.sum() < MIN_FRAMES:
        raise UnscorableRecordingError(f"{name}: right hand finite in {int(ok.sum())} frames "
                               f"(need at least {MIN_FRAMES}; all-NaN joints?)")
    return raw


def smoothed_reference(raw: np.ndarray, sigma: float = SMOOTH_SIGMA
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the finite frames, zero-phase Gaussian smoothing of them (n, 3) [m])."""
    ok = np.flatnonzero(np.all(np.isfinite(raw), axis=1))
    return ok, gaussian_filter1d(raw[ok], sigma, axis=0, mode="nearest")


def keraal_recording(kinect_path: Path, vicon_path: Path) -> RealRecording:
    """A Keraal Kinect file scored against its Vicon file."""
    K, V = load_kinect(kinect_path), load_vicon(vicon_path)
    frames = kinect_frames(K)
    check_frames(Path(kinect_path).name, frames)
    reg = register_trial(K, V)
    ref_C = (reg.vicon_at_kinect - reg.t) @ reg.R  # back to the camera frame
    return RealRecording(Path(kinect_path).name, frames, "vicon", reg.kinect_index, ref_C)


def unreferenced_recording(name: str, frames: list[BodyFrame]) -> RealRecording:
    """A recording without truth, scored against its smoothed raw track."""
    raw = check_frames(name, frames)
    idx, ref = smoothed_reference(raw)
    return RealRecording(name, frames, "smoothed", idx, ref)


@dataclasses.dataclass
class PresetScore:
    """One preset on one recording (see the module docstring; lengths [m], lag [frames])."""

    rms: float
    median: float
    worst: float
    jitter: float
    lag: float
    frames: int


def _jitter(track: np.ndarray) -> float:
    d2 = np.diff(track, 2, axis=0)
    d2 = d2[np.all(np.isfinite(d2), axis=1)]
    return float(np.sqrt(np.mean(np.sum(d2**2, axis=1)))) if len(d2) else float("nan")


def score_preset(rec: RealRecording, config: TrackerConfig) -> tuple[PresetScore, np.ndarray]:
    """Run a preset over the recording: its score and the (N, 3) estimate [m]."""
    _, est = filter_positions(rec.frames, config)
    raw = hand_track(rec.frames)
    e = est[rec.score_index]
    d = np.linalg.norm(e - rec.reference_C, axis=1)
    d = d[np.isfinite(d)]
    both = np.all(np.isfinite(raw), axis=1) & np.all(np.isfinite(est), axis=1)
    rate = (len(rec.frames) - 1) / (rec.frames[-1].timestamp - rec.frames[0].timestamp)
    lag = estimate_lag(raw[both], est[both], rate) * rate
    return PresetScore(rms=float(np.sqrt(np.mean(d**2))), median=float(np.median(d)),
                       worst=float(d.max()), jitter=_jitter(est) / _jitter(raw),
                       lag=float(lag), frames=int(len(d))), est


def raw_score(rec: RealRecording) -> PresetScore:
    """The raw track's own score (jitter 1, lag 0 by definition)."""
    raw = hand_track(rec.frames)[rec.score_index]
    d = np.linalg.norm(raw - rec.reference_C, axis=1)
    d = d[np.isfinite(d)]
    return PresetScore(float(np.sqrt(np.mean(d**2))), float(np.median(d)), float(d.max()),
                       1.0, 0.0, int(len(d)))
