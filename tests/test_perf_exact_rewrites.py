"""Per-tick rewrites that must give exactly what the general NumPy / Python code gave.

Each test compares a fast path with the expression it replaced, bit for bit, on seeded random
inputs (and on the edge cases where the two could differ: NaN, ±inf, signed zeros).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.framework import InputPortIndex

from drake_fold.config.estimation import WrenchFilterConfig
from drake_fold.control.diff_ik import largest_difference
from drake_fold.controller_signals import (
    FOLLOWER_SOURCE,
    MODE_COLLABORATE,
    MODE_DONE,
    MODE_HOLD,
    MODE_POSE,
    TASK_SOURCE,
    TargetSelector,
    select_target,
    selected_source,
)
from drake_fold.estimation.wrench_filter import (
    WrenchFilterCore,
    _within,
    cross3,
    gravity_wrench_S,
)
from drake_fold.numerics import diagonal_linalg


def _gravity_reference(R_WS, masses, g):
    """The NumPy expression gravity_wrench_S replaced."""
    g_S = -g * R_WS[2]
    w = np.zeros(6)
    for m, c in masses:
        f = m * g_S
        w[:3] += f
        w[3:] += cross3(c, f)
    return w


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def test_gravity_wrench_is_the_numpy_expression_bit_for_bit():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        R = _random_rotation(rng)
        masses = [(float(rng.uniform(0.1, 3.0)), rng.normal(0.0, 0.1, 3))]
        if rng.random() < 0.5:
            masses.append((float(rng.uniform(0.0, 1.0)), rng.normal(0.0, 0.2, 3)))
        g = float(rng.uniform(9.7, 9.9))
        np.testing.assert_array_equal(gravity_wrench_S(R, masses, g),
                                      _gravity_reference(R, masses, g))


def test_diagonal_inverse_and_solve_are_lapacks_bit_for_bit():
    rng = np.random.default_rng(3)
    for k in range(3000):
        n = (3, 6)[k % 2]
        d = rng.uniform(1e-6, 1e3, n) * rng.choice([1e-4, 1.0, 1e4])
        S = np.diag(d)
        np.testing.assert_array_equal(diagonal_linalg.inverse(S), np.linalg.inv(S))
        y = rng.normal(size=(n, 1)) * rng.choice([1e-3, 1.0, 1e3])
        np.testing.assert_array_equal(diagonal_linalg.solve(S, y), np.linalg.solve(S, y))
        np.testing.assert_array_equal(diagonal_linalg.solve(S, y[:, 0]),
                                      np.linalg.solve(S, y[:, 0]))


def test_diagonal_shortcut_leaves_other_matrices_to_lapack():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(3, 3))
    S = A @ A.T + np.eye(3)  # symmetric positive definite, not diagonal
    np.testing.assert_array_equal(diagonal_linalg.inverse(S), np.linalg.inv(S))
    y = rng.normal(size=(3, 1))
    np.testing.assert_array_equal(diagonal_linalg.solve(S, y), np.linalg.solve(S, y))
    with pytest.raises(np.linalg.LinAlgError):  # a zero on the diagonal: singular, as LAPACK says
        diagonal_linalg.inverse(np.diag([1.0, 0.0, 2.0]))
    nan = np.diag([1.0, np.nan, 2.0])
    with np.errstate(invalid="ignore"):
        got, want = diagonal_linalg.inverse(nan), np.linalg.inv(nan)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))


def test_kalman_filters_use_the_diagonal_shortcut():
    from drake_fold.config.estimation import tracker_preset
    from drake_fold.estimation.joint_filter import JointFilter

    f = JointFilter(tracker_preset("tuned"))
    f.step(0.0, np.array([0.1, 0.2, 1.5]))
    f.step(1.0 / 30.0, np.array([0.1, 0.2, 1.5]))
    assert f.kf.inv is diagonal_linalg.inverse
    # and its innovation covariance is diagonal, so the shortcut is the one taken
    S = f.kf.H @ f.kf.P @ f.kf.H.T + f.kf.R
    assert np.count_nonzero(S - np.diag(S.diagonal())) == 0


def test_range_check_agrees_with_the_array_comparison():
    cfg = WrenchFilterConfig()
    rng = np.random.default_rng(5)
    cases = [rng.normal(0.0, 1.0, 6) * rng.choice([1.0, cfg.max_abs_force, 2 * cfg.max_abs_force])
             for _ in range(3000)]
    cases += [np.r_[cfg.max_abs_force, 0, 0, 0, 0, cfg.max_abs_torque],  # on the limits: inside
              np.r_[0, -np.nextafter(cfg.max_abs_force, np.inf), 0, 0, 0, 0]]
    for w in cases:
        expected = not (np.abs(w[:3]) > cfg.max_abs_force).any() and not (
            np.abs(w[3:]) > cfg.max_abs_torque).any()
        assert _within(w, cfg) == expected


def test_force_output_is_the_wrench_outputs_force():
    core = WrenchFilterCore(WrenchFilterConfig())
    rng = np.random.default_rng(11)
    q = np.deg2rad([10.0, -30.0, 5.0, 70.0, 0.0, -80.0, 20.0])
    np.testing.assert_array_equal(core.force_W(), np.zeros(3))  # before the tare
    for k in range(core.config.tare_samples + 40):
        core.step(0.004 * (k + 1), rng.normal(0.0, 0.3, 6) + [0, 0, -9.0, 0, 0, 0], q)
        np.testing.assert_array_equal(core.force_W(), core.wrench_W()[:3])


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


def test_selected_source_follows_the_selection_rule():
    assert selected_source(MODE_COLLABORATE) == FOLLOWER_SOURCE
    for mode in (MODE_HOLD, MODE_POSE, MODE_DONE, math.nan, math.inf, -math.inf, -1.0, 7.0):
        assert selected_source(mode) == TASK_SOURCE
    assert selected_source(MODE_COLLABORATE + 0.4) == FOLLOWER_SOURCE  # int() as before
    assert isinstance(TASK_SOURCE, InputPortIndex)


@pytest.mark.parametrize("mode", [MODE_HOLD, MODE_POSE, MODE_COLLABORATE, MODE_DONE, math.nan,
                                  math.inf, -math.inf])
def test_target_selector_diagram_passes_the_chosen_inputs(mode):
    rng = np.random.default_rng(1)
    task_t, follower_t, follower_v = rng.normal(size=7), rng.normal(size=7), rng.normal(size=6)
    selector = TargetSelector()
    ctx = selector.CreateDefaultContext()
    selector.GetInputPort("control_mode").FixValue(ctx, [mode])
    selector.GetInputPort("task_target_W").FixValue(ctx, task_t)
    selector.GetInputPort("follower_target_W").FixValue(ctx, follower_t)
    selector.GetInputPort("follower_velocity_W").FixValue(ctx, follower_v)
    rule_mode = int(mode) if np.isfinite(mode) else MODE_HOLD
    want_t, want_v = select_target(rule_mode, task_t, follower_t, follower_v)
    np.testing.assert_array_equal(selector.GetOutputPort("ee_target_W").Eval(ctx), want_t)
    np.testing.assert_array_equal(selector.GetOutputPort("ee_velocity_W").Eval(ctx), want_v)


def test_target_selector_recomputes_when_the_mode_changes():
    selector = TargetSelector()
    ctx = selector.CreateDefaultContext()
    selector.GetInputPort("task_target_W").FixValue(ctx, np.full(7, 1.0))
    selector.GetInputPort("follower_target_W").FixValue(ctx, np.full(7, 2.0))
    selector.GetInputPort("follower_velocity_W").FixValue(ctx, np.full(6, 3.0))
    port = selector.GetInputPort("control_mode")
    port.FixValue(ctx, [MODE_COLLABORATE])
    assert selector.GetOutputPort("ee_target_W").Eval(ctx)[0] == 2.0
    port.FixValue(ctx, [MODE_HOLD])
    assert selector.GetOutputPort("ee_target_W").Eval(ctx)[0] == 1.0
    np.testing.assert_array_equal(selector.GetOutputPort("ee_velocity_W").Eval(ctx), np.zeros(6))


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


def test_stopping_box_is_the_array_expression_bit_for_bit():
    from drake_fold.control.mpc_qp import stopping_box

    rng = np.random.default_rng(17)
    box_lo, box_hi = np.array([0.3, -0.45, 0.215]), np.array([0.95, 0.45, 0.7])
    two_a = 3.0
    for k in range(3000):
        p0 = rng.uniform(0.0, 1.0, 3) * (box_hi - box_lo) * 1.4 + box_lo - 0.2 * (box_hi - box_lo)
        v0 = rng.normal(0.0, 0.3, 3)
        if k % 40 == 0:
            p0[rng.integers(3)] = np.nan
        d_stop = v0 * v0 / two_a
        want_lo = np.minimum(box_lo, p0 - np.where(v0 < 0.0, d_stop, 0.0))
        want_hi = np.maximum(box_hi, p0 + np.where(v0 > 0.0, d_stop, 0.0))
        lo, hi = stopping_box(p0.tolist(), v0.tolist(), box_lo.tolist(), box_hi.tolist(), two_a)
        np.testing.assert_array_equal(np.array(lo), want_lo)
        np.testing.assert_array_equal(np.array(hi), want_hi)


def test_float_min_max_propagate_nan_like_numpy():
    from drake_fold.numerics import compiled

    values = [-1.0, 0.0, 2.5, np.inf, -np.inf, np.nan]
    for a in values:
        for b in values:
            for fast, ref in ((compiled.fmin, np.minimum), (compiled.fmax, np.maximum)):
                got, want = fast(a, b), float(ref(a, b))
                assert (math.isnan(got) and math.isnan(want)) or got == want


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


def test_acceleration_estimator_is_the_array_recursion_bit_for_bit():
    from drake_fold.estimation.wrench_filter import PointAccelerationEstimator, second_difference

    rng = np.random.default_rng(23)
    est = PointAccelerationEstimator(cutoff_hz=8.0, max_accel=50.0)
    t, samples = 0.0, []
    stage1, accel = np.zeros(3), np.zeros(3)
    for k in range(3000):
        t += 0.004 if k % 97 else 0.006  # mostly one period, now and then a late sample
        p = np.array([0.5, 0.1, 0.3]) + 0.05 * np.sin(np.array([1.0, 1.3, 0.7]) * t) \
            + rng.normal(0.0, 1e-6, 3)
        if k == 1500:
            p = p + 0.5  # a jump: a raw value beyond max_accel is held, not fed in
        got = est.update(t, p)
        samples = (samples + [(t, p.copy())])[-3:]
        if len(samples) == 3:
            (t0, p0), (t1, p1), (t2, p2) = samples
            raw = second_difference(p0, p1, p2, t1 - t0, t2 - t1)
            np.testing.assert_array_equal(est.raw, raw)
            if np.linalg.norm(raw) <= 50.0:
                alpha = 1.0 - np.exp(-2.0 * np.pi * 8.0 * (t2 - t1))
                stage1 = stage1 + alpha * (raw - stage1)
                accel = accel + alpha * (stage1 - accel)
        np.testing.assert_array_equal(got, accel)
    assert est.held > 0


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
