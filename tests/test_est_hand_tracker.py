"""Hand tracker core on simulated Kinect streams with ground truth (seeded)."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from drake_fold.config.estimation import TrackerConfig, tracker_preset
from drake_fold.config.validation import ConfigError
from drake_fold.estimation import hand_tracker_core, joint_filter
from drake_fold.estimation.hand_geometry import hand_line_angles, select_operator
from drake_fold.estimation.hand_tracker_core import HandTrackerCore
from drake_fold.estimation.joint_filter import JointFilter, MeasurementResult, process_noise
from drake_fold.estimation.tracker_eval import (
    simulated_rms,
    spike_effect,
)
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame, HandState, TrackingState

RATE = 30.0


def test_rms_table_gated_beats_raw_and_original():
    """The previous default (``gated``) on the simulated streams with 1–3-frame spikes."""
    rows = simulated_rms({n: tracker_preset(n) for n in ("original", "gated")}, range(4))
    for r in rows:
        assert r["gated"] <= 0.5 * r["raw"], r
        assert r["gated"] <= 0.5 * r["original"], r


def test_rms_table_tuned_rejects_one_and_two_frame_spikes():
    """The default accepts a shift that three frames agree on (so a simulated three-frame
    plateau spike is followed on its third frame, by design); with spikes of one or two frames
    it must stay far below raw, the plain constant-velocity filter and the seed's filter."""
    rows = simulated_rms({n: tracker_preset(n) for n in ("original", "tuned", "cv_baseline")},
                         range(4), max_spike_frames=2)
    print("\nseed  raw[mm]  original[mm]  cv_baseline[mm]  tuned[mm]")
    for r in rows:
        print(f"{int(r['seed']):4d} {1000 * r['raw']:8.1f} {1000 * r['original']:13.1f} "
              f"{1000 * r['cv_baseline']:15.1f} {1000 * r['tuned']:10.1f}")
    for r in rows:
        assert r["tuned"] <= 0.5 * r["raw"], r
        assert r["tuned"] <= 0.55 * r["cv_baseline"], r
        assert r["tuned"] < r["original"], r


def test_fifty_cm_two_frame_spike_moves_estimate_less_than_1cm():
    """The spike's influence = estimate with the spike minus estimate with those two frames
    lost (NotTracked): < 1 cm wherever the spike falls, for the default and ``gated``. Against
    the run with the two good frames kept, the difference is the lost information: the
    default coasts on a damped velocity (no free-run), so it loses up to ~v·Δt more than the
    gated filter's free-running coast."""
    tuned = spike_effect(tracker_preset("tuned"))
    gated = spike_effect(tracker_preset("gated"))
    original = spike_effect(tracker_preset("original"), step=60)
    print(f"\nspike influence tuned max {1000 * tuned.influence_max:.2f} mm; vs clean run max "
          f"{1000 * tuned.vs_clean_max:.1f} mm (median {1000 * tuned.vs_clean_median:.1f}); "
          f"original vs clean median {1000 * original.vs_clean_median:.0f} mm")
    assert tuned.positions >= 10
    assert tuned.influence_max < 0.01 and gated.influence_max < 0.01
    assert gated.vs_clean_max < 0.03
    assert tuned.vs_clean_max < 0.035
    assert original.vs_clean_median > 0.05


def test_original_preset_reproduces_seed_matrices_in_mm():
    c = tracker_preset("original")
    f = JointFilter(c)
    f.step(0.0, np.array([0.1, 0.2, 1.0]))
    dt = 4.0 / 30.0
    Q = process_noise(dt, 4.0)
    assert Q[0, 0] == pytest.approx(1.264e-3, rel=1e-3)  # seed-system-facts §1.1
    assert Q[0, 3] == pytest.approx(1.896e-2, rel=1e-3)
    assert Q[3, 3] == pytest.approx(0.2844, rel=1e-3)
    np.testing.assert_allclose(f.kf.P, Q)  # P0 = Q
    np.testing.assert_allclose(f.kf.R, 4.0 * np.eye(3))  # mm²
    np.testing.assert_allclose(f.kf.x[:3, 0], [100.0, 200.0, 1000.0])  # mm inside
    # Steady state gains of the seed's filter ≈ 0.234 (position) per axis.
    for k in range(1, 400):
        f.step(k / 30.0, np.array([0.1, 0.2, 1.0]))
    assert f.kf.K[0, 0] == pytest.approx(0.234, abs=0.005)
    assert f.kf.K[3, 0] == pytest.approx(0.233, abs=0.005)
    # Constant input: a stationary target drifts by u·dt²/2 per step in filter units.
    assert f.position() == pytest.approx([0.1, 0.2, 1.0], abs=1e-3)


def test_inferred_inflates_r_and_not_tracked_predicts_only():
    c = tracker_preset("gated")
    f = JointFilter(c)
    for k in range(30):
        f.step(k / 30.0, np.array([0.0, 0.0, 1.5]))
    before = f.position().copy()
    r = f.step(30 / 30.0, np.array([0.03, 0.0, 1.5]), TrackingState.NotTracked)
    assert r == MeasurementResult.SKIPPED
    np.testing.assert_allclose(f.position(), before, atol=1e-3)
    g_tracked, g_inferred = JointFilter(c), JointFilter(c)
    for k in range(30):
        for g in (g_tracked, g_inferred):
            g.step(k / 30.0, np.array([0.0, 0.0, 1.5]))
    g_tracked.step(1.0, np.array([0.02, 0.0, 1.5]), TrackingState.Tracked)
    g_inferred.step(1.0, np.array([0.02, 0.0, 1.5]), TrackingState.Inferred)
    assert 0.0 < g_inferred.position()[0] < 0.5 * g_tracked.position()[0]
    # NaN is treated as no measurement.
    assert f.step(1.1, np.array([np.nan, 0.0, 1.5])) == MeasurementResult.SKIPPED


def test_reacquires_after_a_real_jump():
    c = tracker_preset("gated")
    f = JointFilter(c)
    for k in range(30):
        f.step(k / 30.0, np.array([0.0, 0.0, 1.5]))
    results = [f.step((30 + k) / 30.0, np.array([0.4, 0.0, 1.5])) for k in range(c.reacquire_after)]
    assert results[0] == MeasurementResult.GATED
    assert results[-1] == MeasurementResult.REACQUIRED
    assert f.position()[0] == pytest.approx(0.4)


def test_tracking_lost_after_configured_time_and_hand_state():
    c = TrackerConfig(tracking_lost_after=0.3)
    core = HandTrackerCore(c)
    pos = np.tile([0.0, 0.0, 1.5], (25, 1))
    tracked = np.full(25, 2)
    for k in range(10):
        core.process(BodyFrame(k / 30.0, [Body(4, pos, tracked, hand_right=HandState.Closed,
                                                hand_right_confidence=1)]))
    e = core.estimate()
    assert not e.tracking_lost and e.hand_state == HandState.Closed and e.operator_id == 4
    for k in range(10, 30):
        core.process(BodyFrame(k / 30.0, []))
    assert core.estimate().tracking_lost
    assert core.estimate().hand_state == HandState.Unknown


def test_operator_selection_closest_to_point_and_sticky():
    def body(i, x):
        return Body(i, np.tile([x, 0.0, 2.0], (25, 1)), np.full(25, 2))
    point = np.array([0.0, 0.0, 2.0])
    assert select_operator([body(1, 0.8), body(2, 0.1)], point, None, 1.2).body_id == 2
    assert select_operator([body(1, 0.3), body(2, 0.1)], point, 1, 1.2).body_id == 1
    assert select_operator([body(1, 3.0)], point, None, 1.2) is None
    core = HandTrackerCore(TrackerConfig(), operator_point_C=point)
    core.process(BodyFrame(0.0, [body(1, 0.8), body(2, 0.1)]))
    core.process(BodyFrame(0.033, [body(1, 0.05), body(2, 0.1)]))
    assert core.estimate().operator_id == 2
    assert core.estimate().position[0] == pytest.approx(0.1, abs=1e-6)


def test_hand_line_angles_follow_paper_sign_rule():
    a = hand_line_angles(np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(a, [np.pi / 2, np.pi / 2, 0.0])
    a = hand_line_angles(np.array([-1.0, -1.0, 0.0]))
    # Only the x angle is negated (the if/elif chain of the seed).
    np.testing.assert_allclose(a, [-3 * np.pi / 4, 3 * np.pi / 4, np.pi / 2])
    assert np.all(np.isnan(hand_line_angles(np.zeros(3))))


def test_old_frames_are_ignored_and_prediction_leads():
    core = HandTrackerCore(TrackerConfig(sensor_latency=0.05, prediction_horizon=0.1))
    t = np.arange(60) / 30.0
    xs = 0.3 * t
    for tk, x in zip(t, xs, strict=True):
        core.process(BodyFrame(float(tk), [Body(0, np.tile([x, 0, 1.5], (25, 1)), np.full(25, 2))]))
    assert not core.process(BodyFrame(1.0, []))
    e = core.estimate()
    assert e.velocity[0] == pytest.approx(0.3, abs=0.03)
    assert e.prediction[0] == pytest.approx(e.position[0] + 0.15 * e.velocity[0], abs=1e-9)


def test_unknown_preset_names_the_key():
    with pytest.raises(ConfigError, match="tracker preset"):
        tracker_preset("nope")


def test_hand_tip_falls_back_to_the_hand_while_the_tip_is_not_seen():
    """A Kinect that stops seeing the hand tip reports it NotTracked at a stale (here spiked)
    place; after ``tracking_lost_after`` the tip estimate is the hand's, which is still seen
    (a hand length from the tip, 8 cm here, instead of wherever the tip was last seen)."""
    from drake_fold.kinect_bodies import JointType as J

    c = TrackerConfig(tracking_lost_after=0.3)
    core = HandTrackerCore(c)
    pos = np.tile([0.0, 0.0, 1.5], (25, 1))
    pos[int(J.HandTipRight)] = [0.0, 0.08, 1.5]  # the tip 8 cm beyond the hand
    tracked = np.full(25, 2)
    for k in range(15):
        core.process(BodyFrame(k / 30.0, [Body(4, pos, tracked)]))
    assert np.linalg.norm(core.estimate().hand_tip - [0.0, 0.08, 1.5]) < 0.01
    hidden = pos.copy()
    hidden[int(J.HandTipRight)] = [0.25, 0.3, 1.4]  # stale, far off
    flags = tracked.copy()
    flags[int(J.HandTipRight)] = int(TrackingState.NotTracked)
    for k in range(15, 19):  # 0.13 s hidden: the tip's own (held) estimate
        core.process(BodyFrame(k / 30.0, [Body(4, hidden, flags)]))
    assert np.linalg.norm(core.estimate().hand_tip - [0.0, 0.08, 1.5]) < 0.02
    for k in range(19, 40):  # 0.8 s hidden: the hand's
        core.process(BodyFrame(k / 30.0, [Body(4, hidden, flags)]))
    e = core.estimate()
    assert np.allclose(e.hand_tip, e.position) and np.linalg.norm(e.position - pos[0]) < 0.01
    for k in range(40, 50):  # seen again: the tip's own estimate comes back
        core.process(BodyFrame(k / 30.0, [Body(4, pos, tracked)]))
    assert np.linalg.norm(core.estimate().hand_tip - [0.0, 0.08, 1.5]) < 0.02


def test_motion_model_memo_is_the_builders_and_read_only():
    from drake_fold.estimation.joint_model import (
        input_matrix,
        motion_model,
        process_noise,
        transition_matrix,
    )

    for dt, sa in ((1 / 30, 2.0), (0.0334, 2.0), (1 / 30, 8.0), (1 / 30, 2.0)):
        F, Q, B = motion_model(dt, sa)
        np.testing.assert_array_equal(F, transition_matrix(dt))
        np.testing.assert_array_equal(Q, process_noise(dt, sa))
        np.testing.assert_array_equal(B, input_matrix(dt))
        for a in (F, Q, B):
            assert not a.flags.writeable
    assert motion_model(1 / 30, 2.0)[0] is motion_model(1 / 30, 2.0)[0]  # remembered


def _frame(k: int, rng) -> BodyFrame:
    pos = (np.tile([0.1, 0.2, 1.2], (NUM_JOINTS, 1)) + 0.01 * rng.standard_normal((NUM_JOINTS, 3))
           + [0.002 * k, 0.0, 0.0])
    if k in (40, 41):
        pos[:, 0] += 0.5  # a spike: a pending gated run, the anchor and the output shift
    return BodyFrame(timestamp=k / 30, bodies=[Body(1, pos, np.full(NUM_JOINTS, 2.0), 3, 3)])


def test_tracker_copy_fields_are_all_listed():
    core = HandTrackerCore(tracker_preset("gated"))
    core.process(_frame(0, np.random.default_rng(0)), defer=True)
    assert set(vars(core)) == set(hand_tracker_core.COPY_FIELDS)
    for f in core.filters.values():
        assert set(vars(f)) == set(joint_filter.COPY_FIELDS)
    assert {f.name for f in dataclasses.fields(joint_filter.JointFilter)} == set(
        joint_filter.COPY_FIELDS)


def _vector(core: HandTrackerCore) -> np.ndarray:
    e = core.estimate()
    return np.r_[e.position, e.velocity, e.covariance.ravel(), e.hand_tip, e.wrist, e.thumb,
                 e.prediction, e.hand_state, e.tracking_lost]


def test_tracker_copy_continues_like_a_deep_copy_and_independently():
    rng = np.random.default_rng(3)
    frames = [_frame(k, rng) for k in range(90)]
    core = HandTrackerCore(tracker_preset("gated"))
    for f in frames[:42]:
        core.process(f, defer=True)
    assert any(f._pending for f in core.filters.values())  # a gated run is going on
    twin, deep = core.copy(), copy.deepcopy(core)
    assert twin.fusion is not core.fusion and twin.filters is not core.filters
    for a, b in zip(core.filters.values(), twin.filters.values(), strict=True):
        assert a is not b and a.kf is not b.kf and a._pending is not b._pending
    before = _vector(core)
    for f in frames[42:]:
        twin.process(f, defer=True)
        deep.process(f, defer=True)
        np.testing.assert_array_equal(_vector(twin), _vector(deep))
    twin.process_deferred()
    deep.process_deferred()
    np.testing.assert_array_equal(_vector(twin), _vector(deep))
    np.testing.assert_array_equal(_vector(core), before)  # the original did not move
