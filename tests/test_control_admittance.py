"""Admittance laws, the original follower as intended, the admittance-only follower, bench."""

from __future__ import annotations

import json
import types

import numpy as np
import pytest

from drake_fold.control.admittance import (
    AdmittanceCore,
    AdmittanceFollowerCore,
    AdmittanceState,
    proportional_force_step,
    vector_dead_zone,
)
from drake_fold.control.mpc_core import FollowerState
from drake_fold.control.mpc_qp import MPC_OK
from drake_fold.control.original import original_displacement_step
from drake_fold.control.presets import load_preset

H = 0.002
AXIS = np.array([0.0, -1.0, 0.0])


def plan():
    return types.SimpleNamespace(
        human_corner_W=np.array([0.785, 0.25, 0.2]), robot_start_W=np.array([0.485, 0.25, 0.2]),
        robot_end_W=np.array([0.485, -0.25, 0.2]), human_end_W=np.array([0.785, -0.25, 0.2]),
        held_edge_length=0.3, fold_axis_W=AXIS)


def test_proportional_law_has_the_sign_the_paper_meant():
    np.testing.assert_allclose(proportional_force_step([3.0, -5.0], 1.35e-3, 2.0),
                               [4.05e-3, -6.75e-3])
    np.testing.assert_allclose(proportional_force_step([1.9, -1.0], 1.35e-3, 2.0), [0, 0])


def test_vector_dead_zone_keeps_direction():
    np.testing.assert_allclose(vector_dead_zone(np.array([3.0, 4.0]), 1.0), [2.4, 3.2])
    np.testing.assert_allclose(vector_dead_zone(np.array([0.3, 0.4]), 1.0), [0, 0])


def test_mass_damper_reaches_force_over_damping_and_saturates():
    pre = load_preset("admittance").admittance
    core = AdmittanceCore(pre, H)
    st = AdmittanceState()
    f_des = -pre.pretension * AXIS
    for _ in range(1000):  # 2 s ≫ M/D, offset still below max_offset
        st = core.step(st, np.r_[f_des[:2] + [6.0, 0.0], 0.0], AXIS)
    assert st.velocity[0] == pytest.approx((6.0 - pre.dead_zone) / pre.damping, rel=1e-3)
    for _ in range(3000):
        st = core.step(st, np.r_[f_des[:2] + [100.0, 0.0], 0.0], AXIS)
    assert np.linalg.norm(st.velocity) <= pre.max_speed + 1e-12
    st = core.step(st, np.array([np.nan, 0.0, 0.0]), AXIS)  # NaN force: zero, no crash
    assert np.all(np.isfinite(st.offset))


def test_original_step_rules():
    pre = load_preset("original").original
    d = original_displacement_step(np.array([0.0004, 0.1, -0.02]), pre)
    np.testing.assert_allclose(d, [0.0, 0.047, -0.003])  # dead zone, clamp, clamp + mm trunc
    d = original_displacement_step(np.array([-0.0129, 0.0, 0.02]), pre)
    np.testing.assert_allclose(d, [-0.012, 0.0, 0.007])


def test_admittance_follower_moves_along_the_fold_when_pulled():
    preset = load_preset("admittance")
    core = AdmittanceFollowerCore(preset, H)
    st = FollowerState()
    pull = np.array([0.0, -6.0, 0.0])
    for _ in range(600):
        st = core.step(st, None, None, plan(), np.array([0.485, 0.25, 0.22]), pull)
    assert st.status == MPC_OK
    assert st.p[1] < 0.25 - 0.05 and abs(st.p[0] - 0.485) < 1e-9  # only along the fold
    assert st.p[2] > 0.26  # lifted over the fold's progress
    assert np.linalg.norm(st.v) <= preset.mpc.max_speed + 1e-9


def test_bench_writes_the_three_timings(tmp_path):
    from drake_fold.analysis.benchmark import run_bench
    result = run_bench(tmp_path, "default", ticks=200)
    data = json.loads((tmp_path / "bench.json").read_text())
    for key in ("diff_ik_ms", "mpc_ms", "controller_tick_ms", "host_reference_ms"):
        assert set(data[key]) == {"p50", "p99", "max"}
        assert 0 < data[key]["p50"] <= data[key]["p99"] <= data[key]["max"]
    assert "safety" in result["tick_parts"]
    # The timed loops run with the collector in the slack: a period makes no reference cycles
    # (so turning automatic collection off in the loop leaks nothing), and it is back on after.
    assert result["controller_tick"]["cycles_collected"] == 0
    import gc
    assert gc.isenabled()
    # The periods the OS did not preempt are a subset: their max cannot exceed the overall one.
    assert 0.0 <= data["controller_tick_preempted"] <= 1.0
    calm = data["controller_tick_unpreempted_ms"]
    if data["controller_tick_preempted"] < 1.0:
        assert calm["max"] <= data["controller_tick_ms"]["max"]
    # By default the loops run as ordinary threads (``--realtime`` pins them under FIFO).
    assert data["scheduling"] == {"cpu": None, "policy": "SCHED_OTHER", "priority": 0,
                                  "detail": ""}


def test_admittance_follower_holds_still_until_the_fold_and_starts_at_the_corner():
    """Outside Collaborate the admittance follower integrates nothing (a pretension pull
    while the grasp finishes must not drive the target away): at the fold's first tick its
    target is the grasped corner."""
    preset = load_preset("admittance")
    core = AdmittanceFollowerCore(preset, H)
    st = FollowerState()
    corner = np.array([0.485, 0.25, 0.22])
    pull = np.array([0.0, -6.0, 0.0])
    for k in range(500):  # 1 s of pull before the fold, the arm wandering to the corner
        ee = corner + np.array([0.0, 0.0, 0.05 * (1 - k / 499)])
        st = core.step(st, None, None, plan(), ee, pull, collaborating=False)
    np.testing.assert_allclose(st.p, corner)
    assert st.admittance is None
    st = core.step(st, None, None, plan(), corner, pull, collaborating=True)
    assert np.linalg.norm(st.p - corner) < 1e-3  # one 2 ms tick from the corner
    for _ in range(500):
        st = core.step(st, None, None, plan(), st.p, pull, collaborating=True)
    assert st.p[1] < corner[1] - 0.005  # and the pull moves it along the fold from there
