"""The full-loop validation's grid and scoring (no simulation runs): which probes each preset
gets, and how agreement and boundary errors follow from the probes' verdicts."""

from __future__ import annotations

import math

import pytest

from drake_fold.analysis.stability.full import (
    DELAY_FACTORS,
    GAIN_FACTORS,
    LINEAR_FACTORS,
    _preset_entry,
    design_grid,
)
from drake_fold.control.presets import load_preset
from drake_fold.scenario import load_scenario


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("two_folds")


def test_default_gets_gain_delay_and_linearised_probes(scenario):
    probes, d = design_grid(scenario, load_preset("default"))
    s = d["critical_gain_scale"]
    shipped_gain = sorted(p.gain_scale for p in probes
                          if p.family == "shipped" and p.line == "gain")
    assert shipped_gain == pytest.approx(sorted(f * s for f in GAIN_FACTORS))
    delays = sorted(p.added_latency for p in probes if p.line == "delay")
    assert delays == pytest.approx(sorted(f * d["critical_added_latency_s"]
                                          for f in DELAY_FACTORS))
    linear = sorted(p.gain_scale for p in probes if p.family == "linear")
    assert linear == pytest.approx(sorted(f * d["linear_critical_gain_scale"]
                                          for f in LINEAR_FACTORS))
    # The MPC follower moves with the hand: its dead zone and caps leave no limit cycle.
    assert math.isinf(d["df_critical_gain_scale"])


def row(gain, unstable, predicted, family="shipped", line="gain"):
    return {"preset": "p", "family": family, "line": line, "gain_scale": gain,
            "added_latency_ms": 0.0, "unstable": unstable, "predicted_unstable": predicted,
            "predicted_unstable_linear": gain >= 2.0, "valid": True, "final_phase": 0}


def test_agreement_and_boundary_error_follow_from_the_verdicts():
    class Preset:
        name = "p"

    every = [row(1.0, False, False), row(1.5, False, True), row(3.0, True, True),
             row(4.0, True, True)]
    d = {"critical_gain_scale": 2.0, "df_critical_gain_scale": 1.2,
         "linear_critical_gain_scale": 2.0}
    e = _preset_entry(Preset, every, d)
    assert e["agreement"] == pytest.approx(3 / 4)  # the 1.5 probe was predicted unstable
    assert e["agreement_linear_model"] == pytest.approx(1.0)
    obs = math.sqrt(1.5 * 3.0)  # largest stable, smallest unstable
    assert e["observed_gain_boundary"]["estimate"] == pytest.approx(obs)
    assert e["gain_boundary_error"] == pytest.approx(1.2 / obs - 1.0)
    assert e["linear_gain_boundary_error"] == pytest.approx(2.0 / obs - 1.0)


def test_no_df_boundary_gets_no_line_of_its_own(scenario):
    """The admittance follower's cycles stay below the 0.5 N the measurement resolves (its
    acceleration limit bounds them, test_analysis_stability_describing): no DF boundary, and
    the shipped gain line is the linear one's points alone."""
    probes, d = design_grid(scenario, load_preset("admittance"))
    assert d["df_critical_gain_scale"] == math.inf
    gains = [p.gain_scale for p in probes if p.family == "shipped" and p.line == "gain"]
    assert len(gains) == len(GAIN_FACTORS)
