"""The operator's pace knobs: per-fold speeds and lifts, and a person who adapts to the robot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from drake_fold.config.operator import OperatorConfig
from drake_fold.config.validation import ConfigError
from drake_fold.scenario import load_scenario, scenario_from_text
from drake_fold.sim.operator.core import Phase, min_jerk
from drake_fold.sim.operator.script import (
    adapted_rate,
    fold_lift,
    fold_progress,
    initial_state,
    pinch,
    step,
)
from drake_fold.sim.operator.system import script_params

CORNERS = np.array([[0.485, 0.25, 0.2], [0.485, -0.25, 0.2], [0.785, -0.25, 0.2],
                    [0.785, 0.25, 0.2]]).reshape(-1)
DT = 0.01


def _to_fold(p, s):
    """Advance the script until the fold motion starts (the robot holds at once)."""
    t = 0.0
    while Phase(s.phase) != Phase.LIFT:
        s = step(p, s, t, CORNERS, robot_holding=Phase(s.phase) == Phase.WAIT_ROBOT,
                 robot_point=np.array([0.5, 0.0, 0.3]))
        t += DT
    return s, t


def test_adapted_rate_is_one_then_linear_then_zero():
    assert adapted_rate(0.0, 0.04) == 1.0
    assert adapted_rate(0.02, 0.04) == 1.0
    assert adapted_rate(0.03, 0.04) == pytest.approx(0.5)
    assert adapted_rate(0.05, 0.04) == 0.0
    assert adapted_rate(float("nan"), 0.04) == 1.0  # robot unseen: the scripted pace


def test_per_fold_speeds_and_lifts():
    cfg = OperatorConfig(fold_speeds=[0.01, 0.02], lift_heights=[0.04, 0.07], lift_per_flap=0.0,
                         speed_variability=0.0, hesitation_probability=0.0)
    p = script_params(cfg, 0, 0.2)
    assert p.carry_speed(0) == 0.01 and p.carry_speed(1) == 0.02
    assert p.least_lift(0) == 0.04 and p.least_lift(1) == 0.07
    s, t0 = _to_fold(p, initial_state(p))
    assert fold_lift(p, s.plan, 0) == pytest.approx(0.04)
    # The motion takes (horizontal path + 2 × lift) / speed.
    length = float(np.linalg.norm((s.p1 - s.p0)[:2])) + 2 * 0.04
    assert pytest.approx(length / 0.01, rel=1e-9) == s.T


def test_bad_per_fold_lists_fail_at_load_naming_the_key():
    with pytest.raises(ConfigError, match="operator.fold_speeds"):
        scenario_from_text("operator: {fold_speeds: [0.01, -0.02]}")
    with pytest.raises(ConfigError, match="lift_heights"):
        scenario_from_text("operator: {lift_heights: [0.04, 0.05, 0.06]}")


def test_without_adaptation_the_fold_follows_the_min_jerk_clock():
    cfg = OperatorConfig(speed_variability=0.0, hesitation_probability=0.0, fold_speed=0.05)
    p = script_params(cfg, 3, 0.2)
    s, t0 = _to_fold(p, initial_state(p))
    t0 = s.t0
    for t in (t0 + 0.1 * s.T, t0 + 0.5 * s.T, t0 + 0.9 * s.T):
        assert fold_progress(s, t) == pytest.approx(float(min_jerk((t - t0) / s.T)), abs=1e-15)


def _fold_against_robot(cfg, robot_speed, T=40.0):
    """Run a fold with the robot's corner moving at ``robot_speed`` [m/s] along the fold;
    returns (times, hand progress along the fold [m], script states)."""
    p = script_params(cfg, 1, 0.2)
    s, t = _to_fold(p, initial_state(p))
    b0 = np.array([0.5, 0.0, 0.3])
    u = s.plan.p_D - s.plan.p_A
    u[2] = 0.0
    u /= np.linalg.norm(u)
    out = []
    while Phase(s.phase) in (Phase.LIFT, Phase.CARRY, Phase.LAY) and t < s.t0 + T:
        robot = b0 + u * robot_speed * (t - s.t0)
        s = step(p, s, t, CORNERS, True, robot)
        if Phase(s.phase) not in (Phase.LIFT, Phase.CARRY, Phase.LAY):
            break
        out.append((t, float((pinch(p, s, t) - s.p0) @ u), s))
        t += DT
    return out


def test_adapting_person_waits_for_a_slow_robot_then_carries_on_after_patience():
    cfg = OperatorConfig(fold_speed=0.05, speed_variability=0.0, hesitation_probability=0.0,
                         adapt_to_robot=True, adapt_distance=0.03, adapt_patience=2.0)
    log = _fold_against_robot(cfg, robot_speed=0.0)  # a robot that never moves
    prog = np.array([x[1] for x in log])
    t = np.array([x[0] for x in log])
    # The person never gets more than the wait distance ahead before the first wait...
    first_wait = int(np.argmax([x[2].wait_time > 0.0 for x in log]))
    assert first_wait > 0 and 0.015 < prog[first_wait] <= 0.03
    # ... waits (under 5 mm in the next 1.5 s; at the scripted pace it would go ~7 cm) ...
    k = int(np.searchsorted(t, t[first_wait] + 1.5))
    assert prog[k] - prog[first_wait] < 5e-3
    # ... and carries on after the patience instead of waiting forever.
    assert prog[-1] > 0.1


def test_adapting_person_does_not_wait_for_a_robot_that_let_go():
    cfg = OperatorConfig(fold_speed=0.05, speed_variability=0.0, hesitation_probability=0.0,
                         adapt_to_robot=True, adapt_distance=0.03)
    p = script_params(cfg, 1, 0.2)
    s, t = _to_fold(p, initial_state(p))
    robot = np.array([0.5, 0.0, 0.3])  # never moves, and does not hold the corner
    while Phase(s.phase) in (Phase.LIFT, Phase.CARRY, Phase.LAY):
        s = step(p, s, t, CORNERS, False, robot)
        t += DT
    assert s.rate == 1.0 and t - s.t0 < 1.0  # the fold ran at the scripted pace to its end


def test_adapting_person_keeps_the_scripted_pace_with_a_robot_that_keeps_up():
    cfg = OperatorConfig(fold_speed=0.05, speed_variability=0.0, hesitation_probability=0.0,
                         adapt_to_robot=True)
    free = _fold_against_robot(dataclasses.replace(cfg, adapt_to_robot=False), 0.0)
    fast = _fold_against_robot(cfg, robot_speed=1.0)  # always far ahead: never behind
    n = min(len(free), len(fast))
    np.testing.assert_allclose([x[1] for x in fast[:n]], [x[1] for x in free[:n]], atol=1e-9)


def test_paper_pace_scenario_reads_the_seed_plots():
    op = load_scenario("paper_pace").operator
    # Fold3: ≈ 250 mm in ≈ 24 s; Fold6: ≈ 350 mm in ≈ 21 s (seed-system-facts.md §9) of
    # horizontal travel; the carry path is twice the horizontal one (a rise of half the carry)
    assert op.fold_speeds == pytest.approx([2 * 0.250 / 24, 2 * 0.350 / 21], rel=0.01)
    assert op.lift_per_flap == 1.0  # the plotted 4-7 cm rise drags this cloth (yaml header)
    assert op.adapt_to_robot
