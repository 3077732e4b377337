"""End-to-end fault scenarios: the closed-loop cell with one injected fault, judged (slow)."""

from __future__ import annotations

import pytest

from drake_fold.faults.suite import load_cases, run_case

CASES = {c.name: c for c in load_cases()}


def _check_limits(v: dict) -> None:
    assert v["max_joint_velocity_fraction"] <= 1.0
    assert v["max_ee_speed_mps"] <= 0.4
    assert v["max_tension_n"] <= 40.0
    assert v["log_complete"], v["reasons"]


@pytest.mark.slow
def test_half_second_kinect_dropout_holds_then_the_fold_completes():
    v = run_case(CASES["kinect_dropout_0.5s"])
    _check_limits(v)
    assert v["phase_at_fault"] == "Collaborate"
    assert v["reaction"] == "hold" and v["reaction_time_ms"] <= 350.0
    assert v["resumed"] and v["passed"], v["reasons"]
    causes = [e["cause"] for e in v["safety_events"]]
    assert causes[0] == "kinect_stale"


@pytest.mark.slow
def test_200_newton_spike_aborts_at_once():
    v = run_case(CASES["ft_spike_200N"])
    _check_limits(v)
    assert v["reaction"] == "abort" and v["reaction_time_ms"] <= 10.0
    assert v["final_phase"] == "Abort" and not v["resumed"]
    assert any(e["cause"] == "ft_overload" for e in v["safety_events"])
    assert v["passed"], v["reasons"]


@pytest.mark.slow
def test_nan_joints_hold_within_a_tick_then_the_fold_completes():
    v = run_case(CASES["joint_nan_inf"])
    _check_limits(v)
    assert v["reaction"] == "hold" and v["reaction_time_ms"] <= 10.0
    assert [e["cause"] for e in v["safety_events"]][0] == "nan"
    assert v["resumed"] and v["passed"], v["reasons"]
