"""The MPC's hand-to-corner offset is averaged while the person waits holding their corner."""

import numpy as np
import pytest

from drake_fold.analysis.benchmark import demo_plan
from drake_fold.control.mpc_core import FollowerState, latch_plan, refine_grip_offset, seed_yaw

H = 0.004


def _latched(first_hand):
    return latch_plan(FollowerState(started=True), demo_plan(), np.asarray(first_hand, float),
                      0.0, 0.0)


def test_a_bad_first_sample_is_averaged_out_before_the_fold():
    rng = np.random.default_rng(0)
    corner = demo_plan().human_corner
    true_offset = np.array([0.01, -0.02, 0.05])
    s = _latched(corner + true_offset + [0.03, 0.0, 0.0])  # a glitchy estimate at the latch
    for k in range(1500):  # 6 s at 250 Hz; a spike now and then; occluded after 2 s
        hand = corner + true_offset + rng.normal(0.0, 0.006, 3)
        if k % 100 == 50:
            hand = hand + [0.2, 0.0, 0.0]
        if k * H > 2.0:
            hand = hand + [0.0, 0.04, 0.0]  # the arm hides the hand: a biased estimate
        s = refine_grip_offset(s, hand, False, H, 1.0, 0.05)
    assert np.linalg.norm(s.hand_to_corner - true_offset) < 0.003
    assert s.offset_samples * H == pytest.approx(1.0, abs=H)  # a 1 s mean, then fixed


def test_the_offset_is_frozen_once_collaborating_or_without_a_mode():
    s = _latched(demo_plan().human_corner + [0.0, 0.0, 0.05])
    moved = demo_plan().human_corner + [0.02, 0.0, 0.05]
    assert refine_grip_offset(s, moved, True, H, 1.0, 0.05) is s
    assert refine_grip_offset(s, moved, None, H, 1.0, 0.05) is s
    assert refine_grip_offset(s, moved, False, H, 0.0, 0.05) is s  # refinement off
    assert refine_grip_offset(s, [np.nan] * 3, False, H, 1.0, 0.05) is s
    out = refine_grip_offset(s, moved, False, H, 1.0, 0.05)
    np.testing.assert_allclose(out.hand_to_corner, [0.01, 0.0, 0.05])  # mean of two samples
    assert refine_grip_offset(out, moved, False, H, H, 0.05) is out  # window of one tick full


def test_before_the_fold_the_yaw_follows_the_gripper():
    s = _latched(demo_plan().human_corner)  # latched with the gripper at yaw 0
    ee = demo_plan().robot_start + [0.0, 0.0, 0.02]
    out = seed_yaw(s, 2.35, ee, demo_plan().human_corner)  # the grasp turned it to 2.35 rad
    assert out.yaw == out.yaw0 == 2.35 and out.yaw_rate == 0.0
    d = ee - demo_plan().human_corner
    assert out.edge_angle0 == pytest.approx(np.arctan2(d[1], d[0]))
    assert seed_yaw(s, float("nan"), ee, demo_plan().human_corner) is s
    assert seed_yaw(FollowerState(started=True), 1.0, ee, demo_plan().human_corner).yaw0 == 0.0
    kept = seed_yaw(s, 1.0, [np.nan] * 3, demo_plan().human_corner)
    assert kept.yaw == 1.0 and kept.edge_angle0 == s.edge_angle0


def test_the_first_collaborating_tick_starts_from_the_grasp_yaw():
    from drake_fold.control.mpc import MpcFollowerCore
    from drake_fold.control.presets import load_preset

    preset = load_preset("default")
    core, plan = MpcFollowerCore(preset, H), demo_plan()
    ee, hand = plan.robot_start + [0.0, 0.0, 0.02], plan.human_corner + [0.0, 0.0, 0.02]
    st = FollowerState()
    for _ in range(50):  # the plan is latched at yaw 0; the grasp then turns the gripper
        st = core.step(st, hand, np.zeros(3), plan, ee, np.zeros(3), 0.0, collaborating=False)
    for _ in range(50):
        st = core.step(st, hand, np.zeros(3), plan, ee, np.zeros(3), 2.35, collaborating=False)
    st = core.step(st, hand, np.zeros(3), plan, ee, np.zeros(3), 2.35, collaborating=True)
    # No step back to the plan-time yaw: only the rate-limited start of a turn (three ticks
    # of acceleration at most), where the plan's yaw was 2.35 rad away.
    assert abs(st.yaw - 2.35) <= 3 * preset.mpc.max_yaw_acceleration * H * H



def test_the_hand_model_puts_the_pinch_ahead_of_the_palm_along_the_hand_line():
    from drake_fold.control.mpc_core import pinch_offset

    # Hand line pointing −x (the person reaches across the table): the pinch is 5 cm further
    # along −x and 3 cm below the HandRight joint, so HandRight − pinch = (+0.05, 0, +0.03).
    np.testing.assert_allclose(pinch_offset([-0.07, 0.0, -0.02], 0.05, 0.03), [0.05, 0.0, 0.03])
    d = pinch_offset([0.03, 0.04, -0.5], 0.05, 0.03)  # only the table-plane heading counts
    np.testing.assert_allclose(d, [-0.03, -0.04, 0.03])
    assert pinch_offset([0.005, 0.01, -0.07], 0.05, 0.03) is None  # near vertical: no heading
    assert pinch_offset([np.nan, 0.0, 0.0], 0.05, 0.03) is None
    assert pinch_offset(None, 0.05, 0.03) is None


def test_with_the_hand_model_the_offset_along_the_fold_axis_is_the_pinch():
    from drake_fold.control.mpc_core import fold_geometry, grip_offset_sample

    rng = np.random.default_rng(3)
    geom = fold_geometry(demo_plan())  # fold axis −y
    pinch = geom.human_corner + [-0.012, -0.018, 0.0]  # grabbed 1-2 cm inside the corner
    u = np.array([-1.0, 0.3, 0.0]) / np.hypot(1.0, 0.3)
    hand = pinch - 0.05 * u + [0.0, 0.0, 0.03]  # the palm joint behind and above the pinch
    line = 0.07 * u - [0.0, 0.0, 0.02]
    plain = grip_offset_sample(hand, geom)
    np.testing.assert_allclose(plain, hand - geom.human_corner)
    s = grip_offset_sample(hand, geom, line, (0.05, 0.03))
    corner = hand - s  # the point the robot mirrors
    assert corner @ geom.fold_axis == pytest.approx(pinch @ geom.fold_axis)  # exact along
    assert corner[0] == pytest.approx(geom.human_corner[0])  # across: the plan's corner
    # Averaged over noisy estimates while the person waits, the offset stays that sample's.
    st = latch_plan(FollowerState(started=True), demo_plan(), hand, 0.0, 0.0, line, (0.05, 0.03))
    for _ in range(250):
        noisy = hand + rng.normal(0.0, 0.004, 3)
        st = refine_grip_offset(st, noisy, False, H, 1.0, 0.05, line + rng.normal(0, 0.003, 3),
                                (0.05, 0.03))
    assert abs((st.hand_to_corner - s) @ geom.fold_axis) < 0.002
    # Without a usable hand line the plan's corner is used, as without the model.
    np.testing.assert_allclose(grip_offset_sample(hand, geom, None, (0.05, 0.03)), plain)


def test_the_mpc_rests_on_the_grasp_before_the_fold_and_starts_there_at_rest():
    """The grasp ends with the corner raised a few centimetres above where the hand's mirror
    puts it. Before the fold the MPC solves nothing and its command is the measured grasp
    point; the fold's first ticks then leave it at the MPC's acceleration limit (no jump the
    diff-IK would chase at its Cartesian speed cap)."""
    from drake_fold.control.mpc import MpcFollowerCore
    from drake_fold.control.presets import load_preset

    preset = load_preset("default")
    core, plan = MpcFollowerCore(preset, H), demo_plan()
    hand = plan.human_corner + [0.0, 0.0, 0.02]
    st = FollowerState()
    for k in range(300):  # 1.2 s of grasp: the gripper rises 4.5 cm above the corner
        ee = plan.robot_start + [0.0, 0.0, 0.045 * k / 299]
        st = core.step(st, hand, np.zeros(3), plan, ee, np.zeros(3), 0.0, collaborating=False)
        np.testing.assert_allclose(st.p, ee)
        np.testing.assert_allclose(st.target[:3], ee)
        assert not np.any(st.v) and st.warm is None
    a = preset.mpc.max_acceleration
    for k in range(1, 26):  # 0.1 s of fold
        st = core.step(st, hand, np.zeros(3), plan, ee, np.zeros(3), 0.0, collaborating=True)
        assert np.linalg.norm(st.v) <= np.sqrt(3) * a * k * H + 1e-9
    assert np.linalg.norm(st.p - ee) <= 0.5 * np.sqrt(3) * a * (25 * H) ** 2 + 1e-9
    assert st.p[2] < ee[2]  # and it is on its way down to the reference
