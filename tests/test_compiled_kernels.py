"""The compiled (numba) kernels give the floats of the Python they replaced."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_fold import kinematics as kin
from drake_fold.control.diff_ik_core import (
    WRIST_TURN_MARGIN,
    DiffIkCore,
    grasp_kinematics,
    quaternion_to_rotation,
    rotation_error,
)
from drake_fold.control.presets import load_preset
from drake_fold.control.wrist_yaw import joint_aware_rotation_error, tool_axis_turn


def test_chain_is_the_dh_matrix_product():
    # second method: the 4×4 DH transforms multiplied out (kinematics.link_frames)
    rng = np.random.default_rng(11)
    for arm in kin.ARMS.values():
        for q in rng.uniform(-3.2, 3.2, (100, 7)):
            R, p, axes = kin.chain_arrays(q, arm)
            frames = kin.link_frames(q, arm)
            np.testing.assert_allclose(R, frames[-1][:3, :3], atol=1e-12)
            np.testing.assert_allclose(p, frames[-1][:3, 3], atol=1e-12)
            for i in range(7):
                np.testing.assert_allclose(axes[i, :3], frames[i][:3, 2], atol=1e-12)
                np.testing.assert_allclose(axes[i, 3:], frames[i][:3, 3], atol=1e-12)


def test_grasp_kinematics_match_the_reference_dh_chain():
    rng = np.random.default_rng(12)
    for q in rng.uniform(-2.5, 2.5, (50, 7)):
        R, p, J = kin.grasp_kinematics_arrays(q)
        X = kin.grasp_point_pose(q)
        np.testing.assert_allclose(R, X[:3, :3], atol=1e-12)
        np.testing.assert_allclose(p, X[:3, 3], atol=1e-12)
        np.testing.assert_allclose(J, kin.grasp_point_jacobian(q), atol=1e-12)


def _turn_by_the_rule(e, q_last, lo, hi):
    """The wrist rule stated plainly: of e, e − 2π, e + 2π the smallest |turn| ending inside
    [lo, hi]; else the least violation (then the smallest |turn|)."""
    candidates = [e, e - 2.0 * math.pi, e + 2.0 * math.pi]

    def violation(c):
        return max(lo - (q_last + c), (q_last + c) - hi, 0.0)

    inside = [c for c in candidates if violation(c) == 0.0]
    if inside:
        return min(inside, key=abs)
    return min(candidates, key=lambda c: (violation(c), abs(c)))


@pytest.mark.parametrize("seed", [0, 1])
def test_tool_axis_turn_follows_the_stated_rule(seed):
    rng = np.random.default_rng(seed)
    for _ in range(2000):
        e, q_last = rng.uniform(-math.pi, math.pi), rng.uniform(-3.1, 3.1)
        assert tool_axis_turn(e, q_last, -2.9, 2.9, 0.1) == _turn_by_the_rule(e, q_last, -2.8, 2.8)
    # the dead band: no candidate ends inside; the nearest to the range wins
    assert tool_axis_turn(3.0, 2.8, -2.8, 2.8, 0.0) == _turn_by_the_rule(3.0, 2.8, -2.8, 2.8)


def _random_rotation(rng):
    return quaternion_to_rotation(rng.normal(size=4))


def test_rotation_error_is_the_rotation_vector_including_half_turns():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(5)
    cases = [(_random_rotation(rng), _random_rotation(rng)) for _ in range(300)]
    R = _random_rotation(rng)
    for axis in np.eye(3):  # exact half turns: the axis from the diagonal
        K_ = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        cases.append((((np.eye(3) + 2 * K_ @ K_)) @ R, R))
    cases.append((R, R))  # no rotation
    for T, R in cases:
        w = rotation_error(T, R)
        assert np.linalg.norm(w) <= math.pi + 1e-12
        np.testing.assert_allclose(Rotation.from_rotvec(w).as_matrix(), T @ R.T, atol=1e-9)


def _reference_twist(core, R, p, target, twist_ff, q_last):
    """The desired twist as the Python functions compose it (feedback, wrist rule, caps)."""
    pr = core.preset
    V = np.array(twist_ff, float)
    if target is not None:
        err = rotation_error(quaternion_to_rotation(target[3:7]), R)
        if q_last is not None:
            err = joint_aware_rotation_error(err, R[:, 2], q_last, core.q_min[6],
                                             core.q_max[6], WRIST_TURN_MARGIN)
        V[:3] += pr.orientation_gain * err
        V[3:] += pr.position_gain * (target[:3] - p)
    w = np.linalg.norm(V[:3])
    if w > pr.angular_speed_limit:
        V[:3] *= pr.angular_speed_limit / w
    v = np.linalg.norm(V[3:])
    if pr.cartesian_speed_limit > 0 and v > pr.cartesian_speed_limit:
        V[3:] *= pr.cartesian_speed_limit / v
    return V


def test_desired_twist_kernel_matches_the_python_composition():
    preset = load_preset("default")
    core = DiffIkCore(preset.diff_ik, preset.period)
    rng = np.random.default_rng(9)
    for _ in range(300):
        q = rng.uniform(-2.5, 2.5, 7)
        R, p, _ = grasp_kinematics(q)
        target = np.r_[p + rng.normal(0, 0.05, 3), rng.normal(size=4)]
        ff = rng.normal(0, 0.1, 6)
        for tgt, q_last in ((target, float(q[6])), (target, None), (None, None)):
            np.testing.assert_allclose(core.desired_twist(R, p, tgt, ff, q_last),
                                       _reference_twist(core, R, p, tgt, ff, q_last),
                                       atol=1e-12)


def test_zero_quaternion_target_is_a_value_error():
    preset = load_preset("default")
    core = DiffIkCore(preset.diff_ik, preset.period)
    R, p, _ = grasp_kinematics(np.zeros(7))
    with pytest.raises(ValueError, match="no direction"):
        core.desired_twist(R, p, np.r_[p, 0.0, 0.0, 0.0, 0.0], np.zeros(6))


def test_non_finite_joints_raise_like_lapack_did():
    """A NaN joint reaches the SVD, which refuses it (the IK system then brakes)."""
    preset = load_preset("default")
    core = DiffIkCore(preset.diff_ik, preset.period)
    q = np.zeros(7)
    q[2] = np.nan
    with pytest.raises(np.linalg.LinAlgError):
        core.step(q, np.zeros(7), np.r_[0.5, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0], np.zeros(6))
