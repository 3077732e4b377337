"""The MPC's hand-to-corner offset is averaged while the person waits holding their corner."""

import numpy as np
import pytest

from drake_fold.commands.bench import demo_plan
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

