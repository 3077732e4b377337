"""A pre-computed robot for the simulated cell: corner paths that mirror the scripted operator.

No controller: everything is computed before the run from the Scenario. The operator's script
(:mod:`drake_fold.sim.operator.script`) is a pure function of its seed, the cloth corners it
sees and whether the robot holds a corner, so it can be replayed offline
(:func:`replay_operator`) with the corners the fold geometry predicts and with the robot's own
(planned) holding signal. The robot's corner for each fold comes from the decision model
(:mod:`drake_fold.decision.fold_plan`, the same rule the controller uses): it grabs the held
edge's other end while the person closes the hand, lifts it, and carries it with the person's
time profile (the same minimum-jerk progress, hesitation included) onto its mirror image in the
fold line, lays it down and opens when the person opens.

The grasp point path is turned into joint positions by damped least squares on the LWR's DH
kinematics (:func:`solve_ik`), with the gripper's z axis down and a fixed yaw. Positions in W [m],
times [s], angles [rad].
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from drake_fold.decision.fold_plan import FoldPlan as DecisionPlan
from drake_fold.decision.fold_plan import folded_corners, second_fold_plan
from drake_fold.decision.fold_plan import plan_fold as decision_plan_fold
from drake_fold.kinematics import Q_MAX, Q_MIN, grasp_point_jacobian, grasp_point_pose
from drake_fold.sim.operator.core import (
    ROBOT_LIFT_SEEN,
    Phase,
    fold_path,
    min_jerk,
    progress_with_pause,
)
from drake_fold.sim.operator.script import (
    ScriptParams,
    ScriptState,
    fold_lift,
    initial_state,
    step,
)
from drake_fold.station.sim_signals import GRIPPER_CLOSED_MOTOR_ANGLE

#: Gripper command that pinches a corner [f1, f2, f3, preshape1, preshape2] [rad].
PINCH_COMMAND = np.array([2.0, 2.0, 2.0, 0.0, 0.0])
OPEN_COMMAND = np.zeros(5)
#: Grasp point above the corner particle when the gripper closes [m] (inside the cloth's
#: grasp radius; the finger tips stay clear of the table).
GRASP_HEIGHT = 0.022
#: Height of the lifted corner above the table while waiting for the person [m].
HOLD_LIFT = 0.05
#: Travel height of the grasp point above the table between corners [m].
TRAVEL_HEIGHT = 0.12
#: Transfer speed of the grasp point [m/s] and the shortest transfer [s].
TRAVEL_SPEED = 0.3
MIN_TRAVEL_TIME = 1.0
DESCEND_TIME = 0.5
CLOSE_WAIT = 0.8  # from the close command until the pinch is certainly closed [s]
LIFT_TIME = 0.5
READY_MARGIN = 0.3  # robot lifted this long before the person waits for it [s]
RELEASE_WAIT = 0.6  # from the open command until the fingers are clear [s]
#: Operator script update period (drake_fold.sim.operator.system.Operator default) [s].
OPERATOR_PERIOD = 0.01


# ----------------------------------------------------------------------------- inverse kinematics
def down_rotation(yaw: float) -> np.ndarray:
    """R = Rz(yaw)·Rx(π): the gripper's z axis down, its x axis at ``yaw`` in the table plane."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def _rotation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Axis-angle vector ω (base frame) with exp(ω×) R = R_des [rad]."""
    E = R_des @ R.T
    w = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s, c = np.linalg.norm(w), 0.5 * (np.trace(E) - 1.0)
    angle = np.arctan2(s, c)
    return w * (angle / s) if s > 1e-12 else w


def solve_ik(p_W: np.ndarray, R_W: np.ndarray, q_seed: np.ndarray, q_rest: np.ndarray,
             tol: float = 1e-6, max_iters: int = 100, damping: float = 1e-3,
             rest_gain: float = 0.1) -> tuple[np.ndarray, float]:
    """Joint angles that put the grasp point at ``p_W`` with orientation ``R_W``.

    Damped least squares from ``q_seed``; the redundancy (7 joints, 6 constraints) is pulled
    towards ``q_rest`` in the Jacobian's null space; joints are clipped to their limits.

    Returns:
        (q [rad], residual [m + rad]: norm of the final 6-D pose error).
    """
    q = np.asarray(q_seed, float).copy()
    err = np.inf
    for _ in range(max_iters):
        X = grasp_point_pose(q)
        e = np.concatenate([_rotation_error(R_W, X[:3, :3]), np.asarray(p_W) - X[:3, 3]])
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        J = grasp_point_jacobian(q)
        JJt = J @ J.T + damping**2 * np.eye(6)
        J_pinv = J.T @ np.linalg.solve(JJt, np.eye(6))
        dq = J_pinv @ e + (np.eye(7) - J_pinv @ J) @ (rest_gain * (q_rest - q))
        q = np.clip(q + dq, Q_MIN, Q_MAX)
    return q, err


def joint_path(times: np.ndarray, points: np.ndarray, yaw: float, q0: np.ndarray,
               max_residual: float = 1e-4) -> np.ndarray:
    """IK of a sampled grasp-point path (warm-started sample to sample).

    Args:
        times: (M,) sample times [s] (only their order matters); points: (M, 3) [m];
        yaw: gripper yaw [rad]; q0: the arm's start joints [rad] (seed and rest posture).

    Raises:
        ValueError: a sample could not be reached within ``max_residual``.
    """
    R = down_rotation(yaw)
    q = np.asarray(q0, float)
    out = np.empty((len(times), 7))
    for i, p in enumerate(points):
        q, err = solve_ik(p, R, q, q0)
        if err > max_residual:
            raise ValueError(f"IK failed at t={times[i]:.2f} s for {np.round(p, 3)}: "
                             f"residual {err:.2e}")
        out[i] = q
    return out


# ----------------------------------------------------------------------------- operator replay
def replay_operator(params: ScriptParams, t_end: float,
                    corners_at: Callable[[float, ScriptState], np.ndarray],
                    holding_at: Callable[[float], bool],
                    period: float = OPERATOR_PERIOD) -> list[tuple[float, ScriptState]]:
    """Run the operator's script offline; returns (time, state) at every state change.

    Args:
        params: the operator's script parameters.
        t_end: last update time [s].
        corners_at: cloth corners (12, [BR, BL, TL, TR]) the person would see at ``t`` in a state.
        holding_at: whether the robot holds its corner lifted at ``t``.
        period: the operator's update period [s].
    """
    s = initial_state(params)
    out = [(0.0, s)]
    for k in range(int(round(t_end / period)) + 1):
        t = k * period
        new = step(params, s, t, corners_at(t, s), holding_at(t))
        if new is not s:
            out.append((t, new))
            s = new
    return out


def first_entry(events: list[tuple[float, ScriptState]], phase: Phase,
                fold: int) -> tuple[float, ScriptState] | None:
    """The first (time, state) entering ``phase`` in ``fold`` (None if never)."""
    for t, s in events:
        if s.phase == int(phase) and s.fold == fold:
            return t, s
    return None


# ----------------------------------------------------------------------------- the robot's path
@dataclasses.dataclass(frozen=True)
class Segment:
    """Grasp point over [t0, t1]: ``fn(t)`` → position [m]."""

    t0: float
    t1: float
    fn: Callable[[float], np.ndarray]


def _line(t0: float, t1: float, a: np.ndarray, b: np.ndarray) -> Segment:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return Segment(t0, t1, lambda t: a + (b - a) * float(min_jerk((t - t0) / (t1 - t0))))


@dataclasses.dataclass
class RobotScript:
    """The robot's pre-computed grasp point path and gripper commands.

    Attributes:
        segments: consecutive path pieces; before the first / after the last, its end is held.
        gripper: (time [s], command (5)) switch points, the first at t = 0.
        motor_speed: the gripper's motor speed limit [rad/s] (to predict the closed flag).
        table: table top z [m].
    """

    segments: list[Segment]
    gripper: list[tuple[float, np.ndarray]]
    motor_speed: float
    table: float

    def point(self, t: float) -> np.ndarray:
        """Grasp point at ``t`` [m]."""
        if t <= self.segments[0].t0:
            return self.segments[0].fn(self.segments[0].t0)
        for seg in self.segments:
            if t <= seg.t1:
                return seg.fn(max(t, seg.t0))
        return self.segments[-1].fn(self.segments[-1].t1)

    @property
    def end_time(self) -> float:
        return self.segments[-1].t1

    def command(self, t: float) -> np.ndarray:
        """Gripper command at ``t``."""
        cmd = self.gripper[0][1]
        for ts, c in self.gripper:
            if t >= ts:
                cmd = c
        return cmd

    def motor_angles(self, t: float) -> np.ndarray:
        """The Reflex motor angles at ``t``: commands slewed at ``motor_speed``."""
        m = np.asarray(self.gripper[0][1], float).copy()
        for (ts, c), nxt in zip(self.gripper, [*self.gripper[1:], (np.inf, None)], strict=True):
            if t <= ts:
                break
            dt = min(t, nxt[0]) - ts
            d = np.asarray(c, float) - m
            m = m + np.clip(d, -self.motor_speed * dt, self.motor_speed * dt)
        return m

    def closed(self, t: float) -> bool:
        """The station's gripper-closed flag (fixed finger and one rotating finger flexed)."""
        f = self.motor_angles(t)
        return bool(f[2] > GRIPPER_CLOSED_MOTOR_ANGLE and max(f[0], f[1]) > GRIPPER_CLOSED_MOTOR_ANGLE)

    def holding(self, t: float) -> bool:
        """What the person sees: closed and the grasp point lifted (cell.robot_holding)."""
        return self.closed(t) and self.point(t)[2] > self.table + ROBOT_LIFT_SEEN

    def sample(self, dt: float, t_end: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(times (M,), points (M, 3)) every ``dt`` from 0 to ``t_end`` (default: the end)."""
        t_end = self.end_time if t_end is None else t_end
        times = np.arange(0.0, t_end + 0.5 * dt, dt)
        return times, np.array([self.point(t) for t in times])


def travel_time(a: np.ndarray, b: np.ndarray) -> float:
    """Duration of a transfer from ``a`` to ``b`` [s]."""
    return max(MIN_TRAVEL_TIME, float(np.linalg.norm(np.asarray(b) - np.asarray(a))) / TRAVEL_SPEED)


def mirror_in_fold_line(plan: DecisionPlan, p: np.ndarray) -> np.ndarray:
    """Where the nominal fold ``plan`` puts points ``p`` (…, 3): points on the held side of the
    fold line are mirrored in it (xy), the others stay (z unchanged)."""
    q = np.array(p, float, copy=True)
    m = plan.fold_axis_W[:2]
    depth = (q[..., :2] - plan.human_corner_W[:2]) @ m
    shift = np.where(depth < plan.fold_depth, 2.0 * (plan.fold_depth - depth), 0.0)
    q[..., :2] += shift[..., None] * m
    return q


@dataclasses.dataclass
class FoldCheck:
    """After a fold: cloth particles that were carried and where they should lie.

    Attributes:
        time: when the fold is over (both partners released) [s].
        particles: (n,) particle indices; targets: (n, 3) their nominal end positions [m].
    """

    time: float
    particles: np.ndarray
    targets: np.ndarray


@dataclasses.dataclass
class ScriptedFolds:
    """The pre-computed run: robot script, yaw, the operator's expected events, plans, checks."""

    robot: RobotScript
    yaw: float
    operator_events: list[tuple[float, ScriptState]]
    plans: list[DecisionPlan]
    checks: list[FoldCheck]
    end_time: float


def _approach(segs: list[Segment], gripper: list, start: np.ndarray, t_free: float,
              t_wait: float, corner: np.ndarray, z_grasp: float, z_lift: float,
              table: float) -> tuple[float, float]:
    """Append transfer, descent, pinch and lift to ``corner``.

    Returns:
        (descent start, lift end) [s].

    Scheduled to be lifted ``READY_MARGIN`` before the person waits (``t_wait``), but never
    starting before ``t_free``.
    """
    pre = np.array([corner[0], corner[1], table + TRAVEL_HEIGHT])
    grasp = np.array([corner[0], corner[1], z_grasp])
    lift = np.array([corner[0], corner[1], z_lift])
    T_tr = travel_time(start, pre)
    t0 = max(t_free, t_wait - READY_MARGIN - LIFT_TIME - CLOSE_WAIT - DESCEND_TIME - T_tr)
    t1 = t0 + T_tr
    t2 = t1 + DESCEND_TIME
    t3 = t2 + CLOSE_WAIT
    segs += [_line(t0, t1, start, pre), _line(t1, t2, pre, grasp), _line(t3, t3 + LIFT_TIME,
                                                                        grasp, lift)]
    gripper.append((t2, PINCH_COMMAND))
    return t1, t3 + LIFT_TIME


def _fold_motion(segs: list[Segment], gripper: list, ev: list, fold: int, start: np.ndarray,
                 end: np.ndarray, params: ScriptParams, table: float) -> float:
    """Append the fold carried with the person's timing, the release and the rise; returns
    the time the person opens the hand [s]."""
    t_f, s = first_entry(ev, Phase.LIFT, fold)
    t_open = first_entry(ev, Phase.OPEN, fold)[0]
    T, pause, lateral = s.T, s.pause, s.lateral
    # The held corner peaks as high as the person's and bows sideways as the person's hand
    # does (the held edge moves as a whole instead of being stretched or slackened).
    peak = 0.5 * (s.p0[2] + s.p1[2]) + fold_lift(params, s.plan, s.fold) + GRASP_HEIGHT
    lift = peak - 0.5 * (start[2] + end[2])
    # If the robot is still lifting when the person starts (it was late), it joins the
    # person's clock where its lift ends.
    segs.append(Segment(max(t_f, segs[-1].t1), t_open, lambda t: fold_path(
        start, end, progress_with_pause(t - t_f, T, pause), lift, lateral)))
    gripper.append((t_open, OPEN_COMMAND))
    up = np.array([end[0], end[1], table + TRAVEL_HEIGHT])
    segs.append(_line(t_open + RELEASE_WAIT, t_open + RELEASE_WAIT + LIFT_TIME, end, up))
    return t_open


def plan_scripted_folds(params: ScriptParams, x0: np.ndarray, corner_indices: np.ndarray,
                        X_WC: np.ndarray, table: float, thickness: float, q0: np.ndarray,
                        motor_speed: float, settle: float = 1.5,
                        horizon: float = 120.0) -> ScriptedFolds:
    """Pre-compute the robot's two folds with the scripted operator.

    Args:
        params: the operator's script parameters (as the station builds them).
        x0: (N, 3) the cloth's rest particles [m]; corner_indices: (4,) [BR, BL, TL, TR].
        X_WC: the Kinect pose (4×4 or RigidTransform; labels the folded corners).
        table: table top z [m]; thickness: cloth thickness [m].
        q0: the arm's initial joints [rad]; motor_speed: gripper motor speed [rad/s].
        settle: time after the last release to run on [s]; horizon: replay limit [s].

    Raises:
        RuntimeError: the operator's script does not reach the expected phases.
    """
    c0 = np.asarray(x0, float)[corner_indices]
    start = grasp_point_pose(q0)[:3, 3]
    yaw = float(np.arctan2(grasp_point_pose(q0)[1, 0], grasp_point_pose(q0)[0, 0]))
    segs: list[Segment] = [_line(0.0, 1e-3, start, start)]
    gripper: list = [(0.0, OPEN_COMMAND)]
    robot = RobotScript(segs, gripper, motor_speed, table)
    corners_after_1 = c0.copy()

    def corners_at(t: float, s: ScriptState) -> np.ndarray:
        return (corners_after_1 if s.phase == int(Phase.PAUSE) else c0).ravel()

    def replay() -> list[tuple[float, ScriptState]]:
        return replay_operator(params, horizon, corners_at, robot.holding)

    def need(ev, phase, fold):
        hit = first_entry(ev, phase, fold)
        if hit is None:
            raise RuntimeError(f"operator never enters {phase.name} in fold {fold + 1}")
        return hit

    # ---- fold 1: the corner the person's hand line points at.
    ev = replay()
    op1 = need(ev, Phase.REACH, 0)[1].plan
    plan1 = decision_plan_fold(c0, op1.human, op1.hand_line)
    z1 = table + 0.5 * thickness
    _approach(segs, gripper, start, 0.2, need(ev, Phase.WAIT_ROBOT, 0)[0],
                         plan1.robot_start_W, z1 + GRASP_HEIGHT, table + HOLD_LIFT, table)
    lift1 = np.array([*plan1.robot_start_W[:2], table + HOLD_LIFT])
    lay1 = np.array([*plan1.robot_end_W[:2], table + 1.5 * thickness + GRASP_HEIGHT])
    _fold_motion(segs, gripper, replay(), 0, lift1, lay1, params, table)
    corners_after_1[op1.human] = [*plan1.human_end_W[:2], table + 1.5 * thickness]
    corners_after_1[op1.robot] = [*plan1.robot_end_W[:2], table + 1.5 * thickness]

    # ---- fold 2: on the doubled cloth, the person's new corner, the held edge's other end.
    ev = replay()
    t_reach2, s2 = need(ev, Phase.REACH, 1)
    folded = mirror_in_fold_line(plan1, np.asarray(x0, float))
    fc = folded_corners(plan1, X_WC)
    grabbed = int(np.argmin(np.linalg.norm(fc[:, :2] - s2.plan.p_A[:2], axis=1)))
    plan2 = second_fold_plan(plan1, X_WC, grabbed, s2.plan.hand_line)
    z2 = table + 1.5 * thickness
    t_descend2, _ = _approach(segs, gripper, segs[-1].fn(segs[-1].t1), segs[-1].t1,
              need(ev, Phase.WAIT_ROBOT, 1)[0], plan2.robot_start_W, z2 + GRASP_HEIGHT,
              table + HOLD_LIFT + thickness, table)
    lift2 = np.array([*plan2.robot_start_W[:2], table + HOLD_LIFT + thickness])
    lay2 = np.array([*plan2.robot_end_W[:2], table + 3.5 * thickness + GRASP_HEIGHT])
    t_open2 = _fold_motion(segs, gripper, replay(), 1, lift2, lay2, params, table)
    end = t_open2 + RELEASE_WAIT + LIFT_TIME + settle
    rest = segs[-1].fn(segs[-1].t1)
    segs.append(Segment(segs[-1].t1, end, lambda t: rest))
    ev = replay()
    if first_entry(ev, Phase.DONE, 2) is None:
        raise RuntimeError("operator does not finish both folds with the planned robot")

    # ---- what each fold carried and where it should end.
    check1 = FoldCheck(min(t_reach2, t_descend2),
                       np.asarray(corner_indices)[[op1.human, op1.robot]],
                       np.array([[*plan1.human_end_W[:2], table + 1.5 * thickness],
                                 [*plan1.robot_end_W[:2], table + 1.5 * thickness]]))
    idx, tgt = [], []
    for a, b in ((plan2.human_corner_W, plan2.human_end_W),
                 (plan2.robot_start_W, plan2.robot_end_W)):
        near = np.nonzero(np.linalg.norm(folded[:, :2] - a[:2], axis=1) < 1e-3)[0]
        idx += list(near)
        tgt += [[b[0], b[1], table + 3.5 * thickness]] * len(near)
    check2 = FoldCheck(end, np.array(idx), np.array(tgt))
    return ScriptedFolds(robot, yaw, ev, [plan1, plan2], [check1, check2], end)
