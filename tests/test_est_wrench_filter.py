"""WrenchFilter: tare, gravity compensation over arm poses, smoothing, world rotation."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_fold.config.estimation import WrenchFilterConfig, wrench_preset
from drake_fold.estimation.wrench_filter import (
    PointAccelerationEstimator,
    WrenchFilter,
    WrenchFilterCore,
    _within,
    cross3,
    gravity_wrench_S,
    inertial_wrench_S,
    second_difference,
    sensor_pose,
    sensor_rotation,
)

Q_A = np.deg2rad([0.0, 35.0, 0.0, -85.0, 0.0, 60.0, 0.0])
Q_B = np.deg2rad([40.0, 60.0, -20.0, -60.0, 30.0, -45.0, 80.0])
BIAS = np.array([-5.05, -4.9, -11.35, -0.057, 0.114, -0.114])  # the seed's ATI capture baseline


def reading(q, contact_W=(0.0, 0.0, 0.0), mass=0.85, com=(0, 0, 0.06), held=0.0, rng=None):
    R = sensor_rotation(q)
    masses = [(mass, np.array(com))] + ([(held, np.array([0, 0, 0.16]))] if held else [])
    w = gravity_wrench_S(R, masses, 9.81) + BIAS
    w[:3] += R.T @ np.asarray(contact_W, float)
    if rng is not None:
        w += np.concatenate([rng.normal(0, 0.2, 3), rng.normal(0, 0.01, 3)])
    return w


def test_gravity_wrench_hanging_tool():
    w = gravity_wrench_S(np.eye(3), [(1.0, np.array([0.1, 0, 0]))], 9.81)
    np.testing.assert_allclose(w[:3], [0, 0, -9.81])
    np.testing.assert_allclose(w[3:], [0, 0.981, 0])  # r × f with r = x, f = −z → +y


def test_compensation_across_poses_and_contact_in_world():
    rng = np.random.default_rng(0)
    core = WrenchFilterCore(WrenchFilterConfig(tare_samples=50))
    t = 0.0
    for _ in range(50):
        t += 0.002
        core.step(t, reading(Q_A, rng=rng), Q_A)
    assert core.tared
    np.testing.assert_allclose(core.bias, BIAS, atol=0.12)  # 0.2 N noise, 50 samples
    # Move to another pose: without contact the compensated force stays near zero.
    for _ in range(500):
        t += 0.002
        core.step(t, reading(Q_B, rng=rng), Q_B)
    assert np.linalg.norm(core.wrench_W()[:3]) < 0.25  # tare error + smoothed 0.2 N noise
    # A person pulls with 5 N along world +x; the filter reports it in the world frame.
    for _ in range(500):
        t += 0.002
        core.step(t, reading(Q_B, contact_W=np.array([5.0, 0, 0]), rng=rng), Q_B)
    np.testing.assert_allclose(core.wrench_W()[:3], [5.0, 0, 0], atol=0.25)
    # Smoothing: noise std 0.2 N in, much less out.
    samples = []
    for _ in range(300):
        t += 0.002
        core.step(t, reading(Q_B, contact_W=np.array([5.0, 0, 0]), rng=rng), Q_B)
        samples.append(core.wrench_W()[0])
    assert np.std(samples) < 0.1


def test_held_cloth_mass_and_bad_samples():
    core = WrenchFilterCore(WrenchFilterConfig(tare_samples=5, smoothing=False))
    for k in range(5):
        core.step(k * 0.01, reading(Q_A), Q_A)
    core.step(0.1, reading(Q_A, held=0.2), Q_A, held_mass=0.2)
    assert np.linalg.norm(core.wrench_W()) < 1e-9
    core.step(0.11, reading(Q_A, held=0.2), Q_A, held_mass=0.0)
    assert core.wrench_W()[2] == pytest.approx(-0.2 * 9.81, abs=1e-6)  # weight along world −z
    before = core.wrench_W().copy()
    assert not core.step(0.12, np.full(6, np.nan), Q_A)
    assert not core.step(0.13, np.array([80.0, 0, 0, 0, 0, 0]), Q_A)  # beyond 65 N
    np.testing.assert_allclose(core.wrench_W(), before)


def test_original_preset_is_much_slower():
    rng = np.random.default_rng(1)
    fast, slow = WrenchFilterCore(wrench_preset("tuned")), WrenchFilterCore(wrench_preset("original"))
    t = 0.0
    for k in range(300):
        t += 0.002
        contact = np.array([0, 0, -5.0]) if k >= 100 else np.zeros(3)
        for c in (fast, slow):
            c.step(t, reading(Q_A, contact_W=contact, rng=rng), Q_A)
    assert fast.wrench_W()[2] == pytest.approx(-5.0, abs=0.5)
    assert abs(slow.wrench_W()[2]) < 1.0


def test_leaf_system_ports_and_step():
    builder = DiagramBuilder()
    wf = builder.AddSystem(WrenchFilter(WrenchFilterConfig(tare_samples=10), period=0.002))
    w = builder.AddSystem(ConstantVectorSource(reading(Q_A)))
    q = builder.AddSystem(ConstantVectorSource(Q_A))
    builder.Connect(w.get_output_port(), wf.get_input_port(0))
    builder.Connect(q.get_output_port(), wf.get_input_port(1))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.1)
    ctx = wf.GetMyContextFromRoot(sim.get_context())
    assert wf.get_output("tared").Eval(ctx)[0] == 1.0
    assert np.linalg.norm(wf.get_output("wrench_W").Eval(ctx)) < 1e-6
    assert wf.get_output("contact_force_step").Eval(ctx)[0] < 1e-6
    assert wf.get_output("force_W").Eval(ctx).shape == (3,)


# --- inertial compensation -------------------------------------------------------------------

TOOL_COM_S = np.array([0.0, 0.0, 0.06])


def test_second_difference_is_exact_for_constant_acceleration_with_uneven_steps():
    a = np.array([0.3, -1.2, 2.5])
    p = lambda t: np.array([0.1, 0.2, 0.3]) + np.array([0.5, 0, -0.1]) * t + 0.5 * a * t * t  # noqa: E731
    np.testing.assert_allclose(second_difference(p(0.0), p(0.004), p(0.010), 0.004, 0.006), a,
                               atol=1e-9)


def test_inertial_wrench_reads_like_extra_weight_when_accelerating_up():
    R = sensor_rotation(Q_B)
    up = inertial_wrench_S(R, 1.0, TOOL_COM_S, np.array([0.0, 0.0, 2.0]))
    heavier = gravity_wrench_S(R, [(1.0, TOOL_COM_S)], 9.81 + 2.0)
    np.testing.assert_allclose(up + gravity_wrench_S(R, [(1.0, TOOL_COM_S)], 9.81), heavier,
                               atol=1e-12)


def test_acceleration_estimator_tracks_a_sine_and_holds_over_a_jump():
    est = PointAccelerationEstimator(cutoff_hz=25.0, max_accel=20.0)
    w, amp, dt = 2 * np.pi * 1.0, 0.1, 0.004  # 1 Hz, 10 cm: peak 3.95 m/s²
    errors = []
    for k in range(1000):
        t = k * dt
        a = est.update(t, np.array([amp * np.sin(w * t), 0.0, 0.0]))
        if t > 1.0:
            errors.append(a[0] + amp * w * w * np.sin(w * t))
    # Two 25 Hz lags delay a 1 Hz signal by ≈ 13 ms (2π·1 Hz·13 ms ≈ 8 % of 3.95 m/s²).
    assert 0.2 < np.max(np.abs(errors)) < 0.45
    before = est.accel.copy()
    est.update(1000 * dt, np.array([0.5, 0.0, 0.0]))  # a 45 cm jump in one sample
    np.testing.assert_allclose(est.accel, before)
    assert est.held == 1
    with pytest.raises(ValueError):
        PointAccelerationEstimator(0.0, 20.0)


def _com_W(q):
    R, p = sensor_pose(q)
    return p + R @ TOOL_COM_S


def _swing(t):
    """Joints swinging the tool at 0.7 Hz through a wide arc (peak COM acceleration ≈ 3 m/s²)."""
    return Q_B + np.deg2rad([10.0, 6.0, 0.0, 8.0, 0.0, 12.0, 0.0]) * np.sin(2 * np.pi * 0.7 * t)


def _accelerating_reading(t, h=1e-4):
    q = _swing(t)
    a_W = (_com_W(_swing(t + h)) - 2 * _com_W(q) + _com_W(_swing(t - h))) / (h * h)
    R = sensor_rotation(q)
    w = gravity_wrench_S(R, [(1.0, TOOL_COM_S)], 9.81) + BIAS
    return q, w + inertial_wrench_S(R, 1.0, TOOL_COM_S, a_W), a_W


@pytest.mark.parametrize("compensate", [True, False])
def test_swinging_tool_without_contact_reads_near_zero_only_with_compensation(compensate):
    cfg = WrenchFilterConfig(tool_mass=1.0, tool_com_S=list(TOOL_COM_S), tare_samples=10,
                             inertial_compensation=compensate)
    core = WrenchFilterCore(cfg)
    for k in range(10):  # tare at rest at the swing's centre
        core.step(k * 0.004, reading(Q_B, mass=1.0), Q_B)
    peak_a, peak_f, peak_tau = 0.0, 0.0, 0.0
    for k in range(1, 1500):
        t = k * 0.004
        q, w, a_W = _accelerating_reading(t)
        assert core.step(0.04 + t, w, q)
        if t > 1.0:
            peak_a = max(peak_a, float(np.linalg.norm(a_W)))
            peak_f = max(peak_f, float(np.linalg.norm(core.wrench_W()[:3])))
            peak_tau = max(peak_tau, float(np.linalg.norm(core.wrench_W()[3:])))
    assert 2.0 < peak_a < 5.0
    if compensate:
        assert peak_f < 0.1 * peak_a  # lag of the low-pass and the Kalman only
        assert peak_tau < 0.15 * 0.06 * peak_a
    else:
        assert peak_f > 0.7 * peak_a  # the tool's m·a (m = 1 kg) shows up as contact force


def test_compensated_contact_force_while_swinging():
    cfg = WrenchFilterConfig(tool_mass=1.0, tool_com_S=list(TOOL_COM_S), tare_samples=10)
    core = WrenchFilterCore(cfg)
    for k in range(10):
        core.step(k * 0.004, reading(Q_B, mass=1.0), Q_B)
    pull_W = np.array([0.0, 0.25, -0.1])  # a held corner's pull, ≈ 0.27 N
    errors = []
    for k in range(1, 1500):
        t = k * 0.004
        q, w, _ = _accelerating_reading(t)
        w[:3] += sensor_rotation(q).T @ pull_W
        core.step(0.04 + t, w, q)
        if t > 1.0:
            errors.append(np.linalg.norm(core.wrench_W()[:3] - pull_W))
    # The low-pass lag (≈ 13 ms at 0.7 Hz: 6 % of ≈ 3.7 m/s²) is what is left.
    assert np.mean(errors) < 0.2 and np.max(errors) < 0.3


def test_cross3_equals_numpy_cross():
    rng = np.random.default_rng(6)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(cross3(a, b), np.cross(a, b), rtol=1e-14, atol=1e-15)


def _filter_run(samples, times, q):
    core = WrenchFilterCore(WrenchFilterConfig())
    out = []
    for t, w in zip(times, samples, strict=True):
        core.step(t, w, q)
        out.append(core.wrench_W())
    return core, np.array(out)


def test_steady_state_filter_equals_the_full_filter_and_leaves_it_after_a_gap(monkeypatch):
    """Once the covariance has converged at the sample period, filterpy's steady-state
    predict/update gives the full filter's estimates; a skipped sample (another period) runs
    the full filter again, and it converges again."""
    import drake_fold.estimation.wrench_filter as wf

    rng = np.random.default_rng(21)
    n = 3000
    times = np.cumsum(np.where(np.arange(n) % 700 == 350, 0.008, 0.004))
    samples = [reading(Q_A, contact_W=(0.0, 2.0 if i > 1500 else 0.0, 0.0), rng=rng)
               for i in range(n)]
    steady, a = _filter_run(samples, times, Q_A)
    assert steady._steady_dt == pytest.approx(0.004)  # converged again after the last gap
    monkeypatch.setattr(wf, "STEADY_COVARIANCE_TOLERANCE", -1.0)  # never counts as converged
    full, b = _filter_run(samples, times, Q_A)
    assert np.isnan(full._steady_dt)
    np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-9)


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
