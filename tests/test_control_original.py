"""The seed cell's follower (``original``, ``original_intended``): its tick, its target's base
and its force law, against the rules stated in seed-system-facts.md §5.2 and §5.4."""

from __future__ import annotations

import types

import numpy as np
import pytest

from drake_fold.control.mpc_core import FollowerState
from drake_fold.control.mpc_qp import MPC_OK
from drake_fold.control.original import OriginalFollowerCore, command_period
from drake_fold.control.presets import load_preset

AXIS = np.array([0.0, -1.0, 0.0])
CORNER = np.array([0.485, 0.25, 0.22])  # the robot's grasped corner (grasp point) [m]


def plan():
    return types.SimpleNamespace(
        human_corner_W=np.array([0.785, 0.25, 0.2]), robot_start_W=np.array([0.485, 0.25, 0.2]),
        robot_end_W=np.array([0.485, -0.25, 0.2]), human_end_W=np.array([0.785, -0.25, 0.2]),
        held_edge_length=0.3, fold_axis_W=AXIS)


def test_tick_is_the_seed_rate_whatever_the_controller_period():
    preset = load_preset("original")
    assert preset.period == pytest.approx(0.004)
    assert OriginalFollowerCore(preset).h == pytest.approx(1.0 / 1.125)
    assert command_period(preset) == pytest.approx(0.8889, abs=1e-4)


def test_tick_inside_the_full_controller_diagram():
    """Stepped at the 4 ms control period inside the whole controller Diagram (the benchmark's
    synthetic cell, mid-fold), the follower's target changes once per 1/1.125 s."""
    from drake_fold.analysis import bench_rig
    from drake_fold.scenario import load_scenario

    preset = load_preset("original")
    cell = bench_rig.make_bench_rig(load_scenario("two_folds"), preset)
    follower = cell.parts.follower
    ctx = follower.GetMyContextFromRoot(cell.context)
    changes, last = [], follower.follower_state(ctx)
    for _ in range(int(3.0 / preset.period)):
        bench_rig.step(cell)
        st = follower.follower_state(ctx)
        if st is not last:
            changes.append(cell.context.get_time())
            last = st
    gaps = np.diff(changes)
    assert len(changes) >= 3  # ticks at k/1.125 s: the 3 s window holds 3 or 4
    np.testing.assert_allclose(gaps, 1.0 / 1.125, atol=preset.period + 1e-9)


def _run(core, hands, ee, collab, forces=None):
    st = FollowerState()
    out = []
    for k, (h, c) in enumerate(zip(hands, collab, strict=True)):
        f = np.zeros(3) if forces is None else forces[k]
        st = core.step(st, h, np.zeros(3), plan(), ee[k], f, collaborating=c)
        out.append(st)
    return out


def test_target_is_the_grasped_corner_plus_the_hand_displacements_since_collaborate():
    core = OriginalFollowerCore(load_preset("original"))
    hand0 = np.array([0.785, 0.25, 0.25])
    # Before the fold: the arm wanders (approach, grasp) and so does the hand; nothing of
    # that may reach the fold's target.
    hands = [hand0 + [0.0, 0.1 * k, 0.0] for k in range(4)]  # 10 cm per tick, pre-fold
    ee = [CORNER + [0.05 * (3 - k), 0.0, 0.0] for k in range(4)]  # last: at the corner
    # The fold: hand moves 12.3 mm per tick along −y (dead zone, clamp and mm rules apply).
    for k in range(1, 6):
        hands.append(hands[3] + [0.0, -0.0123 * k, 0.0])
        ee.append(CORNER + [0.0, 0.0, 0.01])  # what the arm measures does not matter now
    collab = [False] * 4 + [True] * 5
    states = _run(core, hands, ee, collab)
    for k, st in enumerate(states[:4]):
        np.testing.assert_allclose(st.p, ee[k])  # re-based every tick
    # Each fold tick adds trunc(−12.3 mm) = −12 mm: the target is the corner − 12 mm · k.
    for k, st in enumerate(states[4:], 1):
        assert st.status == MPC_OK
        np.testing.assert_allclose(st.p, CORNER + [0.0, -0.012 * k, 0.0], atol=1e-12)


def test_clamps_and_dead_zone_act_per_tick():
    core = OriginalFollowerCore(load_preset("original"))
    h0 = np.array([0.785, 0.25, 0.25])
    step = np.array([0.0004, -0.1, 0.02])  # x in the dead zone, y over the clamp, z up > 7 mm
    hands = [h0, h0 + step, h0 + 2 * step]
    states = _run(core, hands, [CORNER] * 3, [False, True, True])
    np.testing.assert_allclose(states[-1].p - CORNER, [0.0, -0.094, 0.014], atol=1e-12)


def test_original_applies_no_force_and_intended_adds_kp_per_tick():
    hands = [np.array([0.785, 0.25, 0.25])] * 3
    pull = [np.array([0.0, -5.0, 0.0])] * 3  # 5 N along the fold, beyond the 2 N dead zone
    st = _run(OriginalFollowerCore(load_preset("original")), hands, [CORNER] * 3,
              [False, True, True], pull)
    np.testing.assert_allclose(st[-1].p, CORNER)  # the seed's correction never reached it
    intended = load_preset("original_intended")
    assert intended.admittance.kp == pytest.approx(1.35e-3)
    st = _run(OriginalFollowerCore(intended), hands, [CORNER] * 3, [False, True, True], pull)
    # kp·f per tick outside the 2 N dead zone (seed-system-facts §5.4: |F|·1.35 mm/N, no
    # subtraction of the dead zone), in the pull's direction, two ticks
    np.testing.assert_allclose(st[-1].p - CORNER, [0.0, -2 * 1.35e-3 * 5.0, 0.0], atol=1e-12)


def test_lost_hand_holds_the_target():
    core = OriginalFollowerCore(load_preset("original"))
    h0 = np.array([0.785, 0.25, 0.25])
    hands = [h0, h0 + [0, -0.01, 0], np.full(3, np.nan), h0 + [0, -0.02, 0]]
    states = _run(core, hands, [CORNER] * 4, [False, True, True, True])
    np.testing.assert_allclose(states[2].p, states[1].p)
    assert np.all(np.isfinite(states[3].p))
