"""The stability analysis reads its plant from the Scenario and preset; oscillation measure;
bad input of the full-loop validation."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from drake_fold.analysis.stability import spectral_radius
from drake_fold.analysis.stability.cloth import sim_edge_tension_stiffness
from drake_fold.analysis.stability.full_runs import (
    check_gain_scale,
    check_latency,
    probe_scenario,
    scaled_preset,
)
from drake_fold.analysis.stability.oscillation import measure
from drake_fold.analysis.stability.plant import (
    fold_edges,
    parameters_from_scenario,
    servo_block,
    smoother_gain,
)
from drake_fold.config.validation import ConfigError
from drake_fold.control.presets import load_preset
from drake_fold.scenario import load_scenario


def test_smoother_gain_is_filterpys_converged_gain():
    # second method: run filterpy's random-walk filter until its gain stops changing
    sigma, r, dt = 2.0, 0.25, 0.004
    kf = KalmanFilter(dim_x=1, dim_z=1)
    kf.F = kf.H = np.eye(1)
    kf.R *= r
    kf.Q = np.eye(1) * sigma ** 2 * dt
    kf.P *= 10.0
    for _ in range(2000):
        kf.predict()
        kf.update(np.zeros(1))
    assert smoother_gain(sigma, r, dt) == pytest.approx(float(kf.K[0, 0]), rel=1e-9)


def test_servo_block_unit_dc_gain_and_one_tick_delay():
    sc = load_scenario("two_folds")
    g = servo_block(sc, np.array([0.0, 1.0, 0.0]), 0.004)
    assert g.D == 0.0  # strictly proper: the command of tick k is seen at k+1 at the earliest
    y, x = [], np.zeros(g.order)
    for _ in range(400):  # unit step, 1.6 s
        y.append(float((g.C @ x)[0]))
        x = g.A @ x + g.B[:, 0]
    assert y[0] == 0.0
    assert y[-1] == pytest.approx(1.0, abs=1e-3)
    assert max(abs(v) for v in g.poles()) < 1.0


def test_fold_edges_single_then_doubled_half_sheet():
    sc = load_scenario("two_folds")
    sc.operator.fold_direction = "along_y"
    e1, e2 = fold_edges(sc)
    assert (e1.fold, e1.along, e1.layers, e1.length) == (1, "y", 1, 0.5)
    assert e1.stiffness == pytest.approx(sim_edge_tension_stiffness(sc.fabric, "y"))
    half = dataclasses.replace(sc.fabric, size=[0.15, 0.5], resolution=[7, 21])
    assert (e2.fold, e2.along, e2.layers, e2.length) == (2, "x", 2, 0.15)
    assert e2.stiffness == pytest.approx(2.0 * sim_edge_tension_stiffness(half, "x"))


def test_parameters_follow_the_scenario_not_constants():
    sc = load_scenario("two_folds")
    pr = load_preset("default")
    base = parameters_from_scenario(sc, pr)
    # half an F/T sample, the plant step that first applies a command, the latency line
    assert base.loop_delay == pytest.approx(0.5 / sc.ft_sensor.rate + sc.plant_config.time_step
                                            + sc.arm.command_latency)
    sc2 = dataclasses.replace(sc, arm=dataclasses.replace(sc.arm, command_latency=0.0151))
    later = parameters_from_scenario(sc2, pr)
    # the station's delay line rounds to the plant step (4 ms): 15.1 ms -> 16 ms
    assert later.loop_delay - base.loop_delay == pytest.approx(
        round(0.0151 / sc.plant_config.time_step) * sc.plant_config.time_step - sc.arm.command_latency)
    assert later.period == pr.period and later.filter_cutoff == pr.admittance.filter_cutoff
    assert spectral_radius(later) > spectral_radius(base) - 1e-12
    orig = parameters_from_scenario(sc, load_preset("original_intended"))
    assert orig.period == pytest.approx(1.0 / 1.125)
    assert orig.loop_delay == 0.0  # moves end inside the tick


def test_measure_recovers_growth_rate_and_amplitude():
    t = np.arange(0.0, 8.0, 0.02)
    sigma, a0 = 0.4, 0.3
    osc = a0 * np.exp(sigma * t) * np.sin(2 * np.pi * 3.0 * t)
    f = np.zeros((t.size, 3))
    f[:, 1] = 2.0 + 0.3 * t + osc  # slow tension trend + the growing mode
    m = measure(t, f, np.array([0.0, 1.0, 0.0]), (0.0, 8.0), 0.004)
    assert m.growth_rate == pytest.approx(sigma, rel=0.1)
    assert m.amplitude_last == pytest.approx(a0 * math.exp(sigma * 7.75), rel=0.15)
    assert m.unstable
    calm = np.zeros((t.size, 3))
    calm[:, 1] = 2.0 + 0.3 * t + 0.1 * np.sin(2 * np.pi * 3.0 * t)
    c = measure(t, calm, np.array([0.0, 1.0, 0.0]), (0.0, 8.0), 0.004)
    assert abs(c.growth_rate) < 0.05 and not c.unstable
    assert measure(t, calm, np.array([0.0, 1.0, 0.0]), (0.0, 8.0), 0.004, stopped=True).unstable
    assert not measure(t, calm, np.array([0.0, 1.0, 0.0]), None, 0.004).unstable


def test_scaled_preset_scales_the_law():
    pr = load_preset("default")
    s = scaled_preset(pr, 4.0).admittance
    assert (s.mass, s.damping, s.stiffness, s.kp) == pytest.approx(
        (pr.admittance.mass / 4, pr.admittance.damping / 4, pr.admittance.stiffness / 4,
         pr.admittance.kp * 4))


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_gain_scale_must_be_positive(bad):
    with pytest.raises(ConfigError, match="gain scale"):
        check_gain_scale(bad)


@pytest.mark.parametrize("bad,match", [(-0.001, ">= 0"), (math.nan, ">= 0"),
                                       (0.5, "control horizon"), (2.0, "control horizon")])
def test_latency_must_fit_the_horizon(bad, match):
    with pytest.raises(ConfigError, match=match):
        check_latency(bad, load_preset("default"))
    with pytest.raises(ConfigError):
        probe_scenario(load_scenario("two_folds"), load_preset("default"), bad, 0.05)


def test_cli_names_a_latency_beyond_the_horizon(tmp_path):
    y = tmp_path / "late.yaml"
    y.write_text("name: late\narm:\n  command_latency: 0.5\n")
    r = subprocess.run([sys.executable, "-m", "drake_fold.cli", "analyze", "stability",
                        "--scenario", str(y), "--controller", "default", "--no-plots",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode != 0
    msg = (r.stderr + r.stdout).strip().splitlines()
    assert any("arm.command_latency" in line and "control horizon" in line for line in msg)
    assert "Traceback" not in r.stderr


def test_carry_stiffness_balances_the_force_and_is_the_slope_of_the_edge_pull():
    # Second method: the edge as a vector spring between the two corners, differenced.
    import numpy as np

    from drake_fold.analysis.stability.cloth import carry_stiffness

    k, L0 = 81.0, 0.5

    def pull_along_fold(trail: float) -> float:
        d = np.array([trail, L0])  # person's corner minus robot's: trail along the fold axis
        ell = float(np.linalg.norm(d))
        return float(k * max(ell - L0, 0.0) * d[0] / ell)

    for force in (0.5, 2.5, 4.5):
        op = carry_stiffness(k, L0, force)
        assert pull_along_fold(op.trail) == pytest.approx(force, rel=1e-9)
        assert op.tension == pytest.approx(k * (np.hypot(op.trail, L0) - L0), rel=1e-9)
        h = 1e-6
        slope = (pull_along_fold(op.trail + h) - pull_along_fold(op.trail - h)) / (2 * h)
        assert op.stiffness == pytest.approx(slope, rel=1e-5)
        assert op.stiffness < k  # the fold axis sees a fraction of the edge's stretch
    assert carry_stiffness(k, L0, 0.0).stiffness == 0.0  # no pull: slack
    with pytest.raises(ValueError):
        carry_stiffness(0.0, L0, 1.0)


def test_the_admittance_only_loop_is_modelled_along_the_fold_axis():
    from drake_fold.analysis.stability.full import probe_loop
    from drake_fold.control.presets import load_preset
    from drake_fold.scenario import load_scenario

    scenario = load_scenario()
    adm = probe_loop(scenario, load_preset("admittance"))
    mpc = probe_loop(scenario, load_preset("default"))
    assert adm.loop_axis == "fold" and mpc.loop_axis == "edge"
    assert adm.cloth_stiffness < 0.5 * mpc.cloth_stiffness
