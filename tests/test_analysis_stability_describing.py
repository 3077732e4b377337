"""Describing functions of the force law's nonlinearities, checked by a second method (the
first harmonic of the mapped sine by FFT) and against the linear boundary where the
nonlinearities vanish."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_fold.analysis.stability import critical_gain_scale
from drake_fold.analysis.stability.describing import (
    dead_zone_gain,
    describing_function,
    df_critical_gain_scale,
    first_harmonic_gain,
    saturation_gain,
)
from drake_fold.analysis.stability.models import LoopParameters

AMPS = np.array([0.5, 1.01, 1.3, 2.0, 5.0, 40.0])


def fft_gain(fun, amplitude: float, bias: float = 0.0, n: int = 4096) -> float:
    """First-harmonic gain of ``fun`` for ``bias + A sin`` from the FFT of one period."""
    th = np.arange(n) * 2.0 * math.pi / n
    y = fun(bias + amplitude * np.sin(th))
    c = np.fft.rfft(y)[1]  # coefficient of e^{jθ}: -j·n/2·b1 for b1 sin θ
    return float(-2.0 * c.imag / n) / amplitude


def test_subtracting_dead_zone_matches_the_fft_first_harmonic():
    width = 1.0

    def dz(x):
        return np.sign(x) * np.maximum(np.abs(x) - width, 0.0)

    expected = [fft_gain(dz, a) for a in AMPS]
    np.testing.assert_allclose(dead_zone_gain(AMPS, width), expected, atol=2e-4)
    assert dead_zone_gain(np.array([0.99]), width)[0] == 0.0


def test_gating_dead_zone_matches_the_fft_first_harmonic():
    width = 2.0

    def gate(x):
        return np.where(np.abs(x) > width, x, 0.0)

    amps = 2.0 * AMPS
    expected = [fft_gain(gate, a) for a in amps]
    np.testing.assert_allclose(dead_zone_gain(amps, width, gating=True), expected, atol=2e-3)


def test_saturation_matches_the_fft_first_harmonic():
    limit = 0.1

    def sat(x):
        return np.clip(x, -limit, limit)

    amps = 0.1 * AMPS
    expected = [fft_gain(sat, a) for a in amps]
    np.testing.assert_allclose(saturation_gain(amps, limit), expected, atol=2e-4)
    # Far beyond the limit the gain tends to 4c/(πA).
    assert saturation_gain(np.array([100.0]), limit)[0] == pytest.approx(
        4 * limit / (math.pi * 100.0), rel=1e-4)


@pytest.mark.parametrize("bias", [0.0, 1.4, 3.0])
def test_biased_first_harmonic_matches_the_fft(bias):
    def dz(x):
        return np.sign(x) * np.maximum(np.abs(x) - 1.0, 0.0)

    got = first_harmonic_gain(dz, bias, AMPS)
    expected = [fft_gain(dz, a, bias) for a in AMPS]
    np.testing.assert_allclose(got, expected, atol=2e-3)
    if bias > 1.0:  # a sine that stays beyond the dead zone sees its full slope
        small = bias - 1.0 > AMPS
        np.testing.assert_allclose(got[small], 1.0, atol=1e-9)


def loop(**kw) -> LoopParameters:
    base = {"name": "t", "period": 0.004, "law": "mass_damper", "cloth_stiffness": 300.0,
            "mass": 3.0, "damping": 60.0, "filter_cutoff": 8.0, "sensor_delay": 0.001,
            "link_delay": 0.004, "krc_time_constant": 0.02}
    base.update(kw)
    return LoopParameters(**base)


def test_without_dead_zone_and_caps_the_df_boundary_is_the_linear_one():
    p = loop()
    s_lin = critical_gain_scale(p)  # spectral-radius bisection, a second method
    assert math.isfinite(s_lin)
    assert df_critical_gain_scale(p) == pytest.approx(s_lin, rel=5e-3)


def test_a_dead_zone_with_a_speed_cap_moves_the_boundary_out():
    p = loop(dead_zone=1.0, max_speed=0.1, max_offset=0.1)
    s_lin = critical_gain_scale(p)
    s_df = df_critical_gain_scale(p)
    assert s_df > 1.5 * s_lin
    below = describing_function(p.with_(gain_scale=0.9 * s_df))
    above = describing_function(p.with_(gain_scale=1.1 * s_df))
    assert not below.unstable and above.unstable
    # The cycle starts above the dead zone (the filtered error must leave it).
    assert above.start_amplitude_n > 1.0


def test_dragged_follower_oscillates_about_a_bias_and_keeps_the_linear_boundary():
    """The admittance-only follower (no hand feed-forward) runs its law beyond the dead zone
    while the person carries: small cycles see the linear gain."""
    p = loop(dead_zone=1.0, max_speed=0.25, max_offset=0.5, hand_feedforward=False)
    s_lin = critical_gain_scale(p)
    assert df_critical_gain_scale(p, carry_speed=0.05) == pytest.approx(s_lin, rel=5e-3)
    assert df_critical_gain_scale(p, carry_speed=0.0) > 1.5 * s_lin


def test_the_follower_acceleration_limit_bounds_the_cycle_amplitude():
    # Deep in the acceleration cap the offset is a square wave of acceleration ±a: its first
    # harmonic moves the corner (4/π) a/ω², and the cloth turns that into (4/π) k a/ω² of
    # force, whatever the gain.
    import math

    from drake_fold.analysis.stability import critical_gain_scale
    from drake_fold.analysis.stability.full import probe_loop
    from drake_fold.control.presets import load_preset
    from drake_fold.scenario import load_scenario

    sc, pr = load_scenario(), load_preset("admittance")
    s = critical_gain_scale(probe_loop(sc, pr))
    amplitudes = []
    for f in (10.0, 30.0):
        p = probe_loop(sc, pr, f * s)
        df = describing_function(p, 0.05)
        w = 2.0 * math.pi * df.frequency_hz
        bound = 4.0 / math.pi * p.cloth_stiffness * p.max_acceleration / w ** 2
        assert df.cycle and df.cycle_amplitude_n == pytest.approx(bound, rel=0.1)
        assert not df.unstable  # below the 0.5 N the measurement resolves
        amplitudes.append(df.cycle_amplitude_n)
    assert amplitudes[1] == pytest.approx(amplitudes[0], rel=0.05)  # no longer grows
