"""End-to-end fault scenarios: the closed-loop cell with one injected fault, judged (slow).

The suite's subset in the test suite: seed 0 of a few cases (``drake-fold faults`` runs every
case on seeds 0, 1, 2)."""

from __future__ import annotations

import pytest

from drake_fold.faults.suite import load_cases, run_case

CASES = {c.name: c for c in load_cases()}


def _passed(v: dict) -> bool:
    """Passed on every criterion of the judge, the ISO speed one included."""
    return not v["reasons"]


def _check_limits(v: dict) -> None:
    assert v["max_joint_velocity_fraction"] <= 1.0
    # the ISO 10218-1 / ISO/TS 15066 reduced speed, the shipped default preset's own limit
    assert v["max_ee_speed_mps"] <= 0.25
    assert v["max_tension_n"] <= 40.0
    assert v["log_complete"], v["reasons"]


@pytest.mark.slow
def test_half_second_kinect_dropout_holds_then_the_fold_completes():
    v = run_case(CASES["kinect_dropout_0.5s"])
    _check_limits(v)
    assert v["phase_at_fault"] == "Collaborate"
    assert v["reaction"] == "hold" and v["reaction_time_ms"] <= 230.0
    assert v["resumed"] and _passed(v), v["reasons"]
    causes = [e["cause"] for e in v["safety_events"]]
    assert causes[0] == "kinect_stale"


@pytest.mark.slow
def test_200_newton_spike_aborts_at_once():
    v = run_case(CASES["ft_spike_200N"])
    _check_limits(v)
    assert v["reaction"] == "abort" and v["reaction_time_ms"] <= 4.0
    assert v["final_phase"] == "Abort" and not v["resumed"]
    assert any(e["cause"] == "ft_overload" for e in v["safety_events"])
    assert _passed(v), v["reasons"]


@pytest.mark.slow
def test_nan_joints_hold_within_a_tick_then_the_fold_completes():
    v = run_case(CASES["joint_nan_inf"])
    _check_limits(v)
    assert v["reaction"] == "hold" and v["reaction_time_ms"] <= 4.0
    assert [e["cause"] for e in v["safety_events"]][0] == "nan"
    assert v["resumed"] and _passed(v), v["reasons"]


@pytest.mark.slow
def test_just_below_the_overload_nothing_aborts():
    v = run_case(CASES["ft_level_0.95x"], 0)
    _check_limits(v)
    assert "ft_overload" not in v["causes"] and v["final_phase"] != "Abort"
    assert _passed(v), v["reasons"]


@pytest.mark.slow
def test_just_above_the_overload_aborts_at_once():
    v = run_case(CASES["ft_level_1.05x"], 0)
    _check_limits(v)
    assert v["reaction"] == "abort" and v["reaction_time_ms"] <= 4.0
    assert "ft_overload" in v["causes"] and _passed(v), v["reasons"]


@pytest.mark.slow
def test_a_lost_robot_link_holds_on_the_stale_arm_status_then_the_fold_completes():
    v = run_case(CASES["robot_link_lost_1s"], 0)
    _check_limits(v)
    assert "arm_stale" in v["causes"]
    # the stale status is raised 0.1 s after the last fresh one (ARM_STATUS_EXPIRY)
    assert v["reaction"] == "hold" and 100.0 <= v["reaction_time_ms"] <= 200.0
    assert v["resumed"] and _passed(v), v["reasons"]
