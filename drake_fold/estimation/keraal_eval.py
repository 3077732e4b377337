"""Score a hand-tracker configuration on a Keraal Kinect/Vicon trial (real data).

The raw Kinect HandRight track is registered to the Vicon right-hand target
(:func:`drake_fold.datasets.keraal.register_kinect_to_vicon`: rigid transform, time offset,
Vicon rate); the filtered track is mapped with the *same* transform and compared with the
Vicon samples at the same instants, so filter lag counts as error. The lag itself is the time
shift that best aligns the filtered track with the raw one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from drake_fold.body import Body, BodyFrame, JointType, TrackingState
from drake_fold.config.estimation import TrackerConfig
from drake_fold.datasets.keraal import (
    VICON_RIGHT_HAND,
    load_kinect,
    load_vicon,
    register_kinect_to_vicon,
)
from drake_fold.estimation.hand_tracker_core import filter_positions

KINECT_RATE = 30.0


@dataclasses.dataclass
class KeraalScore:
    """RMS errors against Vicon [m] of raw and filtered HandRight, lag [s], registration RMS."""

    raw_rms: float
    filtered_rms: float
    lag: float
    registration_rms: float
    frames: int


def kinect_frames(kinect_xyz: np.ndarray, rate: float = KINECT_RATE) -> list[BodyFrame]:
    """Keraal Kinect rows (N, 25, 3) [m] → body frames at ``rate`` (all joints Tracked)."""
    tracked = np.full(25, int(TrackingState.Tracked))
    return [BodyFrame(i / rate, [Body(0, kinect_xyz[i], tracked)]) for i in range(len(kinect_xyz))]


def estimate_lag(raw: np.ndarray, est: np.ndarray, rate: float, max_lag: float = 0.5) -> float:
    """Delay [s] of ``est`` behind ``raw`` (both (N, 3)), by a 0.1-frame search."""
    t = np.arange(len(raw)) / rate
    best, best_lag = np.inf, 0.0
    for lag in np.arange(0.0, max_lag, 0.1 / rate):
        shifted = np.column_stack([np.interp(t - lag, t, raw[:, k]) for k in range(3)])
        sel = t >= lag
        c = float(np.mean(np.sum((est[sel] - shifted[sel]) ** 2, axis=1)))
        if c < best:
            best, best_lag = c, float(lag)
    return best_lag


def score_trial(kinect_path: str | Path, vicon_path: str | Path,
                config: TrackerConfig) -> KeraalScore:
    """Raw vs filtered HandRight error against the Vicon right hand for one trial."""
    K = load_kinect(kinect_path)
    V = load_vicon(vicon_path)
    hand = int(JointType.HandRight)
    reg = register_kinect_to_vicon(K[:, hand], V[:, VICON_RIGHT_HAND], KINECT_RATE)
    raw, est = filter_positions(kinect_frames(K), config)
    e = est[reg.kinect_index] @ reg.R.T + reg.t
    filtered_rms = float(np.sqrt(np.mean(np.sum((e - reg.vicon_at_kinect) ** 2, axis=1))))
    return KeraalScore(raw_rms=reg.rms, filtered_rms=filtered_rms,
                       lag=estimate_lag(raw, est, KINECT_RATE), registration_rms=reg.rms,
                       frames=len(reg.kinect_index))
