"""The simulated Kinect's hand errors against the real ones (Keraal Kinect v2 vs Vicon).

The simulated Kinect (``kinect_core.measure_person`` with the ``KinectConfig`` defaults and the
fitted swap rate, ``FITTED_SWAP_RATE``) is
driven by the Vicon hand tracks of the Keraal trials (the true motion, mapped into the camera
frame by the trial's registration) over many seeds; its right-hand error is scored with the
same statistics as the real Kinect's error against Vicon (``sensor_fit``): spikes per frame and
their lengths (runs > 5 cm off a 31-frame running median), right-onto-left swaps, and the median
frame-to-frame change of the error while the hand is still (< 0.1 m/s) and while it moves
(> 0.5 m/s; while still the model's white jitter steps up to 2× the real, correlated
error). Tolerances are the real figures' sampling uncertainty (19 spikes, one swap).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_data

from drake_fold.config.sensors import FITTED_SWAP_RATE, KinectConfig
from drake_fold.datasets.keraal import VICON_LEFT_HAND, VICON_RIGHT_HAND, load_kinect, load_vicon
from drake_fold.kinect_bodies import NUM_JOINTS, HandState
from drake_fold.sim import kinect_core
from drake_fold.sim.kinect_sim import error_model
from drake_fold.sim.sensor_fit import (
    KINECT_HAND_LEFT,
    KINECT_HAND_RIGHT,
    _resample,
    find_spikes,
    fit_kinect_trial,
    swap_lengths,
)

RATE = 30.0
SEEDS = 30


def _trial(folder, name):
    kp = folder / f"G3-Kinect-{name}-P1T1-Unknown-C-0.txt"
    vp = folder / f"G3-Vicon-{name}-P1T1-Unknown-C-0.txt"
    reg = fit_kinect_trial(kp, vp).registration
    k, v = load_kinect(kp), load_vicon(vp)
    to_vicon = lambda p: p @ reg.R.T + reg.t  # noqa: E731
    real_r = to_vicon(k[reg.kinect_index, KINECT_HAND_RIGHT])
    real_l = to_vicon(k[reg.kinect_index, KINECT_HAND_LEFT])
    true_r, true_l = _resample(v[:, VICON_RIGHT_HAND], reg), _resample(v[:, VICON_LEFT_HAND], reg)
    return real_r, real_l, true_r, true_l


def _simulate(true_r, true_l, seed):
    """Simulated right and left hands for the true tracks (Vicon frame: norms are frame-free)."""
    model = error_model(KinectConfig(swap_rate=FITTED_SWAP_RATE))  # the fitted model
    track = kinect_core.PersonTrack()
    right, left = kinect_core.HAND_GROUPS
    out_r, out_l = [], []
    hidden, seen = np.zeros(NUM_JOINTS, bool), np.ones(NUM_JOINTS, bool)
    for i in range(len(true_r)):
        p = np.zeros((NUM_JOINTS, 3))
        p[right], p[left] = true_r[i], true_l[i]
        body, track = kinect_core.measure_person(
            p, hidden, seen, HandState.Open, HandState.Open, track, model,
            np.random.default_rng([seed, i]), 1)
        out_r.append(body.positions[KINECT_HAND_RIGHT])
        out_l.append(body.positions[KINECT_HAND_LEFT])
    return np.array(out_r), np.array(out_l)


def _stats(meas_r, meas_l, true_r, true_l):
    r = meas_r - true_r
    swaps = swap_lengths(meas_r, meas_l, true_r, true_l)
    swapped = np.zeros(len(r), bool)
    # leave the swapped frames out of the spike statistics (they are counted as swaps)
    near = np.linalg.norm(meas_r - meas_l, axis=1) < 0.25
    swapped |= near & (np.linalg.norm(true_r - true_l, axis=1) > 0.4)
    spikes = find_spikes(r[~swapped])
    speed = np.r_[np.nan, np.linalg.norm(np.diff(true_r, axis=0), axis=1) * RATE]
    step = np.r_[np.nan, np.linalg.norm(np.diff(r, axis=0), axis=1)]
    return dict(frames=len(r), spikes=spikes.events, lengths=spikes.lengths,
                swap_frames=int(swaps.sum()), still=step[speed < 0.1], moving=step[speed > 0.5])


@pytest.fixture(scope="module")
def real_and_simulated():
    folder = shared_data("kinect_vicon_keraal")  # skips with a reason when absent
    real, sim = [], []
    for name in ("CTK", "ELK", "RTK"):
        real_r, real_l, true_r, true_l = _trial(folder, name)
        real.append((name, _stats(real_r, real_l, true_r, true_l)))
        sim += [(name, _stats(*_simulate(true_r, true_l, s), true_r, true_l))
                for s in range(SEEDS)]
    return real, sim


def _pool(rows, key, names=("CTK", "RTK")):
    vals = [s[key] for n, s in rows if n in names]
    return np.concatenate(vals) if isinstance(vals[0], np.ndarray) else sum(vals)


def test_spike_rate_and_lengths_match_the_real_kinect(real_and_simulated):
    real, sim = real_and_simulated
    # CTK and RTK (ELK's right hand is lost to the swap for a fifth of the trial)
    real_rate = _pool(real, "spikes") / _pool(real, "frames")
    sim_rate = _pool(sim, "spikes") / _pool(sim, "frames")
    assert sim_rate == pytest.approx(real_rate, rel=0.45)  # 19 real events: ±23 % (1σ)
    real_len, sim_len = _pool(real, "lengths"), _pool(sim, "lengths")
    assert np.mean(sim_len) == pytest.approx(np.mean(real_len), rel=0.35)
    # the long episodes are there: as many spikes of ≥ 4 frames, relatively, within a factor 2
    real_long, sim_long = np.mean(real_len >= 4), np.mean(sim_len >= 4)
    assert real_long / 2.0 <= sim_long <= real_long * 2.0


def test_swaps_match_the_real_kinect(real_and_simulated):
    real, sim = real_and_simulated
    names = ("CTK", "ELK", "RTK")
    real_frac = _pool(real, "swap_frames", names) / _pool(real, "frames", names)
    sim_frac = _pool(sim, "swap_frames", names) / _pool(sim, "frames", names)
    assert real_frac > 0.05  # Keraal ELK: 37 frames
    assert real_frac / 2.5 <= sim_frac <= real_frac * 2.5  # one real event: a wide band


def test_frame_to_frame_error_steps_match_the_real_kinect(real_and_simulated):
    real, sim = real_and_simulated
    r, s = np.median(_pool(real, "moving")), np.median(_pool(sim, "moving"))
    assert s == pytest.approx(r, rel=0.5), (r, s)
    r_still, s_still = np.median(_pool(real, "still")), np.median(_pool(sim, "still"))
    # Still hand: the real error is correlated from frame to frame (CTK lag-1 +0.36), the model's
    # jitter white, so the simulated steps are larger (10.4 against 6.4 mm): at most 2×.
    assert r_still <= s_still <= 2.0 * r_still, (r_still, s_still)
