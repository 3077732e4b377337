"""The two-fold task as a pure state machine: ``task_step(state, inputs, dt, cfg, X_WC)``.

:class:`TaskState` is immutable; the :class:`~drake_fold.decision.task_manager.TaskManager`
LeafSystem keeps it in abstract state and calls :func:`task_step` from a periodic event. The
phases and their exits (every exit is logged as a :class:`TaskEvent` with time and reason):

* Setup → WaitForOperator when the cloth corners are valid (fold 2: after a settle time, the
  re-detected corners if they agree with the fold geometry, else the geometry); timeout → Abort.
* WaitForOperator → Decide when the grab detector fires; timeout ("never grabbed") → Abort.
* Decide → RobotApproach with a :class:`FoldPlan`; no usable hand line within a timeout → Abort.
* RobotApproach → Grasp at the pre-grasp pose; timeout → Abort.
* Grasp → Collaborate when the grasp core reports DONE; failure → one retry, then Abort.
* Collaborate → Release when hand and robot are at their end corners (or the hand opens there);
  the hand opening elsewhere or tracking lost → Hold; slip → retry, then Abort.
* Release → Setup (next fold) or Done.
* Any phase → Hold on safety HOLD, a non-finite ee position, or (when the operator must hold the
  cloth) an open hand / lost tracking; Hold → the interrupted phase when all is well for
  ``resume_dwell``, → Abort after ``hold_timeout``. Safety ABORT → Abort from anywhere.

The robot is never sent towards the hand by this machine: the only hand-derived behaviour is
``control_mode = COLLABORATE``, and it drops to HOLD on the first sample with the hand open or
lost (before the grace time turns that into the Hold phase).
"""

from __future__ import annotations

import math

import numpy as np

from drake_fold.config.task import TaskConfig
from drake_fold.control.grasp_core import (
    ContactWatch,
    GraspState,
    GraspStep,
    SlipMonitor,
    corner_bisector_W,
    down_quaternion_wxyz,
    grasp_begin,
    grasp_gripper_command,
    grasp_point_W,
    grasp_update,
    grasp_yaw,
    pinch_command,
    quat_multiply,
    ramp_toward,
    watch_contact,
)
from drake_fold.control.reach_poses import plan_poses
from drake_fold.decision.fold_plan import choose_refold_corners, folded_corners, plan_fold
from drake_fold.decision.grab_detector import GrabState, update_grab
from drake_fold.decision.phases import ControlMode, Phase, SafetyStatus, TaskInputs
from drake_fold.decision.task_fold import collaborate_step, place_point, place_point_W, release_step
from drake_fold.decision.task_state import (
    HOLDING_PHASES,
    TRACKING_LOST,
    TaskState,
    abort,
    enter_hold,
    float_tuple,
    labelled_corners,
    operator_problem,
    retry_or_abort,
    start_approach,
    transition,
)
from drake_fold.kinect_bodies import HandState
from drake_fold.numerics import vec
from drake_fold.numerics.frozen import replace

#: Phase by code (``Phase(code)`` costs microseconds; any other code still goes through it).
_PHASES = {int(p): p for p in Phase}


def _setup(s: TaskState, u: TaskInputs, cfg: TaskConfig, X_WC: object) -> TaskState:
    t = u.t
    if s.fold_index == 0:
        corners, problem = labelled_corners(u, X_WC)
        if corners is not None:
            return transition(s, t, Phase.WaitForOperator, "cloth corners known",
                              corners_W=corners, grab=GrabState())
        if t - s.since > cfg.setup_timeout:
            return abort(s, u, f"no valid cloth corners within {cfg.setup_timeout} s: {problem}")
        return s
    if t - s.since < cfg.refold_settle_time:
        return s
    predicted = folded_corners(s.plan, X_WC)
    detected, _ = labelled_corners(u, X_WC)
    corners, why = choose_refold_corners(detected, predicted, s.corners_W, cfg.redetect_tolerance,
                                       cfg.redetect_max_slide)
    # Keep the arming seen since fold 1's release: an operator who let go of the first corner and
    # already holds the next one when the wait begins has shown an open hand and counts.
    return transition(s, t, Phase.WaitForOperator, f"fold {s.fold_index + 1}: {why}",
                      corners_W=np.asarray(corners), corners_before_W=s.corners_W,
                      grab=GrabState(armed=s.grab.armed, open_only=True))


def _wait(s: TaskState, u: TaskInputs, cfg: TaskConfig) -> TaskState:
    grab, i = update_grab(s.grab, u.t, u.hand_tip_W, u.hand_state, u.tracking_lost, s.corners_W,
                          cfg.grab)
    s = replace(s, grab=grab)
    if i >= 0:
        label = ("BR", "BL", "TL", "TR")[i] if len(s.corners_W) == 4 else f"P{i}"
        return transition(s, u.t, Phase.Decide, f"operator holds corner {label}", grabbed=i)
    if u.t - s.since > cfg.wait_timeout:
        return abort(s, u, f"operator did not grab a corner within {cfg.wait_timeout} s")
    return s


def _grasp_geometry(plan, cfg: TaskConfig) -> tuple[np.ndarray, np.ndarray]:
    """The robot corner's inward bisector and the grasp point of a plan (W, m)."""
    k = plan.labels.index(plan.robot_start_label)
    n = len(plan.corners_W)
    inward = corner_bisector_W(plan.corners_W[k], plan.corners_W[(k - 1) % n],
                               plan.corners_W[(k + 1) % n])
    return inward, grasp_point_W(plan.robot_start_W, inward, cfg.grasp)


def _reachable_plan(s: TaskState, u: TaskInputs, cfg: TaskConfig, plan, reach):
    """The plan with its tool tilt, re-planned the other way when the arm cannot reach it.

    Returns (plan, why): ``plan`` None when neither fold direction is reachable; ``why`` the
    reach verdict for the event log. Without a reach model the plan is taken as it is.
    """
    if reach is None:
        return plan, ""
    tried = []
    for other in (False, True):
        if other:
            try:
                plan = plan_fold(s.corners_W, s.grabbed, u.hand_line_W, other_edge=True)
            except ValueError as e:
                tried.append(f"the other way: {e}")
                break
        inward, g = _grasp_geometry(plan, cfg)
        poses = plan_poses(plan, g, grasp_yaw(inward), cfg.grasp, place_point(plan, inward, cfg),
                           reach.preset.path_samples)
        verdict = reach.check(poses)
        label = f"robot corner {plan.robot_start_label}"
        if verdict.feasible:
            why = f"{label} {verdict.describe()}"
            if tried:
                why = f"re-planned the other way ({tried[0]}): {why}"
            return replace(plan, tool_tilt_wxyz=verdict.tilt_wxyz), why
        tried.append(f"{label}: {verdict.describe()}")
    return None, "; ".join(tried)


def _decide(s: TaskState, u: TaskInputs, cfg: TaskConfig, reach=None) -> TaskState:
    try:
        plan = plan_fold(s.corners_W, s.grabbed, u.hand_line_W)
    except ValueError as e:
        if u.t - s.since > cfg.decide_timeout:
            return abort(s, u, f"no fold plan within {cfg.decide_timeout} s: {e}")
        return s
    plan, why = _reachable_plan(s, u, cfg, plan, reach)
    if plan is None:
        held = enter_hold(s, u, f"fold {s.fold_index + 1}: refused, out of the arm's reach: {why}")
        return replace(held, refused=True)
    inward, g = _grasp_geometry(plan, cfg)
    q = quat_multiply(down_quaternion_wxyz(grasp_yaw(inward)), plan.tool_tilt_wxyz)
    s = replace(s, plan=plan, inward_W=tuple(inward), quat_wxyz=tuple(float(v) for v in q),
                attempts=1)
    note = f"; {why}" if why else ""
    return start_approach(s, u, cfg, f"fold {s.fold_index + 1}: {plan.describe()}{note}", g)


def _approach(s: TaskState, u: TaskInputs, dt: float, cfg: TaskConfig) -> TaskState:
    goal = np.asarray(s.waypoints[s.waypoint])
    target = ramp_toward(np.asarray(s.target_W), goal, cfg.grasp.travel_speed * dt)
    s = replace(s, target_W=tuple(target))
    if np.allclose(target, goal) and vec.norm(u.ee_position_W - goal) <= cfg.grasp.reach_tolerance:
        if s.waypoint + 1 < len(s.waypoints):
            return replace(s, waypoint=s.waypoint + 1)
        g = grasp_begin(u.t, np.asarray(s.grasp_W), cfg.grasp)
        return transition(s, u.t, Phase.Grasp, f"pre-grasp pose reached (attempt {s.attempts})",
                          grasp=g, target_W=g.target_W,
                          gripper=tuple(grasp_gripper_command(g, cfg.grasp)))
    if u.t - s.since > cfg.approach_timeout:
        return abort(s, u, f"pre-grasp pose not reached within {cfg.approach_timeout} s")
    return s


def held_down_load(g: GraspState) -> float:
    """The grasp's load check as a signed load [N]: the mean force change over the check,
    downwards (a held corner's weight pulls the gripper down); NaN without a check."""
    if g.force_n <= 0 or not vec.all_finite(g.baseline_W):
        return math.nan
    return -(g.force_sum[2] / g.force_n - g.baseline_W[2])


def _grasp(s: TaskState, u: TaskInputs, dt: float, cfg: TaskConfig) -> TaskState:
    g = grasp_update(s.grasp, u.t, dt, u.ee_position_W, u.force_W, u.contact_force_step,
                     cfg.grasp, u.gripper_contact)
    s = replace(s, grasp=g, target_W=g.target_W,
                gripper=tuple(grasp_gripper_command(g, cfg.grasp)))
    if g.step == GraspStep.DONE:
        return transition(s, u.t, Phase.Collaborate,
                          f"corner {s.plan.robot_start_label} grasped (load {g.load:.3f} N)",
                          baseline_W=g.baseline_W,
                          slip=SlipMonitor(armed=held_down_load(g) >= cfg.grasp.slip_arm_force),
                          contact=watch_contact(ContactWatch(), u.t, u.gripper_contact,
                                                cfg.grasp)[0],
                          gripper=tuple(pinch_command(cfg.grasp)),
                          mode=int(ControlMode.COLLABORATE))
    if g.step == GraspStep.FAILED:
        return retry_or_abort(s, u, cfg, g.failure)
    if u.t - s.since > cfg.grasp_timeout:
        return retry_or_abort(s, u, cfg, f"attempt took longer than {cfg.grasp_timeout} s")
    return s


def _finished_in_hold(s: TaskState, u: TaskInputs, cfg: TaskConfig, ok: bool) -> TaskState:
    """Hold from Collaborate: the operator laid their corner on its end meanwhile (hand seen
    within ``end_radius`` of it for ``resume_dwell``) → Release, where the robot places its own
    corner at travel speed (never towards the hand). Returns ``s`` (timer updated) otherwise."""
    at_end = (ok and not u.tracking_lost and s.plan is not None and vec.norm(
        (u.hand_tip_W - s.plan.human_end_W)[:2]) <= cfg.end_radius)
    if not at_end:
        return replace(s, end_since=math.nan)
    since = s.end_since if math.isfinite(s.end_since) else u.t
    if u.t - since < cfg.resume_dwell:
        return replace(s, end_since=since)
    return transition(s, u.t, Phase.Release,
                      f"operator finished the fold during the hold ({s.hold_reason})",
                      release_step=0, mode=int(ControlMode.POSE),
                      grab=GrabState(open_only=True),
                      waypoints=(tuple(place_point_W(s, cfg)),))


def _hold(s: TaskState, u: TaskInputs, cfg: TaskConfig) -> TaskState:
    t = u.t
    if t - s.since > cfg.hold_timeout:
        return abort(s, u, f"held for more than {cfg.hold_timeout} s ({s.hold_reason})")
    good = u.safety_status == SafetyStatus.OK and vec.all_finite(u.ee_position_W)
    came_from = Phase(s.hold_from)
    if s.refused:  # the robot never moved: wait for the person to let go, then a new grab
        if u.tracking_lost or u.hand_state != HandState.Open:
            return s
        return transition(s, t, Phase.WaitForOperator, "the operator let go of the refused "
                          "corner", grab=GrabState(open_only=True), refused=False)
    if came_from == Phase.Collaborate:
        s = _finished_in_hold(s, u, cfg, good)
        if s.phase != int(Phase.Hold):
            return s
    if came_from == Phase.Collaborate:
        good = good and not u.tracking_lost and u.hand_state == HandState.Closed
    elif came_from in HOLDING_PHASES:
        # Before the fold the arm may hide the hand (see task_step): resume unless it is seen
        # open.
        good = good and (u.tracking_lost or u.hand_state == HandState.Closed)
    if came_from == Phase.Collaborate and vec.all_finite(s.hand_anchor_W):
        near = vec.norm(u.hand_tip_W - np.asarray(s.hand_anchor_W)) <= cfg.resume_radius
        if not near and not u.tracking_lost and not s.left_anchor:
            # The hand went away: coming back later is a new grab (e.g. of the next corner),
            # not the same fold, so this hold never resumes collaborating.
            s = replace(s, left_anchor=True)
        good = good and near and not s.left_anchor
    if not good:
        return replace(s, good_since=math.nan)
    since = s.good_since if math.isfinite(s.good_since) else t
    if t - since < cfg.resume_dwell:
        return replace(s, good_since=since)
    why = f"resume after hold ({s.hold_reason})"
    if came_from in (Phase.RobotApproach, Phase.Grasp):
        s = replace(s, target_W=float_tuple(u.ee_position_W))
        return start_approach(s, u, cfg, why + ": re-approach", np.asarray(s.grasp_W))
    if came_from == Phase.Collaborate:
        return transition(s, t, Phase.Collaborate, why, mode=int(ControlMode.COLLABORATE),
                          slip=s.slip.restart())
    if came_from == Phase.Decide:
        return transition(s, t, Phase.WaitForOperator, why,
                          grab=GrabState(open_only=s.fold_index > 0))
    if came_from == Phase.Release:
        return transition(s, t, Phase.Release, why, mode=int(ControlMode.POSE))
    return transition(s, t, came_from, why, grab=GrabState(open_only=s.fold_index > 0))


def _arm_when_seen_open(s: TaskState, u: TaskInputs, cfg: TaskConfig) -> TaskState:
    """Arm the next grab once the hand has been seen open for ``hand_open_grace`` [s] in a row.

    One open sample is not enough: the Kinect's hand state flips for a frame now and then, and
    a person still laying the last corner down (hand closed on it) would otherwise start the
    next fold with that corner.
    """
    if u.hand_state != HandState.Open or u.tracking_lost:
        return replace(s, open_seen_since=math.nan) if math.isfinite(s.open_seen_since) else s
    since = s.open_seen_since if math.isfinite(s.open_seen_since) else u.t
    if u.t - since >= cfg.hand_open_grace:
        return replace(s, grab=GrabState(armed=True, open_only=s.grab.open_only),
                       open_seen_since=math.nan)
    return replace(s, open_seen_since=since) if since != s.open_seen_since else s


def task_step(s: TaskState, u: TaskInputs, dt: float, cfg: TaskConfig, X_WC: object,
              reach=None) -> TaskState:
    """Advance the task by one tick of length dt [s].

    ``reach``: a :class:`~drake_fold.control.reach.ReachModel` (or anything with its
    ``check(poses)`` and ``preset.path_samples``) that decides at Decide whether the arm can
    reach every pose of the plan; None: no check (the plan is taken as it is).
    """
    phase = _PHASES.get(s.phase)
    if phase is None:
        phase = Phase(s.phase)
    if phase in (Phase.Done, Phase.Abort):
        return s
    if not vec.all_finite(s.target_W) and vec.all_finite(u.ee_position_W):
        s = replace(s, target_W=float_tuple(u.ee_position_W))
    if not vec.all_finite(s.home_W) and vec.all_finite(u.ee_position_W):
        park = cfg.park_position or u.ee_position_W
        s = replace(s, home_W=float_tuple(park))
    if u.safety_status == SafetyStatus.ABORT:
        return abort(s, u, "safety supervisor: abort")
    if phase == Phase.Hold:
        return _hold(s, u, cfg)
    if u.safety_status != SafetyStatus.OK:
        return enter_hold(s, u, "safety supervisor: hold")
    if not vec.all_finite(u.ee_position_W):
        return enter_hold(s, u, "end-effector position not finite")
    if phase in HOLDING_PHASES:
        s, problem = operator_problem(s, u, cfg)
        # Before the fold only a hand seen open stops the robot: on its way to the corner the
        # arm passes between the overhead Kinect and the person's hand, and a hand that is out
        # of view is not needed until the fold starts (Collaborate then holds without it).
        if phase != Phase.Collaborate and problem is not None and problem != TRACKING_LOST:
            return enter_hold(s, u, f"{problem} before the robot's grasp")
    else:
        problem = None
    if not s.grab.armed and (phase in (Phase.Release, Phase.Setup) or (
            phase == Phase.WaitForOperator and s.grab.open_only)):
        s = _arm_when_seen_open(s, u, cfg)
    if phase == Phase.Setup:
        return _setup(s, u, cfg, X_WC)
    if phase == Phase.WaitForOperator:
        return _wait(s, u, cfg)
    if phase == Phase.Decide:
        return _decide(s, u, cfg, reach)
    if phase == Phase.RobotApproach:
        return _approach(s, u, dt, cfg)
    if phase == Phase.Grasp:
        return _grasp(s, u, dt, cfg)
    if phase == Phase.Collaborate:
        return collaborate_step(s, u, cfg, problem)
    return release_step(s, u, dt, cfg)
