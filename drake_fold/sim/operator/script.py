"""The operator's script as a pure state machine: ``step`` (events) and ``pinch`` (outputs).

All randomness comes from ``numpy.random.default_rng([seed, entries])`` drawn when a phase is
entered, so a run is a function of the seed and the inputs only. Positions in W [m], times [s].
See :mod:`drake_fold.sim.operator.core` for the fold geometry and the phases.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.sim.operator.core import (
    FoldPlan,
    Hesitation,
    Phase,
    choose_fold,
    fold_path,
    min_jerk,
    motion_duration,
    neighbours,
    plan_fold,
    progress_with_pause,
)

CLOSE_TIME = 0.3  # hand closing [s], before the dwell
OPEN_TIME = 0.3  # hand opening [s]
PINCH_INSET = 0.008  # pinch point inside the corner, along the diagonal [m]
LAY_CLEARANCE = 0.01  # pinch point above the target corner when laying down [m]
HOVER_HEIGHT = 0.10  # never_grab: hover height over the corner [m]
APPROACH_ARC = 0.06  # reach/withdraw arcs rise this much mid-way [m]
YAW_NOISE = np.radians(8.0)  # std of the hand-line yaw about the held edge [rad]
YAW_LIMIT = np.radians(20.0)
CORNER_LABELS = ("BR", "BL", "TL", "TR")


@dataclasses.dataclass(frozen=True)
class ScriptParams:
    """Everything fixed for a run (from OperatorConfig, seed, table height)."""

    seed: int
    rest: np.ndarray  # rest pinch point [m]
    operator_xy: np.ndarray
    first_corner: int | None
    fold_direction: str
    start_delay: float
    reach_duration: float
    dwell: float
    fold_speed: float
    lift_height: float
    speed_variability: float
    path_variability: float
    hesitation_probability: float
    release_early_at: float
    never_grab: bool
    lift_per_flap: float = 0.0
    fold_speeds: tuple[float, ...] = ()  # per fold; empty: fold_speed [m/s]
    lift_heights: tuple[float, ...] = ()  # per fold; empty: lift_height [m]
    adapt_to_robot: bool = False
    table_top: float = -math.inf  # the hand's pinch point never goes below the table top [m]
    adapt_distance: float = 0.03  # robot corner this far behind → wait [m]
    adapt_patience: float = 3.0  # the longest wait; then the lag is accepted [s]

    def carry_speed(self, fold: int) -> float:
        """Mean carry speed of fold ``fold`` (0, 1) [m/s]."""
        return self.fold_speeds[min(fold, len(self.fold_speeds) - 1)] if self.fold_speeds \
            else self.fold_speed

    def least_lift(self, fold: int) -> float:
        """Least mid-fold lift of fold ``fold`` (0, 1) [m]."""
        return self.lift_heights[min(fold, len(self.lift_heights) - 1)] if self.lift_heights \
            else self.lift_height


#: An adapting person's pace changes by at most this per second (0 → 1 in 0.5 s) [1/s].
ADAPT_RATE_SLEW = 2.0
#: At or below this pace [-] the person counts as waiting (``adapt_patience`` runs).
WAITING_RATE = 0.25


@dataclasses.dataclass(frozen=True)
class ScriptState:
    """The operator's abstract state (replaced, never mutated)."""

    def __deepcopy__(self, memo):  # immutable (replaced, never mutated): share
        return self


    phase: int = int(Phase.WAIT_START)
    fold: int = 0
    t0: float = 0.0  # phase start [s]
    T: float = 0.0  # travel / hold time of the phase [s]
    p0: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    p1: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    yaw0: float = np.pi  # hand-line yaw at the phase start / goal [rad]
    yaw1: float = np.pi
    plan: FoldPlan | None = None
    plan1: FoldPlan | None = None
    pause: Hesitation | None = None
    lateral: float = 0.0
    robot_released: bool = False
    closed: bool = False
    early: bool = False
    entries: int = 0
    # An adapting person's clock along the fold motion: ``tau`` [s] of motion time done at
    # ``t_upd`` [s], advancing at ``rate`` [-] (1: the scripted pace, 0: waiting); ``b0`` the
    # robot's corner at the fold's start [m] (NaN: unknown).
    tau: float = 0.0
    rate: float = 1.0
    t_upd: float = 0.0
    b0: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    waited: float = 0.0  # time spent below the scripted pace, as pace-weighted seconds [s]
    accepted_lag: float = 0.0  # lag the person stopped waiting for [m]
    wait_time: float = 0.0  # time in the current wait [s]


def initial_state(params: ScriptParams) -> ScriptState:
    return ScriptState(p0=params.rest.copy(), p1=params.rest.copy(), robot_released=True)


def _vary(rng: np.random.Generator, mean: float, rel_std: float) -> float:
    return float(mean * np.clip(1.0 + rel_std * rng.standard_normal(), 0.4, 2.0))


def _inset(plan: FoldPlan, i: int) -> np.ndarray:
    c = plan.outline.mean(axis=0) - plan.outline[i]
    c[2] = 0.0
    return PINCH_INSET * c / (np.linalg.norm(c) + 1e-12)


def grasp_goal(plan: FoldPlan, table_top: float = -math.inf) -> np.ndarray:
    """Where the pinch point goes to grab A (just inside the corner), never below
    ``table_top`` [m]: the corners of a sheet that hangs over the table's edge are lower than
    the sheet on the table, and a corner computed from them (the folded sheet's crease ends are
    mid-points) would put the hand inside the table."""
    g = plan.p_A + _inset(plan, plan.human)
    g[2] = max(float(g[2]), table_top)
    return g


def fold_lift(params: ScriptParams, plan: FoldPlan, fold: int = 0) -> float:
    """Peak hand lift [m] above the table for carrying A onto D in fold ``fold`` (0, 1).

    A person lets the flap hang free while carrying it: at least the fold's least lift
    (``lift_heights`` or ``lift_height``), and ``lift_per_flap`` times the flap's length (half
    the A→D distance in the table plane).
    """
    flap = 0.5 * float(np.linalg.norm((plan.p_D - plan.p_A)[:2]))
    return max(params.least_lift(fold), params.lift_per_flap * flap)


def motion_time(s: ScriptState, t: float) -> float:
    """Motion time [s] into the current fold motion at ``t``: ``t − t0`` at the scripted pace,
    less while an adapting person slowed or waited."""
    return s.tau + s.rate * (t - s.t_upd)


def robot_lag(s: ScriptState, hand: np.ndarray, robot_point) -> float:
    """How far [m] the robot's corner is behind the person's hand along the fold (A → D).

    Both displacements are measured from the fold's start (the pinch point ``s.p0`` and the
    robot's grasp point then, ``s.b0``) along the table-plane direction A → D; ``robot_point``
    is the robot's grasp point now [m] (None: unknown). NaN when unknown.
    """
    if s.plan is None or robot_point is None or not np.all(np.isfinite(s.b0)):
        return float("nan")
    b = np.asarray(robot_point, dtype=float)
    if not np.all(np.isfinite(b)):
        return float("nan")
    u = s.plan.p_D - s.plan.p_A
    u[2] = 0.0
    u /= np.linalg.norm(u) + 1e-12
    return float((hand - s.p0) @ u - (b - s.b0) @ u)


def adapted_rate(lag: float, distance: float) -> float:
    """The pace [-] a person adapting to the robot keeps: 1 while the robot's corner is less
    than ``distance / 2`` behind, 0 (waiting) from ``distance`` on, linear between."""
    if not np.isfinite(lag):
        return 1.0
    return float(np.clip((distance - lag) / (0.5 * distance), 0.0, 1.0))


def adapt_step(params: ScriptParams, s: ScriptState, t: float, robot_point) -> ScriptState:
    """Advance an adapting person's motion clock to ``t`` (see :func:`adapted_rate`); the pace
    moves toward the adapted one at :data:`ADAPT_RATE_SLEW`. ``robot_point``: the robot's grasp
    point [m] (None: unknown, keep the scripted pace)."""
    dt = t - s.t_upd
    if dt <= 0.0:
        return s
    tau = s.tau + s.rate * dt
    lag = robot_lag(s, pinch(params, s, t), robot_point) - s.accepted_lag
    goal = adapted_rate(lag, params.adapt_distance)
    accepted, wait = s.accepted_lag, s.wait_time + dt if goal <= WAITING_RATE else 0.0
    if wait >= params.adapt_patience:  # the robot is not catching up: carry on from here
        accepted, wait = accepted + lag - 0.5 * params.adapt_distance, 0.0
        goal = 1.0
    step = ADAPT_RATE_SLEW * dt
    rate = float(np.clip(goal, s.rate - step, s.rate + step))
    return dataclasses.replace(s, tau=tau, rate=rate, t_upd=t, accepted_lag=accepted,
                               wait_time=wait, waited=s.waited + (1.0 - s.rate) * dt)


def plan_for_robot_corner(plan: FoldPlan, robot_point) -> FoldPlan:
    """The fold as the person sees the robot take it: when the robot holds the *other*
    neighbour of the person's corner (the task re-planned the fold the other way round, e.g.
    the planned corner was out of reach), the fold with the robot there; else ``plan``.

    Args:
        plan: the fold the person had in mind.
        robot_point: the robot's grasp point (3, W) [m], or None / non-finite (unknown).
    """
    if robot_point is None:
        return plan
    p = np.asarray(robot_point, dtype=float).reshape(3)
    if not np.all(np.isfinite(p)):
        return plan
    o = plan.outline
    near = min(neighbours(plan.human), key=lambda i: float(np.linalg.norm((o[i] - p)[:2])))
    return plan if near == plan.robot else plan_fold(o, plan.human, near)


def lay_goal(plan: FoldPlan) -> np.ndarray:
    """Where the pinch point goes to lay A onto D: the grab offset mirrored across the fold."""
    d = plan.p_D - plan.p_A
    d[2] = 0.0
    d /= np.linalg.norm(d) + 1e-12
    off = _inset(plan, plan.human)
    off = off - 2.0 * (off @ d) * d
    return plan.p_D + off + np.array([0.0, 0.0, LAY_CLEARANCE])


def _yaw(u: np.ndarray) -> float:
    return float(np.arctan2(u[1], u[0]))


def _enter(s: ScriptState, phase: Phase, t: float, **kw) -> ScriptState:
    return dataclasses.replace(s, phase=int(phase), t0=t, entries=s.entries + 1, **kw)


def _rng(params: ScriptParams, s: ScriptState, stream: int = 0) -> np.random.Generator:
    return np.random.default_rng([params.seed, s.entries, stream])


def _doubled_side(p_top: np.ndarray, p_bottom: np.ndarray, p0_top: np.ndarray,
                  p0_bottom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outer corner and crease corner of one side of the doubled cloth [m, W].

    ``p_top`` is the corner carried in fold 1 (planned from ``p0_top``), ``p_bottom`` the one
    it was laid on (planned at ``p0_bottom``). Along the carry direction u the cloth reaches
    the farther of the two; the side's cloth length 2h splits into the bottom and top layer,
    so the crease lies h behind their midpoint: ½(p_top + p_bottom) − h·u (exact for two
    flat layers, whether the flap fell short, overshot or the bottom layer slid).
    """
    u = p0_bottom - p0_top
    u[2] = 0.0
    h = 0.5 * float(np.linalg.norm(u))
    u /= 2.0 * h + 1e-12
    outer = p_top if float((p_top - p_bottom) @ u) > 0.0 else p_bottom
    crease = 0.5 * (p_top + p_bottom) - h * u
    crease[2] = min(p_top[2], p_bottom[2])
    return outer.copy(), crease


def second_outline(plan1: FoldPlan, corners: np.ndarray) -> np.ndarray:
    """Outline of the doubled cloth ``[D side, C side, crease at C, crease at D]`` [m, W],
    measured from the cloth corners now (4×3, labels order) rather than from fold 1's plan,
    so the corners a person reaches for in fold 2 are where the cloth actually is.
    """
    c = np.asarray(corners, float).reshape(4, 3)
    o = plan1.outline
    A, B, C, D = plan1.human, plan1.robot, plan1.robot_target, plan1.human_target
    d_out, d_crease = _doubled_side(c[A], c[D], o[A], o[D])
    c_out, c_crease = _doubled_side(c[B], c[C], o[B], o[C])
    return np.array([d_out, c_out, c_crease, d_crease])


def _start_reach(params: ScriptParams, s: ScriptState, t: float, plan: FoldPlan,
                 p_now: np.ndarray) -> ScriptState:
    rng = _rng(params, s)
    goal = grasp_goal(plan, params.table_top)
    if params.never_grab:
        goal = goal + np.array([0.0, 0.0, HOVER_HEIGHT])
    yaw = _yaw(plan.hand_line) + float(np.clip(YAW_NOISE * rng.standard_normal(),
                                               -YAW_LIMIT, YAW_LIMIT))
    return _enter(s, Phase.REACH, t, T=_vary(rng, params.reach_duration,
                                             params.speed_variability),
                  p0=p_now, p1=goal, yaw0=s.yaw1, yaw1=yaw, plan=plan,
                  lateral=float(params.path_variability * rng.standard_normal()))


def step(params: ScriptParams, s: ScriptState, t: float, corners: np.ndarray,
         robot_holding: bool, robot_point=None) -> ScriptState:
    """Advance the script to time ``t`` [s] given the cloth corners (4×3, W), whether the
    robot holds a corner and the robot's grasp point (3, W; None when unknown: read when the
    person waits for the robot, to see which corner it took, and for ``adapt_to_robot``).
    Returns the same object when nothing changes."""
    if not robot_holding and not s.robot_released:
        s = dataclasses.replace(s, robot_released=True)
    ph = Phase(s.phase)
    elapsed = t - s.t0
    if ph == Phase.WAIT_START and t >= params.start_delay:
        o = np.array(corners, dtype=float).reshape(4, 3)
        plan = choose_fold(o, _rng(params, s, 1), params.operator_xy, params.first_corner,
                           params.fold_direction)
        return _start_reach(params, s, t, plan, pinch(params, s, t))
    if ph == Phase.REACH and elapsed >= s.T:
        if params.never_grab:
            return _enter(s, Phase.HOVER, t, p0=s.p1, yaw0=s.yaw1)
        rng = _rng(params, s)
        return _enter(s, Phase.CLOSE, t, p0=s.p1, yaw0=s.yaw1, closed=True,
                      T=CLOSE_TIME + _vary(rng, params.dwell, params.speed_variability))
    if ph == Phase.CLOSE and elapsed >= s.T:
        return _enter(s, Phase.WAIT_ROBOT, t, p0=s.p1)
    if ph == Phase.WAIT_ROBOT and robot_holding and s.robot_released:
        plan = plan_for_robot_corner(s.plan, robot_point)
        if plan is not s.plan:
            s = dataclasses.replace(s, plan=plan)
        rng = _rng(params, s)
        goal = lay_goal(s.plan)
        length = float(np.linalg.norm((goal - s.p1)[:2])) + 2.0 * fold_lift(params, s.plan,
                                                                             s.fold)
        T = _vary(rng, length / params.carry_speed(s.fold), params.speed_variability)
        pause = None
        if rng.random() < params.hesitation_probability:
            pause = Hesitation(at=float(rng.uniform(0.3, 0.7)),
                               duration=float(rng.uniform(0.3, 1.2)))
        b0 = (np.array(robot_point, dtype=float) if robot_point is not None
              else np.full(3, np.nan))
        return _enter(s, Phase.LIFT, t, T=T, p0=s.p1, p1=goal, pause=pause,
                      lateral=float(params.path_variability * rng.standard_normal()),
                      tau=0.0, rate=1.0, t_upd=t, b0=b0, accepted_lag=0.0, wait_time=0.0)
    if ph in (Phase.LIFT, Phase.CARRY, Phase.LAY):
        if params.adapt_to_robot:  # only a robot that holds its corner is waited for
            s = adapt_step(params, s, t, robot_point if robot_holding else None)
            elapsed = motion_time(s, t)
        prog = progress_with_pause(elapsed, s.T, s.pause)
        early_at = params.release_early_at if s.fold == 0 else -1.0
        if early_at > 0.0 and prog >= early_at:
            return _enter(s, Phase.OPEN, t, p0=pinch(params, s, t), yaw0=s.yaw1, T=OPEN_TIME,
                          closed=False, early=True, robot_released=False)
        if elapsed >= motion_duration(s.T, s.pause):
            return _enter(s, Phase.OPEN, t, p0=s.p1, yaw0=s.yaw1, T=OPEN_TIME, closed=False,
                          robot_released=False)
        new = Phase.LIFT if prog < 0.2 else (Phase.LAY if prog > 0.8 else Phase.CARRY)
        if new != ph:
            return dataclasses.replace(s, phase=int(new))
        return s
    if ph == Phase.OPEN and elapsed >= s.T:
        rng = _rng(params, s)
        return _enter(s, Phase.WITHDRAW, t, p1=params.rest.copy(), yaw1=np.pi,
                      T=_vary(rng, params.reach_duration, params.speed_variability),
                      lateral=float(params.path_variability * rng.standard_normal()))
    if ph == Phase.WITHDRAW and elapsed >= s.T:
        if s.early or s.fold >= 1:
            return _enter(s, Phase.DONE, t, p0=s.p1, yaw0=s.yaw1, fold=2 if not s.early
                          else s.fold)
        rng = _rng(params, s)
        return _enter(s, Phase.PAUSE, t, p0=s.p1, yaw0=s.yaw1, T=float(rng.uniform(0.5, 1.5)))
    if ph == Phase.PAUSE and elapsed >= s.T:
        outline = second_outline(s.plan, corners)
        plan = choose_fold(outline, _rng(params, s, 1), params.operator_xy,
                           perpendicular_to=s.plan.hand_line)
        s2 = dataclasses.replace(s, fold=1, plan1=s.plan)
        return _start_reach(params, s2, t, plan, s.p1)
    return s


def pinch(params: ScriptParams, s: ScriptState, t: float) -> np.ndarray:
    """Right-hand pinch point [m] in W at time ``t`` (continuous within a phase)."""
    ph = Phase(s.phase)
    elapsed = t - s.t0
    if ph in (Phase.REACH, Phase.WITHDRAW):
        sp = float(min_jerk(elapsed / s.T))
        d = s.p1 - s.p0
        n = np.array([-d[1], d[0], 0.0])
        n /= np.linalg.norm(n) + 1e-12
        arc = np.sin(np.pi * sp)
        return s.p0 + sp * d + arc * (APPROACH_ARC * np.array([0, 0, 1.0]) + s.lateral * n)
    if ph in (Phase.LIFT, Phase.CARRY, Phase.LAY):
        prog = progress_with_pause(motion_time(s, t), s.T, s.pause)
        return fold_path(s.p0, s.p1, prog, fold_lift(params, s.plan, s.fold), s.lateral)
    if ph in (Phase.CLOSE, Phase.WAIT_ROBOT, Phase.HOVER):
        return s.p1.copy() if ph != Phase.HOVER else s.p0.copy()
    return s.p0.copy()


def hand_yaw(s: ScriptState, t: float) -> float:
    """Hand-line yaw [rad] at ``t``: turns with the reach/withdraw, held during the fold."""
    ph = Phase(s.phase)
    if ph in (Phase.REACH, Phase.WITHDRAW):
        sp = float(min_jerk((t - s.t0) / s.T))
        dy = (s.yaw1 - s.yaw0 + np.pi) % (2 * np.pi) - np.pi
        return s.yaw0 + sp * dy
    return s.yaw1


def fold_progress(s: ScriptState, t: float) -> float:
    """Path fraction of the current fold motion (0 outside one)."""
    if Phase(s.phase) in (Phase.LIFT, Phase.CARRY, Phase.LAY):
        return progress_with_pause(motion_time(s, t), s.T, s.pause)
    return 0.0
