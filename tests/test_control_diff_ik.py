"""QP differential IK: exact feasible twists, limits never left, bounded at singularities."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_fold import kinematics as kin
from drake_fold.control.diff_ik import largest_difference
from drake_fold.control.diff_ik_core import (
    STATUS_BAD_INPUT,
    STATUS_OK,
    DiffIkCore,
    braking_velocity_bound,
    grasp_kinematics,
    quaternion_to_rotation,
    rotation_error,
)
from drake_fold.control.presets import load_preset

H = 0.002
Q_FRONT = np.deg2rad([0.0, -35.0, 0.0, 85.0, 0.0, -60.0, 0.0])


@pytest.fixture(scope="module")
def preset():
    return load_preset("default").diff_ik


def test_scalar_kinematics_equal_the_reference_dh_chain():
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(kin.Q_MIN, kin.Q_MAX)
        R, p, J = grasp_kinematics(q)
        X = kin.grasp_point_pose(q)
        np.testing.assert_allclose(R, X[:3, :3], atol=1e-12)
        np.testing.assert_allclose(p, X[:3, 3], atol=1e-12)
        np.testing.assert_allclose(J, kin.grasp_point_jacobian(q), atol=1e-12)


def test_scalar_flange_pose_equals_the_dh_chain():
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(kin.Q_MIN, kin.Q_MAX)
        R, p = kin.flange_pose(q)
        X = kin.forward_kinematics(q)
        np.testing.assert_allclose(R, X[:3, :3], atol=1e-12)
        np.testing.assert_allclose(p, X[:3, 3], atol=1e-12)


def test_rotation_error_recovers_rotation_vectors():
    rng = np.random.default_rng(2)
    for _ in range(20):
        w = rng.normal(size=3)
        w *= rng.uniform(0.01, 3.1) / np.linalg.norm(w)
        c, s = np.cos(np.linalg.norm(w)), np.sin(np.linalg.norm(w))
        n = w / np.linalg.norm(w)
        K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
        R_delta = np.eye(3) + s * K + (1 - c) * K @ K
        R = quaternion_to_rotation([0.3, 0.1, -0.5, 0.7])
        np.testing.assert_allclose(rotation_error(R_delta @ R, R), w, atol=1e-9)


def test_feasible_twist_is_reproduced_exactly(preset):
    core = DiffIkCore(preset, H)
    _, _, J = grasp_kinematics(Q_FRONT)
    V = np.array([0.05, -0.02, 0.1, 0.05, 0.02, -0.01])
    v_star = np.linalg.lstsq(J, V, rcond=None)[0]
    v, status = core.solve_velocity(Q_FRONT, v_star, J, V)
    assert status == STATUS_OK
    np.testing.assert_allclose(J @ v, V, atol=1e-6)


def test_nullspace_posture_term_does_not_disturb_the_task(preset):
    core = DiffIkCore(preset, H)
    q = Q_FRONT + np.deg2rad([20, 5, 25, -5, 10, 5, -10])
    _, _, J = grasp_kinematics(q)
    V = np.array([0.0, 0.0, 0.0, 0.03, 0.0, 0.0])
    v0 = np.linalg.lstsq(J, V, rcond=None)[0]
    v, _ = core.solve_velocity(q, v0, J, V)
    np.testing.assert_allclose(J @ v, V, atol=1e-6)
    # ... while it moves toward the nominal posture in the nullspace
    assert np.dot(v - v0, core.q_nominal - q) > 0.0


def test_braking_bound_never_overshoots():
    a, h = np.array([5.0]), H
    d = np.array([0.01])
    v = braking_velocity_bound(d, a, h)
    q, dist = 0.0, d[0]
    while v[0] > 0:
        q += h * v[0]
        v = np.minimum(v - a * h, braking_velocity_bound(np.array([dist - q]), a, h))
    assert q <= dist + 1e-12


@pytest.mark.parametrize("seed", [0, 1])
def test_random_targets_never_leave_position_velocity_or_acceleration_limits(preset, seed):
    """10 000 seeded random targets (5000 per seed), changed every 20 ticks."""
    rng = np.random.default_rng(seed)
    core = DiffIkCore(preset, H)
    q = rng.uniform(core.q_min, core.q_max) * 0.5
    v = np.zeros(7)
    tol = 1e-9
    for _ in range(5000 // 20):
        q_goal = rng.uniform(kin.Q_MIN, kin.Q_MAX)
        R, p, _ = grasp_kinematics(q_goal)
        quat = _quat_from_rotation(R)
        target = np.r_[p + rng.normal(0, 0.2, 3), quat]
        twist = rng.normal(0, 0.5, 6)
        for _ in range(20):
            q_next, v_next, status = core.step(q, v, target, twist)
            assert status in (0, 1, 2)
            assert np.all(q_next >= core.q_min - tol) and np.all(q_next <= core.q_max + tol)
            assert np.all(np.abs(v_next) <= core.v_max + tol)
            assert np.all(np.abs(v_next - v) <= core.a_max * H + tol)
            np.testing.assert_allclose((q_next - q) / H, v_next, atol=1e-9)
            q, v = q_next, v_next


def test_singular_pose_gives_bounded_velocities(preset):
    core = DiffIkCore(preset, H)
    q = np.zeros(7)  # fully stretched, straight up
    _, _, J = grasp_kinematics(q)
    assert np.linalg.svd(J, compute_uv=False)[-1] < 1e-9
    v = np.zeros(7)
    for V in (np.array([0, 0, 0, 0.2, 0, 0]), np.array([0, 0, 0, 0, 0, 0.2]),
              np.array([0.5, 0.5, 0, 0.1, 0.1, 0.1])):
        for _ in range(200):
            q, v, status = core.step(q, v, None, V)
            assert np.all(np.isfinite(v))
            assert np.all(np.abs(v) <= core.v_max + 1e-9)
    # pushing further up (infeasible at the stretched pose) does not blow up
    assert np.max(np.abs(v)) < 2.0


def test_nan_target_brakes(preset):
    core = DiffIkCore(preset, H)
    v = np.full(7, 0.3)
    q1, v1, status = core.step(Q_FRONT, v, np.full(7, np.nan), np.zeros(6))
    assert status == STATUS_BAD_INPUT
    assert np.all(np.abs(v1) < np.abs(v))
    assert np.all(np.abs(v1 - v) <= core.a_max * H + 1e-12)


def test_system_reaches_a_pose_target_and_holds_orientation():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_fold.control.diff_ik import DifferentialIK

    builder = DiagramBuilder()
    ik = builder.AddSystem(DifferentialIK(load_preset("default")))
    R, p, _ = grasp_kinematics(Q_FRONT)
    target = np.r_[p + [0.05, 0.05, 0.05], _quat_from_rotation(R)]
    src = builder.AddSystem(ConstantVectorSource(target))
    meas = builder.AddSystem(ConstantVectorSource(Q_FRONT))
    builder.Connect(src.get_output_port(), ik.GetInputPort("ee_target_W"))
    builder.Connect(meas.get_output_port(), ik.GetInputPort("q_measured"))
    sim = Simulator(builder.Build())
    sim.Initialize()
    sim.AdvanceTo(1.5)
    ctx = ik.GetMyContextFromRoot(sim.get_context())
    R2, p2, _ = grasp_kinematics(ik.GetOutputPort("q_command").Eval(ctx))
    np.testing.assert_allclose(p2, target[:3], atol=1e-4)
    np.testing.assert_allclose(R2, R, atol=1e-4)
    assert ik.GetOutputPort("diff_ik_status").Eval(ctx)[0] == 0


def _quat_from_rotation(R):
    w = np.sqrt(max(1e-12, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    if w > 1e-3:
        return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                         (R[1, 0] - R[0, 1]) / (4 * w)])
    from pydrake.math import RotationMatrix
    return RotationMatrix(R).ToQuaternion().wxyz()


@pytest.mark.parametrize("seed", range(3))
def test_largest_difference_is_the_array_maximum(seed):
    rng = np.random.default_rng(seed)
    for _ in range(2000):
        a, b = rng.normal(size=7), rng.normal(size=7)
        if rng.random() < 0.2:
            a[rng.integers(7)] = rng.choice([np.nan, np.inf, -np.inf])
        expected = np.abs(a - b).max()
        got = largest_difference(a.tolist(), b.tolist())
        assert (math.isnan(got) and math.isnan(expected)) or got == expected


def _velocity_box_reference(core, q, v_prev):
    """The array expression DiffIkCore.velocity_box replaced."""
    from drake_fold.control.diff_ik_core import braking_velocity_bound

    room = np.concatenate((core.q_max - q, q - core.q_min))
    brake = braking_velocity_bound(room, np.r_[core.a_max, core.a_max], core.h)
    hi = np.minimum(np.minimum(core.v_max, v_prev + core._a_h), brake[:7])
    lo = np.maximum(np.maximum(-core.v_max, v_prev - core._a_h), -brake[7:])
    bad = lo > hi
    if bad.any():
        mid = np.clip(v_prev, -core.v_max, core.v_max)
        lo = np.where(bad, np.minimum(mid, hi), lo)
        hi = np.where(bad, np.maximum(mid, lo), hi)
    return lo, hi


def test_velocity_box_is_the_array_expression_bit_for_bit():
    from drake_fold.control.diff_ik_core import DiffIkCore
    from drake_fold.control.presets import load_preset

    preset = load_preset("default")
    core = DiffIkCore(preset.diff_ik, preset.period)
    rng = np.random.default_rng(13)
    span = core.q_max - core.q_min
    for k in range(3000):
        # inside, near and beyond the (margined) limits; fast and slow previous velocities
        q = core.q_min + rng.uniform(-0.05, 1.05, 7) * span
        v = rng.normal(0.0, 1.0, 7) * rng.choice([0.01, 1.0, 3.0])
        if k % 50 == 0:
            v[rng.integers(7)] = np.nan
        with np.errstate(invalid="ignore"):
            want = _velocity_box_reference(core, q, v)
        got = core.velocity_box(q, v)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)


def test_kinematics_view_is_read_only_and_equal_to_the_copies():
    from drake_fold.control.diff_ik_core import grasp_kinematics, grasp_kinematics_view

    q = np.deg2rad([5.0, -25.0, 10.0, 75.0, -5.0, -70.0, 30.0])
    views, copies = grasp_kinematics_view(q), grasp_kinematics(q)
    for view, copy in zip(views, copies, strict=True):
        np.testing.assert_array_equal(view, copy)
        assert not view.flags.writeable and copy.flags.writeable
        with pytest.raises(ValueError):
            view[0] = 1.0
    copies[0][0, 0] = 42.0  # a caller's copy is its own
    assert grasp_kinematics_view(q)[0][0, 0] != 42.0
