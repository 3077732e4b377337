"""Joint 7 turns the free way round when the shortest turn would run it into its limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_fold.control.diff_ik_core import grasp_kinematics, rotation_error
from drake_fold.control.wrist_yaw import joint_aware_rotation_error, tool_axis_turn
from drake_fold.kinematics import Q_MAX, Q_MIN

LIM = math.radians(170.0)
MARGIN = math.radians(10.0)


def test_shortest_turn_kept_when_it_stays_inside_the_limits():
    assert tool_axis_turn(0.5, 0.0, -LIM, LIM, MARGIN) == pytest.approx(0.5)
    assert tool_axis_turn(-3.0, 1.0, -LIM, LIM, MARGIN) == pytest.approx(-3.0)


def test_long_way_round_when_the_short_way_hits_the_limit():
    # At −44° with the target half a turn away, the short way (−180°) would end at −224°.
    q7 = math.radians(-44.0)
    turn = tool_axis_turn(-math.pi + 1e-3, q7, -LIM, LIM, MARGIN)
    assert turn == pytest.approx(math.pi + 1e-3)
    assert -LIM + MARGIN <= q7 + turn <= LIM - MARGIN


def test_dead_band_target_stops_nearest_the_allowed_range():
    # Target at +175° (in the ±170° dead band) from 150°: the short way ends past the limit; the
    # long way (−335°) would too; the short one violates least.
    q7 = math.radians(150.0)
    turn = tool_axis_turn(math.radians(25.0), q7, -LIM, LIM, MARGIN)
    assert turn == pytest.approx(math.radians(25.0))


def test_error_vector_changes_only_about_the_tool_axis():
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.uniform(Q_MIN * 0.9, Q_MAX * 0.9)
        R, _, _ = grasp_kinematics(q)
        z = R[:, 2]
        q_t = q.copy()
        q_t[6] = rng.uniform(-math.pi, math.pi) + q[6]
        R_t, _, _ = grasp_kinematics(q_t)
        e = rotation_error(R_t, R)
        out = joint_aware_rotation_error(e, z, q[6], Q_MIN[6], Q_MAX[6], MARGIN)
        # Only the part about z differs, by 0 or ±2π, and the turn it asks of joint 7 is allowed
        # whenever an allowed one exists.
        d = out - e
        assert np.linalg.norm(d - (d @ z) * z) < 1e-9
        assert min(abs(d @ z), abs(abs(d @ z) - 2 * math.pi)) < 1e-9
        end = q[6] + out @ z
        wanted = q_t[6]
        reachable = any(Q_MIN[6] + MARGIN <= wanted + k * 2 * math.pi <= Q_MAX[6] - MARGIN
                        for k in (-1, 0, 1))
        if reachable:
            assert Q_MIN[6] + MARGIN - 1e-9 <= end <= Q_MAX[6] - MARGIN + 1e-9


def _drive(core, q0, target, seconds):
    q, v = q0.copy(), np.zeros(7)
    for _ in range(int(seconds / core.h)):
        q, v, _ = core.step(q, v, target, np.zeros(6))
    R, p, _ = grasp_kinematics(q)
    from drake_fold.control.diff_ik_core import quaternion_to_rotation
    ang = float(np.linalg.norm(rotation_error(quaternion_to_rotation(target[3:7]), R)))
    return q, float(np.linalg.norm(p - target[:3])), ang


def test_diff_ik_turns_the_wrist_the_free_way_to_a_half_turn_yaw():
    """Closed-loop seed 7's fold-2 approach: the gripper points down at yaw −135° with joint 7 at
    −44°, the next grasp wants yaw +45°. The shortest turn drove joint 7 into −167° and the arm
    never arrived (approach timeout); turning the free way it arrives."""
    from drake_fold.control.diff_ik_core import DiffIkCore
    from drake_fold.control.grasp_core import down_quaternion_wxyz
    from drake_fold.control.presets import load_preset

    preset = load_preset("default")
    q0 = np.radians([-4.0, -16.0, 6.0, 70.0, -2.0, -94.0, -44.0])
    target = np.r_[0.388, -0.232, 0.417, down_quaternion_wxyz(math.radians(45.0))]
    core = DiffIkCore(preset.diff_ik, preset.period)
    q, pos_err, ang_err = _drive(core, q0, target, 8.0)
    assert pos_err < 0.005 and ang_err < math.radians(2.0), (pos_err, math.degrees(ang_err))
    assert Q_MIN[6] + MARGIN < q[6] < Q_MAX[6] - MARGIN

    shortest = DiffIkCore(preset.diff_ik, preset.period)
    shortest.joint_aware_wrist = False  # the shortest turn, as the IK took before
    _, pos_err, ang_err = _drive(shortest, q0, target, 8.0)
    assert pos_err > 0.02 or ang_err > math.radians(10.0)  # what the loop did before
