"""The default hand tracker (Student-t weighted CV filter, bounded coast, 3-of-3 confirmation)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import TEST_DATA, shared_data
from filterpy.kalman import KalmanFilter

from drake_fold.config.estimation import tracker_preset
from drake_fold.datasets.keraal import load_kinect, load_vicon
from drake_fold.estimation import robust_joint_filter
from drake_fold.estimation.hand_tracker_core import HandTrackerCore, filter_positions
from drake_fold.estimation.joint_filter import MeasurementResult
from drake_fold.estimation.keraal_eval import TRIALS, kinect_frames, register_trial, trial_paths
from drake_fold.estimation.robust_joint_filter import RobustJointFilter, student_t_weight
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame, JointType, TrackingState

RATE = 30.0


def _still_then(f: RobustJointFilter, n: int = 30, rng=None) -> None:
    rng = rng or np.random.default_rng(0)
    for k in range(n):
        f.step(k / RATE, np.array([0.0, 0.0, 1.5]) + rng.normal(0.0, 0.004, 3))


def test_student_t_weight():
    assert student_t_weight(3.0, 30.0) == pytest.approx(1.0)
    assert student_t_weight(100.0, 4.0) == pytest.approx(7.0 / 104.0)
    assert student_t_weight(1e6, float("inf")) == 1.0


@pytest.mark.parametrize("size", [0.08, 0.15, 0.40])
def test_shift_three_frames_agree_on_is_accepted_on_the_third(size):
    f = RobustJointFilter(tracker_preset("tuned"))
    _still_then(f)
    target = np.array([size, 0.0, 1.5])
    results = [f.step((30 + k) / RATE, target) for k in range(4)]
    if size >= 0.15:
        assert results[0] == MeasurementResult.GATED
    # accepted within two frames of the shift: on its third frame the estimate is there
    assert np.linalg.norm(f.position() - target) < 0.02
    assert results[3] == MeasurementResult.ACCEPTED


@pytest.mark.parametrize("frames", [1, 2])
def test_short_spike_leaves_the_state_as_a_dropout_would(frames):
    cfg = tracker_preset("tuned")
    spiked, lost = RobustJointFilter(cfg), RobustJointFilter(cfg)
    _still_then(spiked)
    _still_then(lost)
    for k in range(30, 40):
        z = np.array([0.0, 0.0, 1.5])
        if k < 30 + frames:
            spiked.step(k / RATE, z + np.array([0.0, 0.3, 0.0]))
            lost.step(k / RATE, z, TrackingState.NotTracked)
        else:
            spiked.step(k / RATE, z)
            lost.step(k / RATE, z)
    np.testing.assert_allclose(spiked.position(), lost.position(), atol=1e-9)


def test_while_rejecting_the_estimate_stays_near_the_last_accepted_one():
    """The hand moves at 1 m/s, then eight frames of outliers that never agree: the coast is
    bounded by |v|·Δt·ρ/(1 − ρ) (no free-run on the velocity)."""
    cfg = tracker_preset("tuned")
    f = RobustJointFilter(cfg)
    rng = np.random.default_rng(1)
    for k in range(40):
        f.step(k / RATE, np.array([k / RATE, 0.0, 1.5]) + rng.normal(0.0, 0.003, 3))
    last, speed = f.position().copy(), float(np.linalg.norm(f.velocity()))
    rho = cfg.coast_velocity_decay
    bound = speed / RATE * rho / (1.0 - rho) + 0.005
    for k in range(40, 48):
        junk = np.array([0.0, 0.0, 1.5]) + 0.5 * rng.standard_normal(3)
        assert f.step(k / RATE, junk) == MeasurementResult.GATED
        assert np.linalg.norm(f.position() - last) <= bound
    assert 0.5 < speed < 1.5


def _onset_during_outliers(cfg) -> np.ndarray:
    """A still hand sets off at 30 m/s² (to 3 m/s) while the Kinect reports three scattered
    25 cm outliers (frames 31-33, Keraal RTK frames 124-126); the errors of frames 29-39 [m]."""
    f = RobustJointFilter(cfg)
    rng = np.random.default_rng(0)
    off = 0.25 * np.array([[0.0, -1.0, 0.0], [0.0, -0.6, -0.8], [0.0, -0.9, 0.4]])
    errors = []
    for k in range(40):
        tau = max(0.0, (k - 30) / RATE)
        truth = np.array([min(15.0 * tau**2, 3.0 * tau), 0.0, 1.5])
        z = truth + (off[k - 31] if 31 <= k <= 33 else rng.normal(0.0, 0.004, 3))
        f.step(k / RATE, z)
        errors.append(np.linalg.norm(f.position() - truth))
    return np.array(errors[29:])


def test_manoeuvre_hypothesis_follows_a_move_hidden_by_outliers():
    cfg = tracker_preset("tuned")
    on = _onset_during_outliers(cfg)
    off = _onset_during_outliers(dataclasses.replace(cfg, mixture_accel_std=0.0))
    # the outlier frames and the first good one: the same coast either way (one good frame is
    # not yet two agreeing with a manoeuvre from the last accepted state)
    np.testing.assert_allclose(on[:6], off[:6], atol=1e-9)
    # second good frame (35): without the mixture the estimate is still held (no three frames on
    # a line yet) and 0.4 m behind the 3 m/s move; with it, at the measurement
    assert off[6] > 0.3 and on[6] < 0.03
    # third good frame: the 3-of-3 confirmation has it either way
    assert off[7] < 0.03 and on[7] < 0.03


def test_dropouts_and_nan_are_predict_only_and_finite():
    f = RobustJointFilter(tracker_preset("tuned"))
    _still_then(f)
    assert f.step(1.0, np.array([np.nan, 0.0, 1.5])) == MeasurementResult.SKIPPED
    assert f.step(1.04, np.array([0.1, 0.0, 1.5]), TrackingState.NotTracked) == (
        MeasurementResult.SKIPPED)
    assert np.all(np.isfinite(f.position()))
    # lost for want of measurements (0.5 s): the next Tracked one restarts the track at once
    assert f.step(2.0, np.array([0.3, 0.0, 1.5])) == MeasurementResult.INITIALISED


def test_cv_baseline_is_a_plain_filterpy_cv_filter():
    """The preset against an independent three-line filterpy filter (σ_a 3 m/s², R (8 mm)²)."""
    rng = np.random.default_rng(2)
    t = np.arange(60) / RATE
    z = np.column_stack([np.sin(t), 0.2 * t, 1.5 + 0.0 * t]) + rng.normal(0.0, 0.01, (60, 3))
    z[20] += 0.4  # no gate: a spike goes in
    f = RobustJointFilter(tracker_preset("cv_baseline"))
    kf = KalmanFilter(6, 3)
    kf.F = np.eye(6)
    kf.F[:3, 3:] = np.eye(3) / RATE
    dt = 1.0 / RATE
    kf.Q = np.kron(np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * 9.0, np.eye(3))
    kf.H, kf.R = np.hstack([np.eye(3), np.zeros((3, 3))]), 0.008**2 * np.eye(3)
    kf.x, kf.P = np.r_[z[0], np.zeros(3)].reshape(6, 1), np.diag([0.008**2] * 3 + [1.0] * 3)
    f.step(t[0], z[0])
    for k in range(1, 60):
        f.step(t[k], z[k])
        kf.predict()
        kf.update(z[k])
        np.testing.assert_allclose(f.position(), kf.x[:3, 0], atol=1e-9)


def _body(p_right: np.ndarray, p_left: np.ndarray) -> Body:
    pos = np.tile(p_right, (NUM_JOINTS, 1))
    for j in (JointType.HandLeft, JointType.WristLeft, JointType.HandTipLeft,
              JointType.ThumbLeft):
        pos[int(j)] = p_left
    return Body(1, pos, np.full(NUM_JOINTS, int(TrackingState.Tracked)))


def test_right_hand_merged_onto_the_left_is_rejected_until_it_returns():
    """Keraal ELK's failure: the right-arm joints sit on the left hand for 1.3 s."""
    core = HandTrackerCore(tracker_preset("tuned"))
    right, left = np.array([-0.3, 0.0, 1.5]), np.array([0.5, 0.0, 1.5])
    for k in range(30):
        core.process(BodyFrame(k / RATE, [_body(right, left)]))
    for k in range(30, 70):
        core.process(BodyFrame(k / RATE, [_body(left + [0.1, 0.05, 0.0], left)]))
        assert np.linalg.norm(core.estimate().position - right) < 0.02
    assert core.estimate().tracking_lost  # no accepted measurement for over 0.5 s
    for k in range(70, 74):
        core.process(BodyFrame(k / RATE, [_body(right, left)]))
    assert not core.estimate().tracking_lost
    np.testing.assert_allclose(core.estimate().position, right, atol=0.02)


def test_a_hand_moved_to_the_other_hand_is_followed():
    core = HandTrackerCore(tracker_preset("tuned"))
    left = np.array([0.5, 0.0, 1.5])
    for k in range(60):
        x = -0.3 + min(k / 30.0, 1.0) * 0.75  # 0.75 m/s towards the left hand, stops 5 cm off
        core.process(BodyFrame(k / RATE, [_body(np.array([x, 0.0, 1.5]), left)]))
    assert np.linalg.norm(core.estimate().position - (left - [0.05, 0.0, 0.0])) < 0.02


def test_copy_fields_are_all_listed():
    assert {f.name for f in dataclasses.fields(RobustJointFilter)} == set(
        robust_joint_filter.COPY_FIELDS)
    f = RobustJointFilter(tracker_preset("tuned"))
    _still_then(f)
    g = f.copy()
    g.step(2.0, np.array([0.0, 0.0, 1.5]))
    assert f.time < g.time and f.kf is not g.kf


def _scores(K, V, reg, preset):
    _, est = filter_positions(kinect_frames(K), tracker_preset(preset))
    e = est[reg.kinect_index] @ reg.R.T + reg.t
    d = np.linalg.norm(e - reg.vicon_at_kinect, axis=1)
    return float(np.sqrt(np.mean(d**2))), float(d.max())


def _check_point_two(K, V):
    reg = register_trial(K, V)
    tuned, cv, original = (_scores(K, V, reg, p) for p in ("tuned", "cv_baseline", "original"))
    assert tuned[0] <= cv[0] and tuned[0] <= 0.7 * original[0], (tuned, cv, original)
    return tuned, cv


def test_default_beats_cv_baseline_on_the_shipped_keraal_piece():
    K = load_kinect(TEST_DATA / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0_first150.txt")
    V = load_vicon(TEST_DATA / "keraal" / "G3-Vicon-CTK-P1T1-Unknown-C-0_first297.txt")
    tuned, cv = _check_point_two(K, V)
    assert tuned[1] <= cv[1]


@pytest.mark.parametrize("trial", TRIALS)
def test_default_against_cv_baseline_on_full_keraal_trials(trial):
    k, v = trial_paths(shared_data("kinect_vicon_keraal"), trial)
    tuned, cv = _check_point_two(load_kinect(k), load_vicon(v))
    assert tuned[1] <= cv[1]


def _jump_after_spike(cfg) -> tuple[list, float]:
    """A still hand; one 0.5 m spike, then a two-frame 15 cm jump whose frames agree (the
    simulated Kinect's own artefact). Returns what the filter did with frames 40-44 and its
    error two frames after the jump [m]."""
    f = RobustJointFilter(cfg)
    rng = np.random.default_rng(3)
    truth = np.array([0.0, 0.0, 1.5])
    results = []
    for k in range(45):
        z = truth + rng.normal(0.0, 0.004, 3)
        if k == 40:
            z = truth + np.array([0.3, -0.3, 0.3])
        elif k in (41, 42):
            z = truth + np.array([0.0, -0.09, -0.12])
        r = f.step(k / RATE, z)
        if k >= 40:
            results.append(r)
    return results, float(np.linalg.norm(f.position() - truth))


def test_a_jump_right_after_a_spike_is_not_taken_in():
    """With the gate growing at half the process noise while coasting, both jump frames after
    the spike are rejected and the next true frames are taken (< 2 cm off after them); with
    the full process noise the jump's second frame is taken in and the true frames after it
    are rejected (> 5 cm off)."""
    cfg = tracker_preset("tuned")
    assert cfg.coast_noise_scale == 0.5
    results, error = _jump_after_spike(cfg)
    gated, accepted = MeasurementResult.GATED, MeasurementResult.ACCEPTED
    assert results == [gated, gated, gated, accepted, accepted]
    assert error < 0.02
    results, error = _jump_after_spike(dataclasses.replace(cfg, coast_noise_scale=1.0))
    assert results[2] == accepted and results[3] == gated
    assert error > 0.05
