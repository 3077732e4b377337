"""Reactions added for the fault suite: the task manager, the safety supervisor, the follower."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_decision_kinematic_cell import Faults, KinematicCell, rectangle

from drake_fold import kinematics as kin
from drake_fold.config.task import TaskConfig
from drake_fold.control.mpc_qp import MPC_SOLVER_FAILED
from drake_fold.control.presets import load_preset
from drake_fold.control.safety_core import STATUS_HOLD, STATUS_OK, SafetyCore, SafetyInputs
from drake_fold.decision.phases import Phase
from drake_fold.decision.task_core import task_step
from drake_fold.decision.task_state import TaskState

DT = 0.01


class _Task:
    def __init__(self, cfg: TaskConfig):
        self.cfg, self.initial = cfg, TaskState()

    def step(self, state, u):
        from test_decision_kinematic_cell import X_WC

        return task_step(state, u, DT, self.cfg, X_WC)


def _collaborate_start(seed: int) -> float:
    final = KinematicCell(rectangle(), seed=seed).run(_Task(TaskConfig()), t_end=200.0, dt=DT)
    return next(e.t for e in final.events if e.phase_to == Phase.Collaborate)


def test_operator_finishing_the_fold_during_a_hold_lets_the_robot_place_its_corner():
    """A safety hold long enough for the person to lay their corner on its end: the robot
    then places its own corner (Release) instead of waiting for the hand to come back."""
    t_c = _collaborate_start(seed=10)
    cell = KinematicCell(rectangle(), faults=Faults(safety_hold_between=(t_c + 0.3, t_c + 6.0)),
                         seed=10)
    final = cell.run(_Task(TaskConfig()), t_end=200.0, dt=DT)
    out_of_hold = [e for e in final.events if e.phase_from == Phase.Hold]
    assert out_of_hold and out_of_hold[0].phase_to == Phase.Release
    assert "operator finished the fold during the hold" in out_of_hold[0].reason
    assert out_of_hold[0].t >= t_c + 6.0 + TaskConfig().resume_dwell - 1e-9
    assert Phase(final.phase) == Phase.Done


def test_a_short_hold_still_resumes_collaborating():
    t_c = _collaborate_start(seed=10)
    cell = KinematicCell(rectangle(), faults=Faults(safety_hold_between=(t_c + 0.3, t_c + 0.6)),
                         seed=10)
    final = cell.run(_Task(TaskConfig()), t_end=200.0, dt=DT)
    out_of_hold = [e for e in final.events if e.phase_from == Phase.Hold]
    assert out_of_hold[0].phase_to == Phase.Collaborate
    assert Phase(final.phase) == Phase.Done


def _safety(period=0.004):
    return SafetyCore(load_preset("default").safety, period)


def test_tracking_error_holds_and_rejoins_the_measurement():
    core = _safety()
    q0 = np.deg2rad([0.0, -35.0, 0.0, 85.0, 0.0, -60.0, 0.0])
    s = core.start(q0)
    t = 1.0
    # The command moves, the measurement is frozen (robot link lost).
    for k in range(600):
        q_cmd = q0 + np.r_[0.3 * min(1.0, k / 400.0), np.zeros(6)]
        s = core.step(s, t, SafetyInputs(q_command=q_cmd, q_measured=q0, v_estimated=np.zeros(7)))
        t += core.h
        if s.status != STATUS_OK:
            break
    assert s.status == STATUS_HOLD
    assert [c for _, c, _ in s.events] == ["tracking_error"]
    limit = np.deg2rad(load_preset("default").safety.tracking_error_deg)
    assert abs(s.q_out[0] - q0[0]) <= limit + kin.V_MAX[0] * core.h
    # While frozen, the output stays near the measured joints (no stale pull on relink).
    worst = 0.0
    for _ in range(1000):
        s = core.step(s, t, SafetyInputs(q_command=q_cmd, q_measured=q0, v_estimated=np.zeros(7)))
        t += core.h
        worst = max(worst, float(np.max(np.abs(s.q_out - q0))))
    # bounded by the limit plus the braking distance from the re-join speed (twice, a margin)
    v_res = kin.V_MAX[0] * core.preset.resume_speed_fraction
    assert worst <= limit + v_res**2 / core.decel
    assert "tracking_error_cleared" in [c for _, c, _ in s.events]


def test_normal_tracking_lag_is_not_a_tracking_error():
    core = _safety()
    q0 = np.deg2rad([0.0, -35.0, 0.0, 85.0, 0.0, -60.0, 0.0])
    s = core.start(q0)
    t, q_meas = 1.0, q0.copy()
    for k in range(300):
        q_cmd = q0 + np.r_[0.2 * np.sin(k * core.h), np.zeros(6)]
        s = core.step(s, t, SafetyInputs(q_command=q_cmd, q_measured=q_meas,
                                         v_estimated=np.zeros(7)))
        q_meas = q_meas + core.h / 0.05 * (s.q_out - q_meas)  # a servo with a 50 ms lag
        t += core.h
    assert s.status == STATUS_OK
    assert not any(c == "tracking_error" for _, c, _ in s.events)


def test_follower_solver_fault_brakes_with_status_failed():
    from drake_fold.control.mpc import CollaborativeMpc, MpcFollowerCore

    preset = load_preset("default")
    core = MpcFollowerCore(preset, preset.period)
    mpc = CollaborativeMpc(preset)
    with pytest.raises(ValueError):
        from drake_fold.control.mpc import AdmittanceFollower

        AdmittanceFollower(preset).inject_solver_failures([(0.0, 1.0)])
    mpc.inject_solver_failures([(1.0, 2.0)])
    assert mpc._solver_faults == ((1.0, 2.0),)
    from drake_fold.control.mpc_core import FollowerState

    plan = dataclasses.make_dataclass("P", ["fold_axis_W", "human_corner_W", "robot_start_W",
                                            "robot_end_W", "human_end_W", "held_edge_length"])(
        np.array([1.0, 0.0, 0.0]), np.array([0.7, 0.2, 0.2]), np.array([0.7, -0.2, 0.2]),
        np.array([0.5, -0.2, 0.2]), np.array([0.5, 0.2, 0.2]), 0.4)
    ee = np.array([0.7, -0.2, 0.3])
    hand = np.array([0.7, 0.2, 0.3])
    s = FollowerState()
    for _ in range(5):
        s = core.step(s, hand, np.array([0.05, 0.0, 0.0]), plan, ee, np.zeros(3), 0.0)
    assert s.status != MPC_SOLVER_FAILED
    v_before = np.array(s.v)
    failed = core.step(s, hand, np.array([0.05, 0.0, 0.0]), plan, ee, np.zeros(3), 0.0,
                       solver_fault=True)
    assert failed.status == MPC_SOLVER_FAILED
    assert np.linalg.norm(failed.v) <= np.linalg.norm(v_before) + 1e-12


def test_hand_tracker_reports_lost_when_frames_stop():
    """A Kinect dropout: no new frame for longer than tracking_lost_after → tracking_lost and
    hand state Unknown (the task then cannot resume on the last, stale estimate)."""
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator

    from drake_fold.config.estimation import tracker_preset
    from drake_fold.estimation.hand_tracker import HandTracker
    from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame, HandState

    cfg = tracker_preset("tuned")
    tracker = HandTracker(cfg, RigidTransform(), 1.0 / 60.0)
    sim = Simulator(tracker)
    ctx = sim.get_mutable_context()
    tracker.get_hand_state_classified_input_port().FixValue(ctx, np.full(2, np.nan))
    base = np.asarray(cfg.operator_point_W) + 0.01 * np.arange(NUM_JOINTS)[:, None]

    def frame(t):
        body = Body(body_id=1, positions=base + [0.05 * t, 0.0, 0.0],
                    tracking=np.full(NUM_JOINTS, 2), hand_right=int(HandState.Closed),
                    hand_left=int(HandState.Open), hand_right_confidence=1)
        return BodyFrame(timestamp=t, bodies=[body])

    port = tracker.get_body_frames_input_port()
    for k in range(30):
        port.FixValue(ctx, AbstractValue.Make(frame(k / 30.0)))
        sim.AdvanceTo((k + 1) / 30.0)
    lost = tracker.get_output("tracking_lost")
    state = tracker.get_output("hand_state")
    assert lost.Eval(ctx)[0] == 0.0 and state.Eval(ctx)[0] == HandState.Closed
    sim.AdvanceTo(1.0 + 0.9 * cfg.tracking_lost_after)  # the last frame stays on the port
    assert lost.Eval(ctx)[0] == 0.0
    sim.AdvanceTo(1.0 + cfg.tracking_lost_after + 0.05)
    assert lost.Eval(ctx)[0] == 1.0 and state.Eval(ctx)[0] == HandState.Unknown
    port.FixValue(ctx, AbstractValue.Make(frame(ctx.get_time())))  # the stream comes back
    sim.AdvanceTo(ctx.get_time() + 0.05)
    assert lost.Eval(ctx)[0] == 0.0


def test_a_hand_that_went_away_during_a_hold_does_not_resume_the_fold():
    """Seen beyond resume_radius of its anchor during the hold, the hand that comes back (to grab
    the next corner, say) does not restart the interrupted fold: the hold times out instead."""
    from test_decision_kinematic_cell import X_WC

    cfg = TaskConfig()
    t_c = _collaborate_start(seed=10)

    class StopInHold(_Task):
        def step(self, state, u):
            new = super().step(state, u)
            if Phase(new.phase) == Phase.Hold:
                raise StopIteration(new, u)
            return new

    cell = KinematicCell(rectangle(), faults=Faults(safety_hold_between=(t_c + 0.3, 1e9)),
                         seed=10)
    with pytest.raises(StopIteration) as stop:
        cell.run(StopInHold(cfg), t_end=200.0, dt=DT)
    s, u = stop.value.args
    anchor = np.asarray(s.hand_anchor_W)
    ok = dataclasses.replace(u, safety_status=0)

    def hold_from(s, hand, until):
        t = ok.t
        while t < until:
            t += DT
            s = task_step(s, dataclasses.replace(ok, t=t, hand_tip_W=hand), DT, cfg, X_WC)
        return s

    # Control: the hand stays at its anchor → the fold resumes.
    back = hold_from(s, anchor, ok.t + 2.0)
    assert Phase(back.phase) == Phase.Collaborate
    # The hand is seen away, then comes back to the anchor → no resume; Abort at the timeout.
    away = hold_from(s, anchor + [0.0, cfg.resume_radius + 0.05, 0.0], ok.t + 0.2)
    assert away.left_anchor and Phase(away.phase) == Phase.Hold
    final = hold_from(away, anchor, ok.t + cfg.hold_timeout + 1.0)
    assert Phase(final.phase) == Phase.Abort
    assert "held for more than" in final.events[-1].reason


def test_a_window_cut_short_by_the_corner_coming_down_is_not_judged():
    """Under slip_min_height the window restarts without a verdict (lay-down or pick-up)."""
    from drake_fold.config.task import GraspConfig
    from drake_fold.control.grasp_core import SlipMonitor, update_slip

    cfg = GraspConfig(slip_test=True)
    base = np.zeros(3)
    high, low = cfg.slip_min_height + 0.02, 0.0
    m, t = SlipMonitor(armed=True), 0.0  # a held window before
    while t < 0.7 * cfg.slip_time:  # nothing held, 0.35 s in the air
        m, slipped, _ = update_slip(m, t, np.zeros(3), base, high, cfg)
        assert not slipped
        t += DT
    m, slipped, mean = update_slip(m, t, np.zeros(3), base, low, cfg)
    assert not slipped and math.isnan(mean) and m.n == 0 and m.armed
    for _ in range(int(cfg.slip_time / DT) + 2):  # a full window in the air is judged
        t += DT
        m, slipped, mean = update_slip(m, t, np.zeros(3), base, high, cfg)
        if slipped:
            break
    assert slipped and mean < cfg.slip_force

