"""Collaborative MPC and followers: constraints hold, the edge is never over-stretched."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

from drake_fold.control.mpc import MpcFollowerCore
from drake_fold.control.mpc_core import FollowerState, fold_geometry, yaw_quaternion, yaw_track_step
from drake_fold.control.mpc_qp import MPC_NO_PLAN, MPC_OK, CollaborativeMpcCore
from drake_fold.control.presets import load_preset

H = 0.002


def plan_along_minus_y():
    return types.SimpleNamespace(
        human_corner=np.array([0.785, 0.25, 0.2]), robot_start=np.array([0.485, 0.25, 0.2]),
        robot_end=np.array([0.485, -0.25, 0.2]), human_end=np.array([0.785, -0.25, 0.2]),
        held_edge_length=0.3, fold_axis=np.array([0.0, -1.0, 0.0]))


def run(core, hand_fn, steps, force=None, start=(0.485, 0.25, 0.22)):
    force = np.zeros(3) if force is None else force
    st, log = FollowerState(), []
    plan = plan_along_minus_y()
    for i in range(steps):
        hp, hv = hand_fn(i * H)
        ee = st.p if st.started else np.array(start)
        st = core.step(st, hp, hv, plan, ee, force)
        log.append((hp - st.hand_to_corner, st.p.copy(), st.v.copy(), st.status))
    return st, log


def test_fold_geometry_accepts_W_suffix_and_rejects_garbage():
    p = plan_along_minus_y()
    g = fold_geometry(p)
    assert g.held_edge_length == 0.3
    q = types.SimpleNamespace(**{f"{k}_W" if k not in ("held_edge_length",) else k: v
                                 for k, v in vars(p).items()})
    np.testing.assert_allclose(fold_geometry(q).robot_start, p.robot_start)
    with pytest.raises(ValueError):
        fold_geometry(types.SimpleNamespace(held_edge_length=0.3))
    assert fold_geometry(None) is None


def test_yaw_quaternion_points_the_gripper_down():
    from drake_fold.control.diff_ik_core import quaternion_to_rotation
    R = quaternion_to_rotation(yaw_quaternion(0.7))
    np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-12)
    assert np.isclose(np.arctan2(R[1, 0], R[0, 0]), 0.7)


def test_yaw_tracker_respects_rate_and_acceleration():
    yaw, rate = 0.0, 0.0
    for _ in range(3000):
        new_yaw, new_rate = yaw_track_step(yaw, rate, 1.0, H, 0.6, 3.0)
        assert abs(new_rate) <= 0.6 + 1e-12 and abs(new_rate - rate) <= 3.0 * H + 1e-12
        yaw, rate = new_yaw, new_rate
    assert abs(yaw - 1.0) < 1e-3


@pytest.mark.parametrize("speed", [0.1, 0.4])
def test_mpc_follows_within_speed_accel_box_and_edge_length(speed):
    preset = load_preset("default")
    core = MpcFollowerCore(preset, H)
    hand0, hv = np.array([0.785, 0.25, 0.25]), np.array([0.0, -speed, 0.03])

    def hand(t):
        tt = min(t, 1.2)
        return hand0 + hv * tt, (hv if t < 1.2 else np.zeros(3))

    pretension = -preset.admittance.pretension * np.array([0.0, -1.0, 0.0])
    st, log = run(core, hand, 1200, force=pretension)  # the cloth pulls as desired
    m = preset.mpc
    corner, p, v, status = (np.array([x[i] for x in log]) for i in range(4))
    assert np.mean(status > 1) < 0.01  # solver failures (then: hold) are rare
    assert np.max(np.linalg.norm(v, axis=1)) <= m.max_speed + 1e-6
    assert np.max(np.abs(np.diff(v, axis=0))) <= m.max_acceleration * H + 1e-6
    # to solver tolerance (osqp eps 1e-5): well under a millimetre
    assert np.all(p >= core.mpc.box_lo - 5e-4) and np.all(p <= core.mpc.box_hi + 5e-4)
    if speed < 0.2:  # followable: the edge is never over-stretched, L (+ slack)
        assert np.max(np.linalg.norm(p - corner, axis=1)) <= 0.3 + 2e-3  # followable: ends one edge length from the corner, edge straight
        np.testing.assert_allclose(p[-1][:2], corner[-1][:2] + [-0.3, 0.0], atol=3e-3)


def test_mpc_core_edge_constraint_binds_against_a_far_reference():
    preset = load_preset("default").mpc
    core = CollaborativeMpcCore(preset)
    N = core.N
    corner = np.tile([0.7, 0.0, 0.25], (N, 1))
    ref = corner + [-0.5, 0.0, 0.0]  # asks for 0.5 m, the edge is 0.3 m
    p0 = np.array([0.45, 0.0, 0.25])
    x = None
    for _ in range(5):
        v, p, status = core.solve(p0, np.zeros(3), ref, np.zeros((N, 3)), corner, 0.3,
                                  warm=x)
        x = core.last_solution()
        assert status in (MPC_OK, 1)
    assert np.max(np.linalg.norm(p - corner, axis=1)) <= 0.3 + 1e-3


def test_no_plan_holds_and_reports():
    core = MpcFollowerCore(load_preset("default"), H)
    st = FollowerState()
    for _ in range(5):
        st = core.step(st, np.zeros(3), np.zeros(3), None, np.array([0.5, 0.0, 0.3]),
                       np.zeros(3))
    assert st.status == MPC_NO_PLAN
    np.testing.assert_allclose(st.target[:3], [0.5, 0.0, 0.3])


def test_nan_hand_holds_smoothly():
    core = MpcFollowerCore(load_preset("default"), H)
    hv = np.array([0.0, -0.15, 0.0])
    st, _ = run(core, lambda t: (np.array([0.785, 0.25, 0.25]) + hv * t, hv), 400)
    v_before = st.v.copy()
    st2 = core.step(st, np.full(3, np.nan), hv, plan_along_minus_y(), st.p, np.zeros(3))
    assert st2.status == 3
    assert np.linalg.norm(st2.v) < np.linalg.norm(v_before)
    assert np.max(np.abs(st2.v - v_before)) <= load_preset("default").mpc.max_acceleration * H + 1e-12


def test_admittance_offset_moves_the_robot_with_the_pull():
    preset = load_preset("default")
    core = MpcFollowerCore(preset, H)
    still = (np.array([0.785, 0.25, 0.25]), np.zeros(3))
    st0, _ = run(core, lambda t: still, 800)
    core2 = MpcFollowerCore(preset, H)
    st1, _ = run(core2, lambda t: still, 800, force=np.array([0.0, -8.0, 0.0]))
    # pulled along the fold (−y): the robot gives way, limited by the edge length
    assert st1.p[1] < st0.p[1] - 0.01
    corner = still[0] - st1.hand_to_corner
    assert np.linalg.norm(st1.p - corner) <= 0.3 + 2e-3


def test_follower_system_ports():
    from drake_fold.control.mpc import AdmittanceFollower, CollaborativeMpc
    from drake_fold.control.original import OriginalFollower
    preset = load_preset("default")
    for cls in (CollaborativeMpc, OriginalFollower, AdmittanceFollower):
        s = cls(preset)
        for name in ("hand_position_W", "hand_velocity_W", "fold_plan", "ee_position_W",
                     "force_W"):
            s.GetInputPort(name)
        assert s.GetOutputPort("ee_target_W").size() == 7
        assert s.GetOutputPort("ee_velocity_W").size() == 6
        assert s.GetOutputPort("mpc_status").size() == 1


def test_grip_offset_turns_with_the_hand_line():
    import dataclasses

    from drake_fold.control.mpc_core import FollowerState, grip_offset, heading

    s = dataclasses.replace(FollowerState(), hand_to_corner=np.array([0.05, 0.0, 0.03]),
                            hand_yaw0=heading(np.array([1.0, 0.0, -0.2])))
    turned = grip_offset(s, np.array([0.0, 2.0, 0.1]))  # the hand turned +90° about z
    np.testing.assert_allclose(turned, [0.0, 0.05, 0.03], atol=1e-12)
    np.testing.assert_allclose(grip_offset(s, np.array([1.0, 0.0, 0.0])), s.hand_to_corner)
    # Unknown headings keep the latched offset (a vertical or missing hand line).
    for line in (None, np.array([0.0, 0.0, 1.0]), np.array([np.nan, 0.0, 0.0])):
        np.testing.assert_allclose(grip_offset(s, line), s.hand_to_corner)
    unknown0 = dataclasses.replace(s, hand_yaw0=math.nan)
    np.testing.assert_allclose(grip_offset(unknown0, np.array([0.0, 1.0, 0.0])), s.hand_to_corner)


def test_frame_age_compensation_removes_the_30hz_staircase():
    """Hand at 0.1 m/s along −y seen through 30 Hz frames (the estimate holds between them):
    with the estimate's age added to the lead the commanded motion is smooth; without it the
    reference jumps by v/30 at every frame and the robot's acceleration is much rougher."""
    import dataclasses

    from drake_fold.control.mpc import estimate_age

    base = load_preset("default")
    rough = {}
    for on in (False, True):
        preset = dataclasses.replace(base, mpc=dataclasses.replace(
            base.mpc, frame_age_compensation=on, latency_compensation=0.05))
        core = MpcFollowerCore(preset, 0.004)
        st, plan, acc = FollowerState(), plan_along_minus_y(), []
        v_hand = np.array([0.0, -0.1, 0.0])
        for i in range(500):
            t = i * 0.004
            stamp = np.floor(t * 30.0) / 30.0  # last frame's capture time
            hp = np.array([0.785, 0.25, 0.22]) + v_hand * stamp
            age = estimate_age(t, np.array([stamp]), preset.mpc.max_extrapolation)
            v_old = st.v.copy()
            st = core.step(st, hp, v_hand, plan, st.p if st.started else
                           np.array([0.485, 0.25, 0.22]), np.zeros(3), hand_age=age)
            if i > 200:  # steady following (0.8–2 s)
                acc.append(np.linalg.norm(st.v - v_old) / 0.004)
        rough[on] = float(np.sqrt(np.mean(np.square(acc))))
    # Measured: 0.166 m/s² rms in steps, 0.004 with the age (0.002 for a continuous stream).
    assert rough[False] > 0.1 and rough[True] < 0.1 * rough[False], rough


def test_estimate_age_is_bounded_and_zero_when_unknown():
    from drake_fold.control.mpc import estimate_age

    assert estimate_age(2.0, np.array([1.9]), 0.4) == pytest.approx(0.1)
    assert estimate_age(2.0, np.array([0.0]), 0.4) == 0.4
    assert estimate_age(2.0, np.array([np.nan]), 0.4) == 0.0
    assert estimate_age(2.0, np.array([2.5]), 0.4) == 0.0
    assert estimate_age(2.0, None, 0.4) == 0.0


def test_stopping_box_is_the_array_expression_bit_for_bit():
    from drake_fold.control.mpc_qp import stopping_box

    rng = np.random.default_rng(17)
    box_lo, box_hi = np.array([0.3, -0.45, 0.215]), np.array([0.95, 0.45, 0.7])
    two_a = 3.0
    for k in range(3000):
        p0 = rng.uniform(0.0, 1.0, 3) * (box_hi - box_lo) * 1.4 + box_lo - 0.2 * (box_hi - box_lo)
        v0 = rng.normal(0.0, 0.3, 3)
        if k % 40 == 0:
            p0[rng.integers(3)] = np.nan
        d_stop = v0 * v0 / two_a
        want_lo = np.minimum(box_lo, p0 - np.where(v0 < 0.0, d_stop, 0.0))
        want_hi = np.maximum(box_hi, p0 + np.where(v0 > 0.0, d_stop, 0.0))
        lo, hi = stopping_box(p0.tolist(), v0.tolist(), box_lo.tolist(), box_hi.tolist(), two_a)
        np.testing.assert_array_equal(np.array(lo), want_lo)
        np.testing.assert_array_equal(np.array(hi), want_hi)
