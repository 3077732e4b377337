"""Score a hand-tracker configuration on a Keraal Kinect/Vicon trial (real data).

Evaluation protocol (the same frames and the same registration for raw and filtered):

1. The raw Kinect HandRight track is registered to the Vicon right-hand target
   (:func:`drake_fold.datasets.keraal.register_kinect_to_vicon`: rigid transform, time offset and
   Vicon rate searched per recording). The fit is least *trimmed* squares (the 20 % worst pairs
   left out, ``KEEP_FRACTION``) so that a long Kinect tracking failure cannot drag the transform
   (ELK: the whole right arm jumps by 0.9 m for 1.3 s, and a plain fit failed at 0.42 m RMS);
   the Vicon rate is searched within ±3 % of the nominal 2 × 30 Hz.
2. The filtered track is mapped with that *same* transform and compared with the *same* Vicon
   samples, over *all* overlapping frames (outliers included), so filter lag and accepted
   spikes count as error, and rejected spikes count as gain.
3. Lags are measured against Vicon by cross-correlating velocities (:func:`lag_to_reference`).
   The Kinect and Vicon clocks are not synchronised, so the time offset of step 1 is fitted on
   the raw track: the raw lag is ≈ 0 by construction and the filter's lag is its delay behind
   the raw Kinect samples (the Kinect's own latency is not observable from these files).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from drake_fold.config.estimation import TrackerConfig
from drake_fold.datasets.keraal import (
    VICON_RIGHT_HAND,
    Registration,
    load_kinect,
    load_vicon,
    register_kinect_to_vicon,
)
from drake_fold.estimation.hand_tracker_core import filter_positions
from drake_fold.kinect_bodies import Body, BodyFrame, JointType, TrackingState

KINECT_RATE = 30.0
#: Fraction of the pairs the registration fits (least trimmed squares).
KEEP_FRACTION = 0.8
#: Vicon rate search range around the nominal rate [-].
RATE_RANGE = (0.97, 1.03)
TRIALS = ("CTK", "ELK", "RTK")


@dataclasses.dataclass
class KeraalScore:
    """One trial's errors against Vicon [m], lags [s] and registration quality.

    Attributes:
        raw_rms, filtered_rms: RMS distance to Vicon over all overlapping frames [m].
        raw_median, filtered_median: median distance over the same frames [m].
        raw_lag, filtered_lag: delay behind Vicon by velocity cross-correlation [s].
        lag: filtered delay behind the raw track (position least squares) [s].
        registration_rms: RMS of the trimmed fit over its inliers [m].
        frames: number of frames scored.
    """

    raw_rms: float
    filtered_rms: float
    raw_median: float
    filtered_median: float
    raw_lag: float
    filtered_lag: float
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


def lag_to_reference(track: np.ndarray, times: np.ndarray, ref: np.ndarray, ref_rate: float,
                     max_lag: float = 0.3, step: float = 0.001) -> float:
    """Delay [s] of ``track`` behind a reference by cross-correlation of velocities.

    Args:
        track: (n, 3) positions [m] at ``times`` [s] (reference clock).
        times: (n,) sample times [s] on the reference clock.
        ref: (m, 3) reference positions [m], row j at ``j / ref_rate``.
        ref_rate: reference sample rate [Hz].
        max_lag: largest |delay| searched [s].
        step: search step [s].

    Returns:
        τ maximising the normalised correlation of d(track)/dt with d(ref)/dt at ``times − τ``
        (positive: the track is late).
    """
    t_ref = np.arange(len(ref)) / ref_rate
    v_track = np.diff(track, axis=0).ravel()
    best, best_lag = -np.inf, 0.0
    for lag in np.arange(-max_lag, max_lag + 1e-12, step):
        shifted = np.column_stack([np.interp(times - lag, t_ref, ref[:, k]) for k in range(3)])
        v_ref = np.diff(shifted, axis=0).ravel()
        c = float(v_track @ v_ref) / (np.linalg.norm(v_track) * np.linalg.norm(v_ref) + 1e-12)
        if c > best:
            best, best_lag = c, float(lag)
    return best_lag


def trial_paths(folder: str | Path, trial: str) -> tuple[Path, Path]:
    """(Kinect file, Vicon file) of a Keraal group-3 trial (CTK, ELK or RTK)."""
    folder = Path(folder)
    return (folder / f"G3-Kinect-{trial}-P1T1-Unknown-C-0.txt",
            folder / f"G3-Vicon-{trial}-P1T1-Unknown-C-0.txt")


def register_trial(K: np.ndarray, V: np.ndarray) -> Registration:
    """The evaluation's registration of raw HandRight (N, 25, 3) to the Vicon right hand."""
    return register_kinect_to_vicon(K[:, int(JointType.HandRight)], V[:, VICON_RIGHT_HAND],
                                    KINECT_RATE, keep_fraction=KEEP_FRACTION,
                                    rate_range=RATE_RANGE)


def score_estimates(raw: np.ndarray, est: np.ndarray, V: np.ndarray,
                    reg: Registration) -> KeraalScore:
    """Score a filtered HandRight track (N, 3) [m, camera frame] given the registration."""
    e = est[reg.kinect_index] @ reg.R.T + reg.t
    d_f = np.linalg.norm(e - reg.vicon_at_kinect, axis=1)
    d_r = np.linalg.norm(reg.residual, axis=1)
    t_v = reg.kinect_times + reg.time_offset
    Vh = V[:, VICON_RIGHT_HAND]
    return KeraalScore(
        raw_rms=float(np.sqrt(np.mean(d_r**2))), filtered_rms=float(np.sqrt(np.mean(d_f**2))),
        raw_median=float(np.median(d_r)), filtered_median=float(np.median(d_f)),
        raw_lag=lag_to_reference(reg.kinect_in_vicon, t_v, Vh, reg.vicon_rate),
        filtered_lag=lag_to_reference(e, t_v, Vh, reg.vicon_rate),
        lag=estimate_lag(raw, est, KINECT_RATE), registration_rms=reg.fit_rms,
        frames=len(reg.kinect_index))


def score_trial(kinect_path: str | Path, vicon_path: str | Path,
                config: TrackerConfig) -> KeraalScore:
    """Raw vs filtered HandRight error against the Vicon right hand for one trial."""
    K = load_kinect(kinect_path)
    V = load_vicon(vicon_path)
    raw, est = filter_positions(kinect_frames(K), config)
    return score_estimates(raw, est, V, register_trial(K, V))
