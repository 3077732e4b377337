"""Pure core of the collaborative MPC follower: its state, the fold geometry, the hand's
prediction and the grip offset.

The robot's corner follows the operator's corner so that the held edge stays straight and is
never over-stretched. The QP that plans the grasp point over the horizon
(:class:`~.mpc_qp.CollaborativeMpcCore`) is in :mod:`~.mpc_qp`; its reference is
``r_k = c_k + e + δ``: ``c_k`` the operator's corner predicted from the hand tracker (latency
compensated by linear extrapolation, :func:`predict_hand`), ``e`` the held edge from the
operator's corner to the robot's (at most ``L`` long), ``δ`` the admittance offset.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.control.follower_kernels import predict_hand_into
from drake_fold.control.grasp_core import quat_multiply
from drake_fold.control.mpc_qp import MPC_NO_PLAN
from drake_fold.numerics import vec
from drake_fold.numerics.compiled import as_f64
from drake_fold.numerics.frozen import replace


@dataclasses.dataclass(frozen=True)
class FoldGeometry:
    """The numbers of a fold plan the followers use (W, metres)."""

    human_corner: np.ndarray
    robot_start: np.ndarray
    robot_end: np.ndarray
    human_end: np.ndarray
    held_edge_length: float
    fold_axis: np.ndarray


def _attr(plan, name: str) -> np.ndarray:
    for key in (f"{name}_W", name):
        if hasattr(plan, key):
            return np.asarray(getattr(plan, key), dtype=float).reshape(-1)
    raise AttributeError(f"fold plan has no {name!r} (nor {name}_W)")


def fold_geometry(plan) -> FoldGeometry | None:
    """Read a FoldPlan (``drake_fold.decision.fold_plan``) or any object with its fields.

    Accepts ``human_corner``, ``robot_start``, ``robot_end``, ``human_end`` (3 each, with or
    without a ``_W`` suffix), ``held_edge_length`` and ``fold_axis``. Returns None for None.

    Raises:
        ValueError: a field is missing, not finite, or the fold axis has no direction.
    """
    if plan is None:
        return None
    try:
        fields = {n: _attr(plan, n) for n in ("human_corner", "robot_start", "robot_end",
                                               "human_end", "fold_axis")}
        length = float(plan.held_edge_length)
    except (AttributeError, TypeError) as e:
        raise ValueError(f"not a fold plan: {e}") from None
    axis = fields["fold_axis"]
    if axis.size == 2:
        axis = np.r_[axis, 0.0]
    if not all(vec.all_finite(v) for v in fields.values()) or not math.isfinite(length):
        raise ValueError("fold plan has non-finite values")
    n = float(np.linalg.norm(axis[:2]))
    if n < 1e-9 or not length > 0.0:
        raise ValueError("fold plan has no fold axis or a non-positive edge length")
    return FoldGeometry(fields["human_corner"][:3], fields["robot_start"][:3],
                        fields["robot_end"][:3], fields["human_end"][:3], length,
                        np.r_[axis[:2] / n, 0.0])


def yaw_quaternion(yaw: float) -> np.ndarray:
    """Quaternion wxyz of the grasp frame pointing down (z_G = −z_W) with yaw about W z [rad].

    ``R_WG = Rz(yaw) · Rx(π)``.
    """
    return np.array([0.0, math.cos(0.5 * yaw), math.sin(0.5 * yaw), 0.0])


def wrap_angle(a: float) -> float:
    """Angle wrapped to (−π, π] [rad]."""
    return math.atan2(math.sin(a), math.cos(a))


def yaw_track_step(yaw: float, rate: float, yaw_ref: float, h: float, max_rate: float,
                   max_accel: float) -> tuple[float, float]:
    """One step of a rate- and acceleration-limited yaw tracker that brakes in time.

    Returns:
        ``(yaw, rate)`` after ``h`` seconds [rad, rad/s].
    """
    err = wrap_angle(yaw_ref - yaw)
    braking = math.sqrt(2.0 * max_accel * abs(err))
    desired = math.copysign(min(max_rate, braking, abs(err) / max(h, 1e-9)), err)
    dv = max(-max_accel * h, min(max_accel * h, desired - rate))
    new_rate = rate + dv
    return wrap_angle(yaw + 0.5 * h * (rate + new_rate)), new_rate


def predict_hand(p: np.ndarray, v: np.ndarray, times: np.ndarray, latency: float,
                 max_extrapolation: float) -> tuple[np.ndarray, np.ndarray]:
    """Hand positions/velocities (len(times), 3) extrapolated ``latency + t`` ahead (capped at
    ``max_extrapolation`` [s], beyond which the hand is held still); the MPC's compiled rule,
    :func:`~drake_fold.control.follower_kernels.predict_hand_into`."""
    times = np.ravel(as_f64(times))
    pos, vel = np.empty((times.size, 3)), np.empty((times.size, 3))
    predict_hand_into(as_f64(p).reshape(3), as_f64(v).reshape(3), times, float(latency),
                      float(max_extrapolation), pos, vel)
    return pos, vel


@dataclasses.dataclass(frozen=True)
class FollowerState:
    """What a follower (MPC, original, admittance-only) carries from tick to tick.

    Attributes:
        started: ``p`` has been set from ``ee_position_W``.
        p, v: commanded grasp-point position [m] and velocity [m/s] (3 each).
        yaw, yaw_rate: commanded gripper yaw [rad] and rate [rad/s].
        plan: the latched fold geometry (None: no plan yet).
        plan_key: content key of the latched plan (a plan with other corners re-latches; the
            same plan copied through the Context — a new object each tick — does not).
        hand_to_corner: hand position minus the operator's corner at the latch, refined
            until the fold starts (:func:`refine_grip_offset`) [m].
        offset_samples: hand estimates averaged into ``hand_to_corner`` [-].
        edge: operator's corner → robot corner at the latch, at most L long [m].
        edge_angle0, yaw0: held-edge heading and gripper yaw at the latch [rad].
        admittance: the admittance state (:class:`~.admittance.AdmittanceState`).
        warm: the last QP solution (MPC) for warm starts.
        last_hand: hand position at the previous command tick (original follower) [m].
        collaborating: the last tick was in the task's Collaborate phase (original follower).
        plan_source: the plan object last seen (identity only: the same object needs no
            re-reading; a copy with the same content is recognised by ``plan_key``).
        tilt: the fold's tool tilt relative to straight down (quaternion w, x, y, z) from the
            plan (``FoldPlan.tool_tilt_wxyz``), composed into the target's orientation.
        target, twist, status: the outputs (7, 6, code).
    """

    started: bool = False
    p: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    v: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    yaw_rate: float = 0.0
    plan: FoldGeometry | None = None
    plan_key: int = 0
    hand_to_corner: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    offset_samples: int = 0
    hand_yaw0: float = math.nan
    edge: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    edge_angle0: float = 0.0
    yaw0: float = 0.0
    admittance: object = None
    warm: np.ndarray | None = None
    last_hand: np.ndarray | None = None
    collaborating: bool = False
    plan_source: object = None
    tilt: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    target: np.ndarray = dataclasses.field(default_factory=lambda: np.full(7, np.nan))
    twist: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(6))
    status: int = MPC_NO_PLAN

    def __deepcopy__(self, memo) -> FollowerState:
        # Immutable by contract (every update makes a new state with dataclasses.replace and
        # no array in it is written in place), so Drake's copy of the Context's abstract
        # state need not duplicate it: a deep copy at every tick cost most of the run time.
        return self


def finite(*arrays) -> bool:
    """All given arrays are finite (None counts as not finite)."""
    return all(a is not None and vec.all_finite(a) for a in arrays)


def start_state(state: FollowerState, ee_position: np.ndarray, ee_yaw: float | None
                ) -> FollowerState:
    """Set the commanded position from the measurement on the first valid tick."""
    if state.started or not finite(ee_position):
        return state
    yaw = float(ee_yaw) if ee_yaw is not None and math.isfinite(ee_yaw) else state.yaw
    return replace(state, started=True, p=np.array(ee_position, dtype=float),
                   v=np.zeros(3), yaw=yaw, yaw_rate=0.0)


def heading(v) -> float:
    """Heading [rad] of a vector's table-plane part (NaN when missing or near vertical)."""
    if v is None or not finite(v):
        return math.nan
    if math.hypot(float(v[0]), float(v[1])) < 1e-3:
        return math.nan
    return math.atan2(float(v[1]), float(v[0]))


def grip_offset(state: FollowerState, hand_line) -> np.ndarray:
    """The hand-to-corner offset [m] now: the latched one turned about z by the hand line's
    heading change since the latch (unchanged when either heading is unknown)."""
    turn = wrap_angle(heading(hand_line) - state.hand_yaw0) if math.isfinite(
        state.hand_yaw0) else math.nan
    if not math.isfinite(turn):
        return state.hand_to_corner
    c, s = math.cos(turn), math.sin(turn)
    o = state.hand_to_corner
    return np.array([c * o[0] - s * o[1], s * o[0] + c * o[1], o[2]])


def pinch_offset(hand_line, forward: float, drop: float) -> np.ndarray | None:
    """HandRight − pinch point [m] from the hand model, or None without a usable hand line.

    The thumb–index pinch lies ``forward`` [m] ahead of the Kinect's HandRight joint (the
    palm centre) along the table-plane direction of the hand line (WristRight → HandRight,
    ``hand_line`` [m]) and ``drop`` [m] below it. None when the hand line is missing or its
    table-plane part is under 2 cm (a near-vertical hand has no heading).
    """
    if hand_line is None or not finite(hand_line):
        return None
    n = math.hypot(float(hand_line[0]), float(hand_line[1]))
    if n < 0.02:
        return None
    return np.array([-forward * float(hand_line[0]) / n, -forward * float(hand_line[1]) / n,
                     drop])


def grip_offset_sample(hand, geom: FoldGeometry, hand_line=None,
                       pinch: tuple[float, float] | None = None) -> np.ndarray:
    """One sample [m] of the hand-to-corner offset: hand minus the plan's operator corner.

    With a ``pinch`` model ``(forward, drop)`` [m] (see :func:`pinch_offset`) and a usable
    hand line, the component along the fold axis is the model's HandRight − pinch instead:
    along the fold axis the robot then mirrors where the hand actually pinches (people grab
    1–3 cm inside the corner, which the plan's corner does not know); across it, the plan's
    corner keeps the held edge at its planned length.
    """
    sample = np.asarray(hand, dtype=float) - geom.human_corner
    model = pinch_offset(hand_line, *pinch) if pinch is not None else None
    if model is None:
        return sample
    a = geom.fold_axis
    return sample + a * float(a @ (model - sample))


def refine_grip_offset(state: FollowerState, hand, collaborating: bool | None, h: float,
                       window: float, radius: float, hand_line=None,
                       pinch: tuple[float, float] | None = None) -> FollowerState:
    """Average the hand-to-corner offset over the first ``window`` [s] after the plan latch.

    The offset latched with the plan comes from one hand estimate, so its error (the
    estimate's noise at that instant, up to a few cm with a Kinect glitch) would bias the
    whole fold. While the task is not collaborating yet (``collaborating`` False: the person
    has just grabbed their corner and waits) each tick's sample (:func:`grip_offset_sample`
    with ``hand_line`` and ``pinch``) within ``radius`` [m] of the current offset joins a
    plain mean, for ``window`` seconds' worth of ticks of length ``h`` [s]; then the offset is
    fixed for the fold (a mean up to the fold also took in the hand setting off 0.3-0.5 s
    before the task enters Collaborate). Once collaborating, or when ``collaborating`` is
    None (no mode input), nothing changes.
    """
    if (collaborating is None or collaborating or window <= 0.0 or state.plan is None
            or state.offset_samples * h >= window or not finite(hand)):
        return state
    sample = grip_offset_sample(hand, state.plan, hand_line, pinch)
    if state.offset_samples > 0 and vec.norm(sample - state.hand_to_corner) > radius:
        return state
    n = state.offset_samples + 1
    return replace(state, offset_samples=n,
                   hand_to_corner=state.hand_to_corner + (
                                   sample - state.hand_to_corner) / n)


def seed_yaw(state: FollowerState, ee_yaw: float | None, ee_position, hand) -> FollowerState:
    """Before the fold: the yaw command and its reference start from the gripper as it is.

    The plan is latched when it is made, with the gripper's yaw then; the grasp turns the
    gripper to the corner's yaw after that. Until the task collaborates, the yaw (and its
    reference ``yaw0``) is set to the measured ``ee_yaw`` [rad] and ``edge_angle0`` to the
    heading of gripper − held corner now (``hand`` [m] minus the grip offset), so the first
    collaborating tick continues from the grasp instead of turning back to the plan-time yaw.
    Nothing changes without a plan or a finite yaw.
    """
    if state.plan is None or ee_yaw is None or not math.isfinite(ee_yaw):
        return state
    angle = heading(np.asarray(ee_position, dtype=float) - (np.asarray(hand, dtype=float)
                                                              - state.hand_to_corner)
                    ) if finite(ee_position, hand) else math.nan
    return replace(state, yaw0=float(ee_yaw), yaw=float(ee_yaw), yaw_rate=0.0,
                   edge_angle0=angle if math.isfinite(angle) else state.edge_angle0)


def latch_plan(state: FollowerState, plan, hand: np.ndarray, yaw_offset: float,
               ee_yaw: float | None, hand_line=None,
               pinch: tuple[float, float] | None = None) -> FollowerState:
    """Latch a new fold plan: edge vector, hand-to-corner offset (:func:`grip_offset_sample`
    with ``pinch``), yaw references."""
    geom = fold_geometry(plan)
    if geom is None:
        return replace(state, plan=None, plan_key=0)
    e = geom.robot_start - geom.human_corner
    n = float(np.linalg.norm(e))
    if n > geom.held_edge_length:
        e = e * (geom.held_edge_length / n)
    angle0 = math.atan2(e[1], e[0])
    if ee_yaw is not None and math.isfinite(ee_yaw):
        yaw0 = float(ee_yaw)
    elif state.started and state.plan is not None:
        yaw0 = state.yaw
    else:
        yaw0 = wrap_angle(angle0 + yaw_offset)
    offset = grip_offset_sample(hand, geom, hand_line, pinch) if finite(hand) else np.zeros(3)
    yaw = state.yaw if state.started and state.plan is not None else yaw0
    return replace(state, plan=geom, plan_key=plan_key(geom), hand_to_corner=offset,
                   offset_samples=1 if finite(hand) else 0,
                   hand_yaw0=heading(hand_line), edge=e, edge_angle0=angle0,
                   yaw0=yaw0, yaw=yaw, warm=None)


def braking_step(state: FollowerState, h: float, max_accel: float, status: int
                 ) -> FollowerState:
    """Hold: decelerate the command to rest at ``max_accel`` [m/s²], keep the yaw."""
    dv = np.clip(-state.v, -max_accel * h, max_accel * h)
    v = state.v + dv
    p = state.p + 0.5 * h * (state.v + v)
    return with_outputs(state, status, p=p, v=v, yaw_rate=0.0)


def with_outputs(state: FollowerState, status: int, **changes) -> FollowerState:
    """Fill the outputs from the commanded position/velocity/yaw, after the field ``changes``
    (one copy of the state for both)."""
    p, v = changes.get("p", state.p), changes.get("v", state.v)
    half = 0.5 * changes.get("yaw", state.yaw)
    target = np.array([p[0], p[1], p[2], 0.0, math.cos(half), math.sin(half), 0.0])
    if state.tilt[0] != 1.0:  # Rz(yaw)·Rx(π), then the fold's tilt in the grasp frame
        target[3:] = quat_multiply(target[3:], state.tilt)
    twist = np.array([0.0, 0.0, changes.get("yaw_rate", state.yaw_rate), v[0], v[1], v[2]])
    return replace(state, target=target, twist=twist, status=int(status), **changes)


def plan_key(geom: FoldGeometry) -> int:
    """A content key of a fold geometry (corners rounded to 0.1 mm)."""
    parts = np.concatenate([geom.human_corner, geom.robot_start, geom.robot_end, geom.human_end,
                            [geom.held_edge_length]])
    return hash(tuple(np.round(parts, 4).tolist()))


def step_plan_and_start(state: FollowerState, plan, hand, ee_position, ee_yaw,
                        yaw_offset: float, hand_line=None,
                        pinch: tuple[float, float] | None = None) -> FollowerState:
    """Start from the measurement and (re-)latch the plan (:func:`latch_plan`, ``pinch``
    model) when a new plan object arrives."""
    state = start_state(state, ee_position, ee_yaw)
    if plan is None:
        if state.plan is not None:
            state = replace(state, plan=None, plan_key=0, plan_source=None)
        return state
    if plan is state.plan_source and state.plan is not None:
        return state  # the very plan object latched before (plans are immutable)
    tilt = tuple(float(x) for x in getattr(plan, "tool_tilt_wxyz", (1.0, 0.0, 0.0, 0.0)))
    if tilt != state.tilt:
        state = replace(state, tilt=tilt)
    geom = fold_geometry(plan)
    if state.plan is None or geom is None or state.plan_key != plan_key(geom):
        state = latch_plan(state, plan, hand, yaw_offset, ee_yaw, hand_line, pinch)
    return replace(state, plan_source=plan if state.plan is not None else None)
