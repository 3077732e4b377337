"""The task state machine (pure core) driven by a scripted kinematic cell."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_decision_kinematic_cell import LABELS, X_WC, Faults, KinematicCell, rectangle

from drake_fold.config.task import TaskConfig
from drake_fold.decision.phases import ControlMode, Phase, TaskInputs
from drake_fold.decision.task_core import task_step
from drake_fold.decision.task_state import TaskState

DT = 0.01
FULL_FOLD = [
    (Phase.Setup, Phase.WaitForOperator), (Phase.WaitForOperator, Phase.Decide),
    (Phase.Decide, Phase.RobotApproach), (Phase.RobotApproach, Phase.Grasp),
    (Phase.Grasp, Phase.Collaborate), (Phase.Collaborate, Phase.Release)]


class PureTask:
    def __init__(self, cfg: TaskConfig | None = None):
        self.cfg = cfg or TaskConfig()
        self.initial = TaskState()
        self.modes: list[tuple[float, int, np.ndarray, np.ndarray]] = []

    def step(self, state: TaskState, u: TaskInputs) -> TaskState:
        new = task_step(state, u, DT, self.cfg, X_WC)
        self.modes.append((u.t, new.mode, new.ee_target.copy(), u.hand_tip_W.copy()))
        return new


def transitions(state: TaskState) -> list[tuple[Phase, Phase]]:
    return [(e.phase_from, e.phase_to) for e in state.events]


@pytest.mark.parametrize("yaw_deg", [-20.0, 0.0, 25.0])
def test_two_folds_full_sequence(yaw_deg):
    cell = KinematicCell(rectangle(yaw=np.deg2rad(yaw_deg)), seed=int(yaw_deg) + 50)
    task = PureTask()
    final = cell.run(task, t_end=200.0, dt=DT)
    assert Phase(final.phase) == Phase.Done, final.events[-1]
    expected = FULL_FOLD + [(Phase.Release, Phase.Setup)] + FULL_FOLD + [(Phase.Release, Phase.Done)]
    assert transitions(final) == expected
    times = [e.t for e in final.events]
    assert times == sorted(times)
    decide = [e.reason for e in final.events if e.phase_from == Phase.Decide]
    assert "robot TR→BR" in decide[0] and "human TL" in decide[0]
    assert "robot BR→BL" in decide[1] and "human TR" in decide[1]
    assert "fold geometry" in final.events[7].reason  # fold 2 corners from the fold geometry
    assert final.fold_index == 1 and final.mode == ControlMode.DONE
    # The fold-2 corners are the once-folded sheet (a quarter of the way... half the area).
    from drake_fold.decision.corners import signed_area
    assert abs(signed_area(final.corners_W[:, :2])) == pytest.approx(0.075, rel=1e-6)


@pytest.mark.parametrize("park,park_position", [(True, []), (True, [0.30, 0.05, 0.65]),
                                                 (False, [0.30, 0.05, 0.65])])
def test_release_parks_the_gripper_at_the_park_position(park, park_position):
    cell = KinematicCell(rectangle(), seed=4)
    start = cell.ee.copy()
    task = PureTask(TaskConfig(park_after_release=park, park_position=list(park_position)))
    final = cell.run(task, t_end=200.0, dt=DT)
    assert Phase(final.phase) == Phase.Done
    # Empty park_position: where the gripper was when the task started.
    home = np.asarray(park_position) if park_position else start
    np.testing.assert_allclose(final.home_W, home, atol=1e-9)
    # Where the gripper was when fold 1 handed over to fold 2's Setup.
    t_next = next(e.t for e in final.events if e.phase_from == Phase.Release)
    target = next(m[2][:3] for m in task.modes if m[0] >= t_next - 1e-9)
    if park:
        assert np.linalg.norm(target - home) < 0.02
    else:
        assert np.linalg.norm(target - home) > 0.1  # it stays above the placed corner


@pytest.mark.parametrize("bad", [[0.3], [0.3, 0.0, 0.6, 1.0], [0.3, float("nan"), 0.6]])
def test_park_position_that_is_not_a_point_is_a_config_error(bad):
    from drake_fold.config.validation import ConfigError, validate
    with pytest.raises(ConfigError, match="park_position"):
        validate(TaskConfig(park_position=bad), "task")


def test_operator_holding_the_next_corner_before_the_wait_still_starts_fold_two():
    cell = KinematicCell(rectangle(), seed=6, faults=Faults(early_grab=True))
    task = PureTask()
    final = cell.run(task, t_end=200.0, dt=DT)
    assert Phase(final.phase) == Phase.Done, final.events[-1]
    # The hand was closed on the fold-2 corner before fold 2's wait began...
    t_wait2 = [e.t for e in final.events if e.phase_to == Phase.WaitForOperator][1]
    t_decide2 = [e.t for e in final.events if e.phase_to == Phase.Decide][1]
    # ...and, having been seen open after fold 1, it counts after the dwell.
    assert TaskConfig().grab.dwell - 1e-9 <= t_decide2 - t_wait2 < 1.5


def test_a_hand_still_closed_from_fold_one_does_not_start_fold_two():
    from drake_fold.decision.grab_detector import GrabState
    from drake_fold.decision.task_core import _setup

    cfg = TaskConfig()
    s = TaskState(phase=int(Phase.Setup), fold_index=1, grab=GrabState(armed=False))
    cell = KinematicCell(rectangle(), seed=7)
    plan_state = cell.run(PureTask(), t_end=200.0, dt=DT)
    s = dataclasses.replace(s, plan=plan_state.plan, corners_W=plan_state.corners_W, since=0.0)
    u = cell.inputs(cfg.refold_settle_time + 1.0, s)
    waiting = _setup(s, u, cfg, X_WC)
    assert Phase(waiting.phase) == Phase.WaitForOperator
    assert not waiting.grab.armed


def test_a_slow_person_laying_fold_one_onto_a_folded_corner_does_not_start_fold_two():
    """The robot may release before the person has laid their corner (both within end_radius):
    the person then carries it, hand closed and far from every corner of the folded cloth, and
    comes to rest on one of them. That is not a grab; the next grab needs the hand open first."""
    from drake_fold.decision.task_core import _setup
    from drake_fold.kinect_bodies import HandState

    cfg = TaskConfig()
    cell = KinematicCell(rectangle(), seed=7)
    done = cell.run(PureTask(), t_end=200.0, dt=DT)
    s = dataclasses.replace(TaskState(), phase=int(Phase.Setup), fold_index=1, plan=done.plan,
                            corners_W=done.corners_W, since=0.0)
    s = _setup(s, cell.inputs(cfg.refold_settle_time + 0.5, s), cfg, X_WC)
    assert Phase(s.phase) == Phase.WaitForOperator
    corners = np.asarray(s.corners_W)
    far = corners.mean(axis=0) + [0.0, 0.6, 0.2]  # mid-carry: away from every folded corner
    goal = corners[1] + [0.0, 0.0, 0.02]

    def feed(state, t0, n, tip, hand_state):
        for k in range(n):
            u = TaskInputs.from_vectors(t0 + k * DT, cell.camera_corners, tip, np.array(
                [0.0, 0.1, 0.0]), int(hand_state), 0.0, cell.ee, np.zeros(3), 0.0,
                np.zeros(5), 0)
            state = task_step(state, u, DT, cfg, X_WC)
        return state

    t = 2.0
    s = feed(s, t, 100, far, HandState.Closed)  # 1 s carrying, closed, far away
    s = feed(s, t + 1.0, 300, goal, HandState.Closed)  # 3 s closed and still on a corner
    assert Phase(s.phase) == Phase.WaitForOperator and not s.grab.armed
    s = feed(s, t + 4.0, 10, goal, HandState.Open)  # a 0.1 s flicker open is not enough
    assert not s.grab.armed
    s = feed(s, t + 4.1, int(cfg.hand_open_grace / DT) + 5, goal, HandState.Open)
    assert s.grab.armed and Phase(s.phase) == Phase.WaitForOperator
    s = feed(s, t + 5.0, int(cfg.grab.dwell / DT) + 10, goal, HandState.Closed)
    assert s.grabbed == 1
    grab = [e for e in s.events if e.phase_to == Phase.Decide]
    assert len(grab) == 1 and grab[0].t >= t + 5.0 + cfg.grab.dwell - 1e-9


@pytest.mark.parametrize("corners_from", ["layout", "camera"])
def test_a_slip_mid_fold_aborts_unless_the_camera_can_find_the_corner(corners_from):
    probe = KinematicCell(rectangle(), seed=8)
    t_collab = next(e.t for e in probe.run(PureTask(), t_end=200.0, dt=DT).events
                    if e.phase_to == Phase.Collaborate)
    # The force test alone: a gripper without tactile flags.
    cell = KinematicCell(rectangle(), seed=8,
                         faults=Faults(slip_after=t_collab + 0.6, no_tactile=True))
    from drake_fold.config.task import GraspConfig
    cfg = TaskConfig(corners_from=corners_from, grasp=GraspConfig(slip_test=True))
    final = cell.run(PureTask(cfg), t_end=200.0, dt=DT)
    slip = [e for e in final.events if "slip during the fold" in e.reason]
    assert slip, [e.reason for e in final.events]
    assert "load" in slip[0].reason
    assert slip[0].t - (t_collab + 0.6) < 1.5  # noticed within 1.5 s
    if corners_from == "layout":
        assert slip[0].phase_to == Phase.Abort and "unknown without the camera" in slip[0].reason
        assert Phase(final.phase) == Phase.Abort
    else:
        assert slip[0].phase_to == Phase.RobotApproach and "retry" in slip[0].reason


def test_the_fingers_losing_contact_mid_fold_abort_with_the_default_config():
    probe = KinematicCell(rectangle(), seed=8)
    t_collab = next(e.t for e in probe.run(PureTask(), t_end=200.0, dt=DT).events
                    if e.phase_to == Phase.Collaborate)
    cell = KinematicCell(rectangle(), seed=8, faults=Faults(slip_after=t_collab + 0.6))
    final = cell.run(PureTask(), t_end=200.0, dt=DT)
    slip = [e for e in final.events if "slip during the fold" in e.reason]
    assert slip, [e.reason for e in final.events]
    assert "no finger contact" in slip[0].reason and slip[0].phase_to == Phase.Abort
    # Noticed after contact_slip_time (0.1 s) plus at most a tick or two.
    assert 0.1 <= slip[0].t - (t_collab + 0.6) <= 0.1 + 3 * DT
    assert Phase(final.phase) == Phase.Abort


def test_a_held_fold_with_contact_flags_completes_both_folds():
    final = KinematicCell(rectangle(), seed=8).run(PureTask(), t_end=200.0, dt=DT)
    assert not [e for e in final.events if "slip" in e.reason]
    assert Phase(final.phase) == Phase.Done


@pytest.mark.parametrize("short_by, finishes", [(0.015, True), (0.06, False)])
def test_release_rise_accepts_an_arm_that_settles_near_its_goal(short_by, finishes):
    from drake_fold.decision.task_fold import release_step

    cfg = TaskConfig(park_after_release=False, release_timeout=6.0)
    goal = np.array([0.39, -0.23, 0.276])
    s = TaskState(phase=int(Phase.Release), fold_index=1, release_step=2, since=0.0,
                  waypoints=(tuple(goal),), target_W=tuple(goal), end_since=float("nan"))
    cell = KinematicCell(rectangle(), seed=9)
    stuck = goal + [short_by, 0.0, 0.0]  # a wrist at its limit: the arm stops short
    t = 0.0
    while Phase(s.phase) == Phase.Release and t < 10.0:
        u = dataclasses.replace(cell.inputs(t, s), ee_position_W=stuck)
        s = release_step(s, u, DT, cfg)
        t += DT
    if finishes:
        assert Phase(s.phase) == Phase.Done
        assert cfg.release_settle_time <= t < cfg.release_settle_time + 0.1
    else:
        assert Phase(s.phase) == Phase.Abort and "release not finished" in s.events[-1].reason


@pytest.mark.parametrize("short_by, opens", [(0.015, True), (0.06, False)])
def test_release_place_opens_where_a_blocked_arm_settles(short_by, opens):
    from drake_fold.control.grasp_core import GRIPPER_OPEN
    from drake_fold.decision.task_fold import release_step

    cfg = TaskConfig(release_timeout=6.0)
    goal = np.array([0.388, -0.232, 0.216])
    s = TaskState(phase=int(Phase.Release), fold_index=1, release_step=0, since=0.0,
                  waypoints=(tuple(goal),), target_W=tuple(goal), end_since=float("nan"))
    cell = KinematicCell(rectangle(), seed=9)
    stuck = goal + [0.0, short_by, 0.0]  # a wrist at its limit short of the place point
    t = 0.0
    while s.release_step == 0 and Phase(s.phase) == Phase.Release and t < 10.0:
        u = dataclasses.replace(cell.inputs(t, s), ee_position_W=stuck)
        s = release_step(s, u, DT, cfg)
        t += DT
    if opens:
        assert s.release_step == 1 and np.allclose(s.gripper, GRIPPER_OPEN)
        assert cfg.release_settle_time <= t < cfg.release_settle_time + 0.1
    else:
        assert Phase(s.phase) == Phase.Abort and "release not finished" in s.events[-1].reason


def test_ee_target_is_pointing_down_with_grasp_yaw():
    cell = KinematicCell(rectangle(), seed=3)
    task = PureTask()
    cell.run(task, t_end=200.0, dt=DT)
    q = [m[2][3:] for m in task.modes if m[1] == ControlMode.POSE]
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RotationMatrix
    R = RotationMatrix(Quaternion(q[-1] / np.linalg.norm(q[-1]))).matrix()
    np.testing.assert_allclose(R[:, 2], [0.0, 0.0, -1.0], atol=1e-12)


def test_operator_opens_hand_mid_fold_holds_then_aborts():
    cell = KinematicCell(rectangle(), faults=Faults(open_hand_mid_fold_at=0.4), seed=4)
    task = PureTask()
    final = cell.run(task, t_end=200.0, dt=DT)
    assert Phase(final.phase) == Phase.Abort
    hold = [e for e in final.events if e.phase_to == Phase.Hold]
    assert hold and hold[0].reason == "operator opened the hand mid-fold"
    assert final.events[-1].phase_from == Phase.Hold and "held for more than" in (
        final.events[-1].reason)
    # From the first sample with the hand open, the robot holds: mode HOLD, target fixed.
    t_hold = hold[0].t
    after = [m for m in task.modes if m[0] >= t_hold]
    assert all(m[1] == ControlMode.HOLD for m in after)
    targets = np.array([m[2][:3] for m in after])
    assert np.max(np.abs(targets - targets[0])) < 1e-12
    hands = np.array([m[3] for m in after])
    assert np.linalg.norm(targets[0] - hands[-1]) > 0.05  # not moved towards the (stale) hand


def test_mode_drops_to_hold_on_the_first_open_sample():
    cfg = TaskConfig(hand_open_grace=0.5)
    cell = KinematicCell(rectangle(), faults=Faults(open_hand_mid_fold_at=0.5), seed=5)
    task = PureTask(cfg)
    final = cell.run(task, t_end=200.0, dt=DT)
    t_hold = next(e.t for e in final.events if e.phase_to == Phase.Hold)
    grace = [m for m in task.modes if t_hold - 0.5 + 1e-9 <= m[0] < t_hold]
    assert len(grace) >= 45 and all(m[1] == ControlMode.HOLD for m in grace)


def test_tracking_lost_mid_fold_holds():
    cell = KinematicCell(rectangle(), faults=Faults(lose_tracking_at=0.3), seed=6)
    final = cell.run(PureTask(), t_end=200.0, dt=DT)
    reasons = [e.reason for e in final.events if e.phase_to == Phase.Hold]
    assert reasons == ["hand tracking lost mid-fold"]
    assert Phase(final.phase) == Phase.Abort


def test_hand_out_of_view_while_the_robot_approaches_does_not_stop_the_task():
    """The arm on its way to the corner hides the hand from the overhead Kinect: the approach
    and the grasp go on, and both folds complete."""
    cell = KinematicCell(rectangle(), faults=Faults(lost_while_approaching=True), seed=6)
    final = cell.run(PureTask(), t_end=200.0, dt=DT)
    assert not [e for e in final.events if e.phase_to == Phase.Hold]
    assert Phase(final.phase) == Phase.Done


def _run_until(cell, task, phase: Phase):
    """Step the task and the cell from the start until the task enters ``phase``."""
    state, t = task.initial, 0.0
    while Phase(state.phase) != phase:
        state = task.step(state, cell.inputs(t, state))
        cell.advance(t, DT, state)
        t += DT
    return state, t


def test_safety_hold_during_the_grasp_resumes_with_the_hand_out_of_view():
    """A one-sample safety hold (an F/T sample late) during the grasp, the arm hiding the
    hand: the task resumes the approach instead of waiting for the hand until it aborts."""
    cell = KinematicCell(rectangle(), faults=Faults(lost_while_approaching=True), seed=6)
    task = PureTask()
    state, t = _run_until(cell, task, Phase.Grasp)
    cell.faults.safety_hold_between = (t, t + 0.02)
    final = cell.run_from(task, state, t, t_end=200.0, dt=DT)
    holds = [e for e in final.events if e.phase_to == Phase.Hold]
    assert [e.reason for e in holds] == ["safety supervisor: hold"]
    assert Phase(final.phase) == Phase.Done


def test_hand_seen_open_while_the_robot_approaches_holds():
    cell = KinematicCell(rectangle(), seed=6)
    task = PureTask()
    state, t = _run_until(cell, task, Phase.RobotApproach)
    cell.hand_closed = False  # the person lets go of their corner
    for _ in range(100):
        state = task.step(state, cell.inputs(t, state))
        t += DT
    assert Phase(state.phase) == Phase.Hold
    assert state.events[-1].reason == "operator opened the hand before the robot's grasp"


def test_never_grabs_aborts_after_the_wait_timeout():
    cfg = TaskConfig(wait_timeout=8.0)
    cell = KinematicCell(rectangle(), faults=Faults(never_grab=True))
    task = PureTask(cfg)
    final = cell.run(task, t_end=60.0, dt=DT)
    assert transitions(final) == [(Phase.Setup, Phase.WaitForOperator),
                                  (Phase.WaitForOperator, Phase.Abort)]
    assert "did not grab a corner within 8.0 s" in final.events[-1].reason
    assert final.events[-1].t == pytest.approx(8.0, abs=0.05)
    assert all(m[1] == ControlMode.HOLD for m in task.modes)


def test_no_contact_retries_once_then_aborts():
    cfg = TaskConfig()
    cell = KinematicCell(rectangle(), faults=Faults(no_contact=True), seed=8)
    final = cell.run(PureTask(cfg), t_end=300.0, dt=DT)
    grasp_exits = [e for e in final.events if e.phase_from == Phase.Grasp]
    assert [e.phase_to for e in grasp_exits] == [Phase.RobotApproach, Phase.Abort]
    assert "no contact within travel" in grasp_exits[0].reason and "retry 1" in grasp_exits[0].reason
    assert "no attempts left (2)" in grasp_exits[1].reason


@pytest.mark.parametrize("tactile, why", [(True, "corner not held: no finger contact"),
                                           (False, "corner not lifted")])
def test_corner_not_lifted_detected(tactile, why):
    cell = KinematicCell(rectangle(), faults=Faults(no_load=True, no_tactile=not tactile),
                         seed=9)
    final = cell.run(PureTask(), t_end=300.0, dt=DT)
    grasp_exits = [e for e in final.events if e.phase_from == Phase.Grasp]
    assert len(grasp_exits) == 2 and all(why in e.reason for e in grasp_exits)
    assert Phase(final.phase) == Phase.Abort


def test_a_retry_pinches_deeper_inside_the_corner():
    """Closed loop, seeds 13 and 18: the fold-2 crease corner lay 3–5 cm inside its planned
    place and the first pinch caught nothing; the retry aims ``retry_extra_inset`` deeper."""
    cfg = TaskConfig()
    cell = KinematicCell(rectangle(), faults=Faults(no_load=True), seed=9)
    task, approaches = PureTask(cfg), []
    state, t = task.initial, 0.0
    while t < 300.0 and Phase(state.phase) != Phase.Abort:
        new = task.step(state, cell.inputs(t, state))
        if Phase(new.phase) == Phase.RobotApproach and Phase(state.phase) != Phase.RobotApproach:
            approaches.append((np.asarray(new.grasp_W), np.asarray(new.inward_W)))
        state = new
        cell.advance(t, DT, state)
        t += DT
    assert len(approaches) == 2
    (g1, inward), (g2, _) = approaches
    np.testing.assert_allclose(g2 - g1, cfg.grasp.retry_extra_inset * inward, atol=1e-9)


def test_safety_hold_resumes_and_abort_is_terminal():
    cell = KinematicCell(rectangle(), faults=Faults(safety_hold_between=(4.0, 6.0)), seed=10)
    final = cell.run(PureTask(), t_end=200.0, dt=DT)
    hold = [e for e in final.events if Phase.Hold in (e.phase_from, e.phase_to)]
    assert hold[0].reason == "safety supervisor: hold"
    assert hold[1].phase_from == Phase.Hold and "resume" in hold[1].reason
    assert Phase(final.phase) == Phase.Done
    s = TaskState()
    u = KinematicCell(rectangle()).inputs(0.0, s)
    a = task_step(s, dataclasses.replace(u, safety_status=2), DT, TaskConfig(), X_WC)
    assert Phase(a.phase) == Phase.Abort and a.events[-1].reason == "safety supervisor: abort"
    assert task_step(a, u, DT, TaskConfig(), X_WC) is a


def test_bad_inputs_are_safe():
    s = TaskState()
    cell = KinematicCell(rectangle())
    u = cell.inputs(0.0, s)
    bad = TaskInputs.from_vectors(0.0, np.full(12, np.nan), [np.nan] * 3, [0, 0, 0], np.nan, 0,
                                  [0.4, 0.0, 0.5], [0, 0, 0], np.nan, np.zeros(5), np.nan)
    assert bad.tracking_lost and bad.hand_state == 0 and bad.safety_status == 1
    h = task_step(s, bad, DT, TaskConfig(), X_WC)
    assert Phase(h.phase) == Phase.Hold and h.events[-1].reason == "safety supervisor: hold"
    h2 = task_step(s, dataclasses.replace(u, ee_position_W=np.array([np.nan, 0, 0])), DT,
                   TaskConfig(), X_WC)
    assert h2.events[-1].reason == "end-effector position not finite"
    cfg = TaskConfig(setup_timeout=1.0)
    s = TaskState()
    for k in range(150):
        s = task_step(s, dataclasses.replace(u, t=k * DT, cloth_corners_W=np.full((4, 3), np.nan)),
                      DT, cfg, X_WC)
    assert Phase(s.phase) == Phase.Abort and "no valid cloth corners" in s.events[-1].reason
    assert LABELS == ("BR", "BL", "TL", "TR")


def _inputs(t: float, ee_yaw: float) -> TaskInputs:
    return TaskInputs.from_vectors(t, np.zeros(12), np.array([0.8, 0.2, 0.3]), np.zeros(3), 3,
                                   0.0, np.array([0.5, 0.1, 0.3]), np.zeros(3), 0.0, np.zeros(5),
                                   0, ee_yaw)


def test_stopping_in_the_fold_keeps_the_gripper_yaw_the_follower_gave_it():
    """In Collaborate the follower turns the wrist; an abort or a hold must not swing it back to
    the task's grasp-time quaternion. A hold before the fold keeps the task's (the goal)."""
    from drake_fold.control.grasp_core import down_quaternion_wxyz
    from drake_fold.decision.task_state import abort, enter_hold

    grasp_q = tuple(float(v) for v in down_quaternion_wxyz(0.3))
    collab = TaskState(phase=int(Phase.Collaborate), quat_wxyz=grasp_q)
    for stop in (lambda s, u: abort(s, u, "test"), lambda s, u: enter_hold(s, u, "test")):
        out = stop(collab, _inputs(1.0, -0.9))
        np.testing.assert_allclose(out.quat_wxyz, down_quaternion_wxyz(-0.9))
        np.testing.assert_allclose(out.target_W, [0.5, 0.1, 0.3])
    approach = TaskState(phase=int(Phase.RobotApproach), quat_wxyz=grasp_q)
    assert enter_hold(approach, _inputs(1.0, -0.9), "test").quat_wxyz == grasp_q
    assert abort(collab, _inputs(1.0, float("nan")), "test").quat_wxyz == grasp_q  # unknown yaw


def test_one_open_sample_does_not_arm_the_next_grab():
    """A one-frame hand-state flip while the person still holds the last corner (Release) must
    not arm the next grab; the hand seen open for hand_open_grace does."""
    from drake_fold.decision.task_core import _arm_when_seen_open
    from drake_fold.kinect_bodies import HandState

    cfg = TaskConfig()
    cell = KinematicCell(rectangle(), seed=1)
    s = dataclasses.replace(TaskState(), phase=int(Phase.Release))
    u = cell.inputs(0.0, s)
    closed = dataclasses.replace(u, hand_state=HandState.Closed)
    s = _arm_when_seen_open(s, dataclasses.replace(u, t=10.0, hand_state=HandState.Open), cfg)
    s = _arm_when_seen_open(s, dataclasses.replace(closed, t=10.04), cfg)
    assert not s.grab.armed
    for k in range(30):
        s = _arm_when_seen_open(s, dataclasses.replace(u, t=11.0 + 0.01 * k,
                                                       hand_state=HandState.Open), cfg)
    assert s.grab.armed


class _ReachStandIn:
    """A reach model for the pure core: every pose farther than ``x_max`` along W x is out of
    reach by the excess (the real IK is tested in test_control_reach.py)."""

    class preset:  # noqa: N801 (the attribute the task reads)
        path_samples = 2

    def __init__(self, x_max: float):
        self.x_max = x_max
        self.calls = 0

    def check(self, poses):
        from drake_fold.control.reach_poses import PlanReach, PoseReach

        self.calls += 1
        return PlanReach(tuple(PoseReach(p, p.p_W[0] <= self.x_max,
                                         max(0.0, p.p_W[0] - self.x_max)) for p in poses))


def _decide_events(reach, seed=11):
    cell = KinematicCell(rectangle(), seed=seed)
    task = PureTask()
    task.step = lambda state, u: task_step(state, u, DT, task.cfg, X_WC, reach)
    final = cell.run(task, t_end=60.0, dt=DT)
    return final, [e for e in final.events if e.phase_from == Phase.Decide]


def test_a_plan_out_of_reach_is_re_planned_the_other_way():
    # The rectangle's far side (x = 0.785) is out of reach: fold 1's robot corner TR is there;
    # the other edge from TL runs to BL, on the near side.
    from test_decision_kinematic_cell import rectangle as rect

    far_x = float(np.max(rect()[:, 0]))
    final, decided = _decide_events(_ReachStandIn(far_x - 0.05))
    assert decided and decided[0].phase_to == Phase.RobotApproach, decided
    import re

    assert re.search(r"re-planned the other way \(robot corner TR: grasp out of reach by "
                     r"\d+\.\d cm", decided[0].reason), decided[0].reason
    first = next(e for e in final.events if e.phase_to == Phase.Grasp)
    assert first  # the re-planned corner was approached and grasped: it lies within reach
    assert "robot BL" in decided[0].reason and Phase(final.phase) == Phase.Done


def test_a_corner_out_of_reach_both_ways_is_refused_at_once_and_the_robot_stays():
    final, decided = _decide_events(_ReachStandIn(0.0))  # nothing is reachable
    assert decided and decided[0].phase_to == Phase.Hold
    assert "refused, out of the arm's reach" in decided[0].reason
    assert "out of reach by" in decided[0].reason
    t_wait = next(e.t for e in final.events if e.phase_to == Phase.Decide)
    assert decided[0].t - t_wait <= 0.011  # on the Decide tick itself
    assert not any(e.phase_to in (Phase.RobotApproach, Phase.Grasp) for e in final.events)


def test_task_inputs_from_vectors_equals_the_dataclass():
    rng = np.random.default_rng(2)
    for tip in (rng.normal(size=3), np.array([np.nan, 0.0, 0.0]), [0.1, 0.2, 0.3]):
        args = (rng.normal(size=12), tip, rng.normal(size=3), np.array([3.0]), np.array([0.0]),
                rng.normal(size=3), rng.normal(size=3), np.array([0.5]), np.zeros(5),
                np.array([np.nan]), np.array([0.3]), np.ones(3))
        u = TaskInputs.from_vectors(1.5, *args)
        ref = TaskInputs(**vars(u))
        assert vars(ref).keys() == vars(u).keys()
        assert u.tracking_lost == (not np.all(np.isfinite(tip)))
        assert u.safety_status == 1 and u.hand_state == 3
    with pytest.raises(ValueError):
        TaskInputs.from_vectors(0.0, *((np.zeros(12), np.zeros(4)) + args[2:]))
