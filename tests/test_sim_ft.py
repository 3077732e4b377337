"""Simulated ATI F/T: fitted noise, quantisation, bias, rate and bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import TEST_DATA, shared_data
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from drake_fold.config.sensors import FtSensorConfig
from drake_fold.sim.ft_sim import SimulatedFtSensor, ft_sample, quantise, run_bias
from drake_fold.sim.sensor_fit import fit_ati_noise, parse_ati_ascii

ATI_PIECE = TEST_DATA / "ati" / "ati_serial_ascii_capture_first1000.txt"
WRENCH = np.array([1.234, -0.5, 7.77, 0.0123, -0.031, 0.2])


def _run(cfg: FtSensorConfig, wrench, T: float, seed: int = 0):
    builder = DiagramBuilder()
    ft = builder.AddSystem(SimulatedFtSensor(cfg, seed))
    src = builder.AddSystem(ConstantVectorSource(np.asarray(wrench, float)))
    builder.Connect(src.get_output_port(), ft.GetInputPort("wrench_true"))
    log = builder.AddSystem(VectorLogSink(6, publish_period=1.0 / cfg.rate))
    builder.Connect(ft.GetOutputPort("wrench_measured"), log.get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(T)
    data = log.FindLog(sim.get_context()).data().T
    return data, ft, ft.GetMyContextFromRoot(sim.get_context())


def test_quantisation_steps():
    counts = np.array([20.0] * 3 + [333.33] * 3)
    q = quantise(WRENCH, counts)
    np.testing.assert_allclose(q * counts, np.round(q * counts), atol=1e-9)
    assert np.all(np.abs(q - WRENCH) <= 0.5 / counts + 1e-12)


def test_noise_statistics_and_quantisation_in_a_diagram():
    cfg = FtSensorConfig(rate=500.0, force_noise_std=[0.2, 0.3, 0.5],
                         torque_noise_std=[0.01, 0.02, 0.03])
    data, _, _ = _run(cfg, WRENCH, 8.0)  # 4000 samples
    assert len(data) >= 3999
    counts = np.array([20.0] * 3 + [333.33] * 3)
    np.testing.assert_allclose(data * counts, np.round(data * counts), atol=1e-6)
    std = np.std(data[1:], axis=0)
    expect = np.sqrt(np.array([0.2, 0.3, 0.5, 0.01, 0.02, 0.03]) ** 2 + 1 / (12 * counts**2))
    np.testing.assert_allclose(std, expect, rtol=0.06)
    assert np.all(np.abs(np.mean(data[1:], axis=0) - WRENCH) < 4 * expect / np.sqrt(len(data)))


def _default_spread_counts(n_offsets: int = 16, n: int = 1000) -> np.ndarray:
    """RMS over sub-count offsets of the per-axis spread [counts] of the default sensor."""
    cfg = FtSensorConfig()
    counts = np.array([20.0] * 3 + [333.33] * 3)
    std = np.array(list(cfg.force_noise_std) + list(cfg.torque_noise_std))
    var = []
    for j in range(n_offsets):
        w = (j + 0.5) / n_offsets / counts
        rng = np.random.default_rng(j)
        x = np.array([ft_sample(w, np.zeros(6), std, counts, rng) for _ in range(n)]) * counts
        var.append(np.var(x, axis=0))
    return np.sqrt(np.mean(var, axis=0))


def test_fitted_default_noise_reproduces_the_capture_spread():
    spread = _default_spread_counts()
    fit = fit_ati_noise(shared_data("seed_cell/ati_serial_ascii_capture.txt"))
    np.testing.assert_allclose(spread, fit.std_counts, rtol=0.1)
    piece = fit_ati_noise(ATI_PIECE)  # the committed first 1000 records: same order
    np.testing.assert_allclose(spread, piece.std_counts, rtol=0.35)


def test_rate_is_zero_order_hold():
    cfg = FtSensorConfig(rate=100.0)
    builder = DiagramBuilder()
    ft = builder.AddSystem(SimulatedFtSensor(cfg, 0))
    src = builder.AddSystem(ConstantVectorSource(WRENCH))
    builder.Connect(src.get_output_port(), ft.GetInputPort("wrench_true"))
    sim = Simulator(builder.Build())
    ctx = ft.GetMyContextFromRoot(sim.get_mutable_context())
    values = []
    for t in np.arange(0.0, 0.1, 0.001):
        sim.AdvanceTo(t)
        values.append(ft.GetOutputPort("wrench_measured").Eval(ctx).copy())
    changes = np.sum(np.any(np.diff(np.array(values), axis=0) != 0, axis=1))
    assert 5 <= changes <= 10  # at most one new value per 10 ms


def test_bias_constant_and_seeded():
    cfg = FtSensorConfig(bias=[1.0, 0, 0, 0, 0, 0.05], bias_random_std=[0.5] * 3 + [0.0] * 3)
    b0, b0_again, b1 = run_bias(cfg, 0), run_bias(cfg, 0), run_bias(cfg, 1)
    np.testing.assert_array_equal(b0, b0_again)
    assert not np.allclose(b0, b1)
    assert b0[5] == pytest.approx(0.05)
    cfg0 = dataclasses.replace(cfg, force_noise_std=[0.0] * 3, torque_noise_std=[0.0] * 3)
    data, _, _ = _run(cfg0, WRENCH, 0.05)
    np.testing.assert_allclose(data[-1], quantise(WRENCH + run_bias(cfg0, 0),
                                                  np.array([20.0] * 3 + [333.33] * 3)))


def test_bad_wrench_holds_the_reading():
    with pytest.raises(ValueError, match="finite"):
        ft_sample(np.full(6, np.nan), np.zeros(6), np.zeros(6), np.ones(6),
                  np.random.default_rng(0))
    data, ft, ctx = _run(FtSensorConfig(), [np.nan] * 6, 0.1)
    assert np.all(np.isfinite(data))
    assert ft.num_rejected(ctx) >= 49


def test_bad_wrench_holds_the_reading_of_a_sensor_computing_on_read():
    """A wrench that turns NaN at 50 ms: the reading stays the last finite one (read at 48 ms),
    and each read of the NaN wrench (every 4 ms) is counted."""
    from pydrake.systems.primitives import ZeroOrderHold

    cfg = FtSensorConfig(rate=500.0)
    builder = DiagramBuilder()
    ft = builder.AddSystem(SimulatedFtSensor(cfg, 1, read_period=0.004, compute_on_read=True))
    src = builder.AddSystem(ConstantVectorSource(WRENCH))
    builder.Connect(src.get_output_port(), ft.GetInputPort("wrench_true"))
    hold = builder.AddSystem(ZeroOrderHold(0.004, 6))
    builder.Connect(ft.GetOutputPort("wrench_measured"), hold.get_input_port())
    sim = Simulator(builder.Build())
    root = sim.get_context()
    sim.AdvanceTo(0.049)
    before = hold.get_output_port().Eval(hold.GetMyContextFromRoot(root)).copy()
    src.get_mutable_source_value(src.GetMyContextFromRoot(root)).set_value(np.full(6, np.nan))
    sim.AdvanceTo(0.1)
    after = ft.GetOutputPort("wrench_measured").Eval(ft.GetMyContextFromRoot(root))
    np.testing.assert_array_equal(after, before)
    ctx = ft.GetMyContextFromRoot(root)
    # the update at 100 ms comes with the next AdvanceTo (Drake's simulator stops before it)
    assert ft.num_rejected(ctx) == 12  # reads at 52, 56, ..., 96 ms
    assert int(ctx.get_discrete_state(0).get_value()[6]) == 25  # reads at 0, 4, ..., 96 ms


def test_parse_and_fit_on_the_full_capture():
    fit = fit_ati_noise(shared_data("seed_cell/ati_serial_ascii_capture.txt"))
    assert fit.records == 4427 and fit.static_windows >= 40
    np.testing.assert_allclose(fit.force_noise_std, [0.0141, 0.0270, 0.0554], rtol=0.02)
    np.testing.assert_allclose(fit.torque_noise_std, [0.00124, 0.00129, 0.00145], rtol=0.02)
    cfg = FtSensorConfig()  # the defaults are the fitted values
    np.testing.assert_allclose(cfg.force_noise_std, fit.force_noise_std, rtol=0.05)
    np.testing.assert_allclose(cfg.torque_noise_std, fit.torque_noise_std, rtol=0.05)


def test_parse_skips_bad_lines(tmp_path):
    p = tmp_path / "cap.txt"
    p.write_text("0, 1, 2, 3, 4, 5, 6\ngarbage\n1, 9, 9, 9, 9, 9, 9\n0,7,8,9,10,11,12\n")
    np.testing.assert_array_equal(parse_ati_ascii(p), [[1, 2, 3, 4, 5, 6], [7, 8, 9, 10, 11, 12]])
    (tmp_path / "empty.txt").write_text("x\n")
    with pytest.raises(ValueError, match="no valid"):
        parse_ati_ascii(tmp_path / "empty.txt")


def _read_by_a_tick(sensors, plant_step: float | None):
    """Each sensor's output read by a 250 Hz sample-and-hold (as the controller reads it),
    every 1 ms over 0.2 s of a 6-channel sine wrench, held by a ``plant_step`` hold if given.
    Returns the reads (one array per sensor) and each sensor's sample count."""
    from pydrake.systems.primitives import Sine, ZeroOrderHold

    builder = DiagramBuilder()
    wave = builder.AddSystem(Sine(np.full(6, 3.0), np.full(6, 7.0), np.arange(6.0), 6))
    wrench = wave.get_output_port(0)
    if plant_step is not None:
        step = builder.AddSystem(ZeroOrderHold(plant_step, 6))
        builder.Connect(wrench, step.get_input_port())
        wrench = step.get_output_port()
    holds = []
    for ft in sensors:
        builder.AddSystem(ft)
        builder.Connect(wrench, ft.GetInputPort("wrench_true"))
        hold = builder.AddSystem(ZeroOrderHold(0.004, 6))
        builder.Connect(ft.GetOutputPort("wrench_measured"), hold.get_input_port())
        holds.append(hold)
    sim = Simulator(builder.Build())
    root = sim.get_context()
    reads = [[] for _ in sensors]
    for t in np.arange(0.001, 0.2, 0.001):
        sim.AdvanceTo(t)
        for r, h in zip(reads, holds, strict=True):
            r.append(h.get_output_port().Eval(h.GetMyContextFromRoot(root)).copy())
    taken = [int(s.GetMyContextFromRoot(root).get_discrete_state(0).get_value()[6])
             for s in sensors]
    return [np.array(r) for r in reads], taken


def test_a_sensor_told_its_reader_gives_that_reader_the_full_rate_values():
    from drake_fold.sim.ft_sim import samples_read

    cfg = FtSensorConfig(rate=500.0)
    full, told = SimulatedFtSensor(cfg, 3), SimulatedFtSensor(cfg, 3, read_period=0.004)
    (a, b), taken = _read_by_a_tick([full, told], plant_step=None)
    np.testing.assert_array_equal(a, b)
    assert len(np.unique(a, axis=0)) >= 45  # a new value every tick
    assert taken[0] == pytest.approx(2 * taken[1], abs=2)  # half the samples
    assert samples_read(0.002, 0.004) == pytest.approx((0.004, 0.002))
    assert samples_read(0.002, 0.005) == (0.002, 0.0)  # not a whole number: every sample
    assert samples_read(0.002, 0.002) == (0.002, 0.0)


def test_a_sensor_computing_on_read_gives_the_full_rate_values_of_a_stepped_wrench():
    """The wrench held by a 4 ms plant step, as in the station: computing each reading when
    the tick reads it gives the 500 Hz sensor's values; on a continuous wrench it would not."""
    cfg = FtSensorConfig(rate=500.0)
    sensors = [SimulatedFtSensor(cfg, 3),
               SimulatedFtSensor(cfg, 3, read_period=0.004, compute_on_read=True)]
    (a, b), taken = _read_by_a_tick(sensors, plant_step=0.004)
    np.testing.assert_array_equal(a, b)
    assert len(np.unique(a, axis=0)) >= 45
    assert taken[0] == pytest.approx(2 * taken[1], abs=2)
    (a, b), _ = _read_by_a_tick([SimulatedFtSensor(cfg, 3), SimulatedFtSensor(
        cfg, 3, read_period=0.004, compute_on_read=True)], plant_step=None)
    assert not np.array_equal(a, b)
