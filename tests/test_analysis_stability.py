"""Stability analysis: closed forms, margins vs python-control, passivity, cross-check, CLI."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from drake_fold.analysis.stability import (
    analyze,
    critical_gain_scale,
    delayed_integrator_gain_limit,
    margins,
    passivity,
    spectral_radius,
)
from drake_fold.analysis.stability.cloth import cloth_stiffness_range, edge_tension_stiffness
from drake_fold.analysis.stability.crosscheck import cross_check, mpc_gains_numeric
from drake_fold.analysis.stability.lti import Lti, fractional_delay, series
from drake_fold.analysis.stability.models import LoopParameters
from drake_fold.analysis.stability.mpc import unconstrained_mpc_gains
from drake_fold.analysis.stability.presets import parameters_from_preset
from drake_fold.control.presets import list_presets, load_preset


def integrator(K: float, d: int) -> LoopParameters:
    """x[k+1] = x[k] − K x[k−d]: proportional law, unit cloth, robot reaches each target."""
    return LoopParameters("int", period=1.0, law="proportional", cloth_stiffness=1.0, kp=K,
                          sensor_delay=float(d))


@pytest.mark.parametrize("d", [0, 1, 2, 3, 5])
def test_delayed_integrator_gain_limit_matches_closed_form(d):
    k_star = delayed_integrator_gain_limit(d)
    if d == 0:
        assert k_star == pytest.approx(2.0)
    assert critical_gain_scale(integrator(1.0, d)) == pytest.approx(k_star, rel=1e-3)
    gm = margins(integrator(1.0, d)).gain_margin_db
    assert 10 ** (gm / 20) == pytest.approx(k_star, rel=1e-6)
    assert spectral_radius(integrator(0.98 * k_star, d)) < 1.0
    assert spectral_radius(integrator(1.02 * k_star, d)) > 1.0


def test_margins_match_python_control_on_a_textbook_loop():
    # L(z) = K (1−β) / ((z − 1)(z − β)) z^-2 at T = 0.1 s
    T, K, tau = 0.1, 0.3, 0.05
    p = LoopParameters("t", period=T, law="proportional", cloth_stiffness=1.0, kp=K,
                       krc_time_constant=tau, sensor_delay=2 * T)
    beta = math.exp(-T / tau)
    z = control.TransferFunction.z
    L = control.tf(K * (1 - beta), 1, T) * z / (z - 1) / (z - beta) / z ** 2
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
    m = margins(p)
    assert 10 ** (m.gain_margin_db / 20) == pytest.approx(gm, rel=1e-4)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-4)
    assert m.gain_crossover_hz * 2 * math.pi == pytest.approx(wgc, rel=1e-4)
    assert m.delay_margin == pytest.approx(math.radians(pm) / wgc, rel=1e-4)


def test_lti_series_and_delay_match_python_control():
    a = Lti.make([[0.5]], [1.0], [2.0], 0.1)
    d = fractional_delay(2.5)
    s = series(a, d)
    zs = np.exp(1j * np.array([0.1, 1.0, 2.5]))
    ref = (2.0 / (zs - 0.5) + 0.1) * zs ** -2 * (0.5 + 0.5 / zs)
    assert np.allclose(s.response(zs), ref)


def test_delay_margin_predicts_the_eigenvalue_limit():
    pr = load_preset("default")
    k = cloth_stiffness_range().nominal
    p = parameters_from_preset(pr, k)
    dm = analyze(p).margins.delay_margin
    assert 0.0 < dm < 5.0
    base = p.loop_delay
    assert spectral_radius(p.with_(sensor_delay=base + 0.9 * dm)) < 1.0
    assert spectral_radius(p.with_(sensor_delay=base + 1.1 * dm)) > 1.0


def test_passivity_of_the_admittance():
    p = LoopParameters("a", period=0.002, law="mass_damper", cloth_stiffness=200.0, mass=3.0,
                       damping=60.0)
    res = passivity(p)
    assert res.law_passive  # the discretised mass-damper alone is positive real
    assert not res.passive  # the one-sample robot response is not, at high frequency
    # proportional law with the one-sample robot: Re Y = kp/T cos(ωT) ≥ 0 up to 1/(4T)
    q = LoopParameters("p", period=1.0, law="proportional", cloth_stiffness=1.0, kp=0.1)
    assert passivity(q).passive_up_to_hz == pytest.approx(0.25, abs=1e-3)


def test_cloth_edge_stiffness_closed_forms():
    # structural springs only: the edge row is n−1 springs in series
    assert edge_tension_stiffness((0.3, 0.5), (13, 21), 800.0, 0.0, 0.0, "x") == \
        pytest.approx(800.0 / 12, rel=1e-6)
    r = cloth_stiffness_range()
    assert 0 < r.minimum < r.maximum == r.nominal
    assert r.maximum == pytest.approx(2 * max(r.edge_x, r.edge_y))


def test_mpc_analytic_gains_equal_the_osqp_core():
    m = load_preset("default").mpc
    a = unconstrained_mpc_gains(m.horizon, m.step, m.position_weight, m.velocity_weight,
                                m.acceleration_weight, m.terminal_weight)
    n = mpc_gains_numeric(m)
    assert n.a_p == pytest.approx(a.a_p, rel=1e-3)
    assert n.a_v == pytest.approx(a.a_v, rel=1e-2, abs=1e-3)
    assert n.a_r == pytest.approx(a.a_r, rel=1e-3)


@pytest.mark.parametrize("name", list_presets())
def test_cross_check_poles_of_real_cores(name):
    pr = load_preset(name)
    c = cross_check(pr, parameters_from_preset(pr, cloth_stiffness_range().nominal))
    assert c.max_pole_error < 1e-4
    assert c.numeric_spectral_radius == pytest.approx(c.analytic_spectral_radius, abs=1e-5)


def test_original_kp_is_stable_on_the_default_cloth_and_unstable_when_much_stiffer():
    pr = load_preset("original_intended")  # the law the paper describes (original: none)
    k = cloth_stiffness_range().nominal
    r = analyze(parameters_from_preset(pr, k))
    assert r.stable and r.margins.gain_margin_db > 10.0
    # K = kp k_c < 2 with the robot finishing each move inside the tick
    assert not analyze(parameters_from_preset(pr, 2.2 / 0.00135)).stable
