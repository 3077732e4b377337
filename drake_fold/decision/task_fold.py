"""The fold itself: Collaborate (end-of-fold, hand release, slip) and Release (place, open, rise)."""

from __future__ import annotations

import math

import numpy as np

from drake_fold.config.task import TaskConfig
from drake_fold.control.grasp_core import (
    GRIPPER_OPEN,
    down_quaternion_wxyz,
    pinch_command,
    ramp_toward,
    update_slip,
    watch_contact,
)
from drake_fold.decision.grab_detector import GrabState
from drake_fold.decision.phases import ControlMode, Phase, TaskInputs
from drake_fold.decision.task_state import (
    TaskState,
    abort,
    enter_hold,
    float_tuple,
    retry_or_abort,
    transition,
)
from drake_fold.kinect_bodies import HandState
from drake_fold.numerics import vec
from drake_fold.numerics.frozen import replace


def _xy_dist(a: np.ndarray, b: np.ndarray) -> float:
    return vec.norm(np.asarray(a)[:2] - np.asarray(b)[:2])


def place_point_W(s: TaskState, cfg: TaskConfig) -> np.ndarray:
    """Grasp-point goal that lays the robot's corner on its end point [m] (:func:`place_point`
    for the task's plan and inward direction)."""
    return place_point(s.plan, s.inward_W, cfg)


def place_point(plan, inward_W, cfg: TaskConfig) -> np.ndarray:
    """Grasp-point goal that lays the robot's corner on its end point [m].

    The corner is pinched ``corner_inset`` inside its tip along the inward bisector
    ``inward_W``; the fold mirrors that direction in the fold line, so the goal is the end
    point plus the inset along the mirrored bisector, ``touch_height + release_height`` above
    the cloth.
    """
    m = plan.fold_axis_W
    d = np.asarray(inward_W, dtype=float)
    d_mirrored = d - 2.0 * float(d @ m) * m
    goal = plan.robot_end_W + cfg.grasp.corner_inset * d_mirrored
    goal[2] = plan.robot_end_W[2] + cfg.grasp.touch_height + cfg.release_height
    return goal


def fold_progress(plan, u: TaskInputs) -> float:
    """How far the hand is on its way from its corner to its end corner (table plane) [-]:
    0 at the corner, 1 at the end; 0 while the hand is not tracked (the slip test then uses
    the load magnitude anyway)."""
    if u.tracking_lost:
        return 0.0
    way = (np.asarray(plan.human_end_W) - np.asarray(plan.human_corner_W))[:2]
    n = vec.norm(way)
    if not n > 1e-6:
        return 0.0
    return _xy_dist(u.hand_tip_W, plan.human_corner_W) / n


def _release(s: TaskState, cfg: TaskConfig) -> dict:
    """The fields a move from Collaborate to Release sets (made only when it happens)."""
    # The next fold's grab detector starts disarmed: it arms only when the hand is seen open
    # from here on (the person may still be carrying this fold's corner).
    return dict(release_step=0, mode=int(ControlMode.POSE), grab=GrabState(open_only=True),
                waypoints=(tuple(place_point_W(s, cfg)),))


def collaborate_step(s: TaskState, u: TaskInputs, cfg: TaskConfig,
                     problem: str | None) -> TaskState:
    """One tick of the fold: the collaborative controller follows the hand while all is well."""
    t, plan = u.t, s.plan
    hand_ok = not u.tracking_lost and u.hand_state != HandState.Open
    s = replace(
        s, target_W=float_tuple(u.ee_position_W),
        gripper=tuple(pinch_command(cfg.grasp)),
        mode=int(ControlMode.COLLABORATE if hand_ok else ControlMode.HOLD),
        hand_anchor_W=float_tuple(u.hand_tip_W) if not u.tracking_lost else s.hand_anchor_W)
    hand_at_end = not u.tracking_lost and _xy_dist(u.hand_tip_W, plan.human_end_W) <= cfg.end_radius
    robot_at_end = _xy_dist(u.ee_position_W, plan.robot_end_W) <= cfg.end_radius
    if problem == "operator opened the hand":
        if hand_at_end:
            return transition(s, t, Phase.Release, "operator released at the end corner",
                              **_release(s, cfg))
        return enter_hold(s, u, "operator opened the hand mid-fold")
    if problem is not None:
        return enter_hold(s, u, f"{problem} mid-fold")
    if hand_at_end and robot_at_end:
        since = s.end_since if math.isfinite(s.end_since) else t
        if t - since >= cfg.end_dwell:
            return transition(s, t, Phase.Release, "hand and robot at their end corners",
                              **_release(s, cfg))
        end_since = since
    else:
        end_since = math.nan
    height = float(u.ee_position_W[2]) - float(plan.robot_start_W[2]) - cfg.grasp.touch_height
    toward = (np.asarray(u.hand_tip_W) - u.ee_position_W
              if cfg.grasp.slip_along_pull and not u.tracking_lost else None)
    slip, slipped, load = update_slip(s.slip, t, u.force_W, np.asarray(s.baseline_W), height,
                                      cfg.grasp, toward, fold_progress(plan, u))
    contact, lost = watch_contact(s.contact, t, u.gripper_contact, cfg.grasp)
    s = replace(s, end_since=end_since, slip=slip, contact=contact)
    if slipped or lost:
        why = (f"slip during the fold (no finger contact for {t - contact.lost_since:.2f} s)"
               if lost else f"slip during the fold (load {load:.3f} N)")
        if cfg.corners_from != "camera":
            # The corner fell somewhere along the fold: without the camera nothing says where, and
            # re-grasping at the planned corner would reach for cloth that is no longer there.
            return abort(s, u, f"{why}: the corner's new place is unknown without the camera "
                               "(task.corners_from: layout)")
        return retry_or_abort(s, u, cfg, why)
    if t - s.since > cfg.collaborate_timeout:
        return abort(s, u, f"fold not finished within {cfg.collaborate_timeout} s")
    return s


def release_step(s: TaskState, u: TaskInputs, dt: float, cfg: TaskConfig) -> TaskState:
    """Place the corner at its end point, open the gripper, rise, park; then the next fold or Done.

    Steps: 0 place, 1 open, 2 rise by ``retreat_height``, 3 to ``home_W`` (``park_position``,
    or where the gripper was when the task started; only with ``park_after_release``), tool
    straight down, with ``release_timeout`` of its own. ``waypoints[0]`` holds the current
    move's goal; ``end_since`` times the opening.
    """
    t = u.t
    if t - s.since > cfg.release_timeout:
        return abort(s, u, f"release not finished within {cfg.release_timeout} s")
    tol = cfg.grasp.reach_tolerance
    if s.release_step == 1:
        if t - s.end_since < cfg.open_time:
            return s
        goal = np.asarray(s.target_W) + [0.0, 0.0, cfg.retreat_height]
        return replace(s, release_step=2, waypoints=(tuple(goal),), end_since=math.nan)
    goal = np.asarray(s.waypoints[0])
    target = ramp_toward(np.asarray(s.target_W), goal, cfg.grasp.travel_speed * dt)
    s = replace(s, target_W=tuple(target))
    ramped = bool(np.allclose(target, goal))
    miss = vec.norm(u.ee_position_W - goal)
    if s.release_step != 1 and ramped and not math.isfinite(s.end_since):
        s = replace(s, end_since=t)  # the place/rise/park target has arrived
    # No move of the release needs more precision than the cloth does: an arm that settles near
    # its goal (e.g. a wrist at its joint limit a centimetre or two off) counts once it has had
    # ``release_settle_time`` to get there; the corner is then laid where the arm stopped.
    settled = (s.release_step != 1 and ramped and miss <= cfg.release_settle_radius
               and t - s.end_since >= cfg.release_settle_time)
    if not (ramped and miss <= tol) and not settled:
        return s
    if s.release_step == 0:
        return replace(s, release_step=1, end_since=t, gripper=tuple(GRIPPER_OPEN))
    if s.release_step == 2 and cfg.park_after_release and vec.all_finite(s.home_W):
        # The park is a move of its own (its length depends on the layout: own timeout) and
        # the tool goes there straight down at its yaw (the fold's tilt is the fold's).
        park = {"quat_wxyz": tuple(float(v) for v in down_quaternion_wxyz(u.ee_yaw_W))} \
            if math.isfinite(u.ee_yaw_W) else {}
        return replace(s, release_step=3, waypoints=(tuple(s.home_W),), end_since=math.nan,
                       since=t, **park)
    if s.fold_index + 1 < cfg.folds:
        return transition(s, t, Phase.Setup, f"fold {s.fold_index + 1} done",
                          fold_index=s.fold_index + 1, mode=int(ControlMode.HOLD))
    return transition(s, t, Phase.Done, f"all {cfg.folds} folds done", mode=int(ControlMode.DONE))
