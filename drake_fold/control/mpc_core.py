"""Pure numeric core of the collaborative MPC of the grasp-point position (and the fold geometry).

The robot's corner follows the operator's corner so that the held edge stays straight and is
never over-stretched. Over a horizon of ``N`` steps of length ``h`` the QP chooses knot velocities
``v_1..v_N`` (3 each; ``v_0`` is the current command velocity) and positions ``p_1..p_N``::

    min  Σ_k (p_k − r_k)ᵀ W (p_k − r_k) + w_v ‖v_k − ṙ_k‖² + w_a ‖v_k − v_{k−1}‖² + w_s s_k²
    s.t. p_{k+1} = p_k + h (v_k + v_{k+1})/2        (velocity piecewise linear in time)
         |v_k − v_{k−1}| ≤ a h per axis,  v_k,xy in the inner S-gon of the speed disc,
         |v_k,z| ≤ v_z,  box_lo ≤ p_k ≤ box_hi (z ≥ table + min height),
         n_kᵀ (p_k − c_k) ≤ L + s_k,  s_k ≥ 0        (edge length, linearised about the last plan)

The reference is ``r_k = c_k + e + δ``: ``c_k`` the operator's corner predicted from the hand
tracker (latency compensated by linear extrapolation), ``e`` the held edge from the operator's
corner to the robot's (at most ``L`` long), ``δ`` the admittance offset. ``n_k`` is the unit
direction of ``p_k − c_k`` in the previous plan; the matrix is rewritten (one refactorisation)
only when a direction turned by more than :data:`NORMAL_UPDATE_ANGLE`, so most ticks only
update vectors. Speeds hold along the whole piecewise-linear velocity since the constraint sets
are convex.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.sparse as sp

from drake_fold import vec
from drake_fold.control.diff_ik_core import INACCURATE, MAX_ITER, OSQP_INF, SOLVED, OsqpWorkspace
from drake_fold.frozen import replace

#: Edge-constraint directions are refreshed when one turned by more than this [rad].
NORMAL_UPDATE_ANGLE = math.radians(2.0)

def _add_rows(M: np.ndarray) -> np.ndarray:
    """Row sums of a 2-D array (``M.sum(axis=1)``, by the ufunc reduce it calls)."""
    return np.add.reduce(M, axis=1)


#: mpc_status codes.
MPC_OK, MPC_INACCURATE, MPC_NO_PLAN, MPC_BAD_INPUT, MPC_SOLVER_FAILED = 0, 1, 2, 3, 4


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


def yaw_of_rotation(R: np.ndarray) -> float:
    """Yaw [rad] of a grasp frame (the heading of its x axis in the table plane)."""
    return math.atan2(R[1, 0], R[0, 0])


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
    """Hand positions/velocities (len(times), 3) extrapolated ``latency + t`` ahead (capped)."""
    t = np.asarray(times, dtype=float) + latency
    pos = p + np.minimum(t, max_extrapolation)[:, None] * v
    vel = np.where((t < max_extrapolation)[:, None], v, 0.0)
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
        plan_source: the plan object last seen (identity only: the same object needs no
            re-reading; a copy with the same content is recognised by ``plan_key``).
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
    plan_source: object = None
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
    geom = fold_geometry(plan)
    if state.plan is None or geom is None or state.plan_key != plan_key(geom):
        state = latch_plan(state, plan, hand, yaw_offset, ee_yaw, hand_line, pinch)
    return replace(state, plan_source=plan if state.plan is not None else None)


class CollaborativeMpcCore:
    """The sparse osqp MPC, set up once; :meth:`solve` updates vectors and warm-starts.

    Args:
        preset: :class:`~drake_fold.control.presets.MpcPreset`.
        table_top_height: table top above the robot base [m] (for the minimum height).
    """

    def __init__(self, preset, table_top_height: float = 0.20) -> None:
        self.preset = pr = preset
        N, h = pr.horizon, pr.step
        self.N, self.h = N, h
        S = pr.speed_polygon_sides
        self.box_lo = np.array(pr.workspace_min, dtype=float)
        self.box_lo[2] = max(self.box_lo[2], table_top_height + pr.min_height_over_table)
        self.box_hi = np.array(pr.workspace_max, dtype=float)
        if not (self.box_lo < self.box_hi).all():
            raise ValueError("workspace box is empty above the table's minimum height")
        vxy = math.sqrt(pr.max_speed ** 2 - pr.max_vertical_speed ** 2)
        ang = (np.arange(S) + 0.5) * 2.0 * math.pi / S
        self.sides = np.c_[np.cos(ang), np.sin(ang)]
        self.side_rhs = vxy * math.cos(math.pi / S)  # vertices on the disc of radius vxy
        nv, npos = 3 * N, 3 * N
        self.iv, self.ip, self.isl = 0, nv, nv + npos
        n = nv + npos + N
        self.n = n
        # ---- cost (constant) ------------------------------------------------------------
        Wp = np.array([pr.position_weight, pr.position_weight, pr.vertical_weight])
        wpos = np.tile(Wp, N)
        wpos[-3:] *= 1.0 + pr.terminal_weight
        self.wpos = wpos
        Pv = 2.0 * pr.velocity_weight * sp.eye(nv)
        Dd = sp.eye(N) - sp.eye(N, k=-1)  # v_k − v_{k−1} (v_0 enters the linear term)
        Pv = Pv + 2.0 * pr.acceleration_weight * sp.kron(Dd.T @ Dd, sp.eye(3))
        P = sp.block_diag([Pv, sp.diags(2.0 * wpos), 2.0 * pr.edge_slack_weight * sp.eye(N)])
        # ---- constraints -------------------------------------------------------------------
        blocks, self.row = [], {}
        r = 0

        def add(name, M):
            nonlocal r
            blocks.append(sp.csc_matrix(M))
            self.row[name] = (r, r + M.shape[0])
            r += M.shape[0]

        Ivv = sp.eye(nv)
        Zv = sp.csc_matrix((nv, nv))
        # dynamics: p_k − p_{k−1} − h/2 (v_{k−1} + v_k) = 0  (p_0, v_0 in the bounds)
        Dp = sp.kron(sp.eye(N) - sp.eye(N, k=-1), sp.eye(3))
        Sv = sp.kron(sp.eye(N) + sp.eye(N, k=-1), sp.eye(3))
        add("dyn", sp.hstack([-0.5 * h * Sv, Dp, sp.csc_matrix((nv, N))]))
        add("speed_xy", sp.hstack([sp.kron(sp.eye(N), np.c_[self.sides, np.zeros(S)]),
                                   sp.csc_matrix((S * N, npos + N))]))
        add("speed_z", sp.hstack([sp.kron(sp.eye(N), np.array([[0.0, 0.0, 1.0]])),
                                  sp.csc_matrix((N, npos + N))]))
        add("accel", sp.hstack([sp.kron(Dd, sp.eye(3)), sp.csc_matrix((nv, npos + N))]))
        add("box", sp.hstack([Zv, Ivv, sp.csc_matrix((npos, N))]))
        ones_pattern = sp.kron(sp.eye(N), np.ones((1, 3)))
        add("edge", sp.hstack([sp.csc_matrix((N, nv)), ones_pattern, -sp.eye(N)]))
        add("slack", sp.hstack([sp.csc_matrix((N, nv + npos)), sp.eye(N)]))
        A = sp.vstack(blocks, format="csc")
        A.sort_indices()
        self.m = A.shape[0]
        self.A = A
        # Where the edge normals live in A.data (csc: column-major, rows sorted).
        e0, _ = self.row["edge"]
        self._edge_data_idx = np.empty((N, 3), dtype=int)
        for k in range(N):
            for j in range(3):
                col = self.ip + 3 * k + j
                start, end = A.indptr[col], A.indptr[col + 1]
                rows = A.indices[start:end]
                self._edge_data_idx[k, j] = start + int(np.nonzero(rows == e0 + k)[0][0])
        self.normals = np.tile([1.0, 0.0, 0.0], (N, 1))
        A.data[self._edge_data_idx.reshape(-1)] = self.normals.reshape(-1)
        self.lower = np.zeros(self.m)
        self.upper = np.zeros(self.m)
        self._fill_constant_bounds()
        # shift(): knot k takes knot k + 1's values, the last knot repeats (one gather).
        nxt = np.minimum(np.arange(N) + 1, N - 1)
        knots3 = (3 * nxt[:, None] + np.arange(3)).reshape(-1)
        self._shift_index = np.concatenate([knots3, self.ip + knots3, self.isl + nxt])
        self._cos_update = math.cos(NORMAL_UPDATE_ANGLE)
        # Rows of the blocks solve() rewrites, and its constant cost factors.
        self._dyn_row, self._accel_row = self.row["dyn"][0], self.row["accel"][0]
        self._box_rows, self._edge_rows = self.row["box"], self.row["edge"]
        self._q_template = np.zeros(n)
        self._q_template[self.isl:] = 0.1 * pr.edge_slack_weight
        self._q_velocity = -2.0 * pr.velocity_weight
        self._q_accel = -2.0 * pr.acceleration_weight
        self._q_position = -2.0 * self.wpos
        self.qp = OsqpWorkspace(P, np.zeros(n), A, self.lower, self.upper,
                                eps_abs=pr.solver_tolerance, eps_rel=pr.solver_tolerance,
                                max_iter=pr.max_iterations)
        self.refactorisations = 0

    def _fill_constant_bounds(self) -> None:
        pr, h = self.preset, self.h
        a, b = self.row["speed_xy"]
        self.lower[a:b], self.upper[a:b] = -OSQP_INF, self.side_rhs
        a, b = self.row["speed_z"]
        self.lower[a:b], self.upper[a:b] = -pr.max_vertical_speed, pr.max_vertical_speed
        a, b = self.row["accel"]
        self.lower[a:b], self.upper[a:b] = -pr.max_acceleration * h, pr.max_acceleration * h
        a, b = self.row["slack"]
        self.lower[a:b], self.upper[a:b] = 0.0, OSQP_INF
        a, b = self.row["edge"]
        self.lower[a:b] = -OSQP_INF

    def solve(self, p0: np.ndarray, v0: np.ndarray, ref_pos: np.ndarray, ref_vel: np.ndarray,
              corner_pos: np.ndarray, edge_limit: float, warm: np.ndarray | None = None,
              linearize_at: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int]:
        """Plan the horizon.

        Args:
            p0, v0: current commanded grasp-point position [m] and velocity [m/s] (3 each).
            ref_pos, ref_vel: (N, 3) reference positions [m] and velocities [m/s].
            corner_pos: (N, 3) predicted operator corner [m].
            edge_limit: maximum corner distance ``L`` [m] (≤ 0 disables the constraint).
            warm: previous solution (n) to warm-start from (shifted by the caller), or None.
            linearize_at: solution (n) whose positions set the edge-constraint normals
                (default ``warm``; the caller passes the one-step-shifted plan when it
                warm-starts from the unshifted one).

        Returns:
            ``(v (N, 3) knot velocities, p (N, 3) positions, status)`` with status
            :data:`MPC_OK`, :data:`MPC_INACCURATE` or :data:`MPC_SOLVER_FAILED` (then v, p are
            zeros and the caller must hold).
        """
        pr, N, h = self.preset, self.N, self.h
        a_h = pr.max_acceleration * h
        # bounds that depend on the state
        a = self._dyn_row
        self.lower[a:a + 3] = self.upper[a:a + 3] = p0 + 0.5 * h * v0
        self.lower[a + 3:a + 3 * N] = self.upper[a + 3:a + 3 * N] = 0.0
        a = self._accel_row
        self.lower[a:a + 3], self.upper[a:a + 3] = v0 - a_h, v0 + a_h
        # the box, widened only as far as a command already outside/heading out must go to stop
        d_stop = v0 * v0 / (2.0 * pr.max_acceleration)
        lo = np.minimum(self.box_lo, p0 - np.where(v0 < 0.0, d_stop, 0.0))
        hi = np.maximum(self.box_hi, p0 + np.where(v0 > 0.0, d_stop, 0.0))
        a, b = self._box_rows
        self.lower[a:b].reshape(N, 3)[:] = lo
        self.upper[a:b].reshape(N, 3)[:] = hi
        # edge normals: directions from the operator's corner to the robot in the last plan
        Ax = None
        a, b = self._edge_rows
        if edge_limit > 0.0:
            base = linearize_at if linearize_at is not None else warm
            guess = base[self.ip:self.isl].reshape(N, 3) if base is not None else ref_pos
            d = guess - corner_pos
            # (np.add / np.minimum .reduce: what .sum / .min call, without their wrappers)
            norms = np.sqrt(_add_rows(d * d))  # np.linalg.norm(d, axis=1)
            good = norms > 1e-6
            new = np.where(good[:, None], d / np.maximum(norms, 1e-6)[:, None], self.normals)
            # a direction turned by more than NORMAL_UPDATE_ANGLE (arccos is decreasing)
            if np.minimum.reduce(_add_rows(new * self.normals)) < self._cos_update:
                self.normals = new
                self.A.data[self._edge_data_idx.reshape(-1)] = new.reshape(-1)
                Ax = self.A.data
                self.refactorisations += 1
            self.upper[a:b] = edge_limit + _add_rows(self.normals * corner_pos)
        else:
            self.upper[a:b] = OSQP_INF
        # linear cost
        # (the template holds a linear, exact-penalty slack cost, so small violations are not
        # traded for tracking: any slack costs at least edge_slack_weight/10 per metre)
        q = self._q_template.copy()
        q[:3 * N] = self._q_velocity * ref_vel.reshape(-1)
        q[:3] += self._q_accel * v0
        q[self.ip:self.isl] = self._q_position * ref_pos.reshape(-1)
        x, status_val = self.qp.solve(q=q, lower=self.lower, upper=self.upper, Ax=Ax, x0=warm)
        result = self._accept(x, status_val, v0)
        if result is not None:
            return result
        return np.zeros((N, 3)), np.zeros((N, 3)), MPC_SOLVER_FAILED

    def _accept(self, x: np.ndarray | None, status_val: int, v0: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, int] | None:
        """``(v, p, status)`` of a usable solution (solved, or inaccurate but feasible), else
        None."""
        if x is None or not vec.all_finite(x) or status_val not in (SOLVED, INACCURATE,
                                                                         MAX_ITER):
            return None
        N = self.N
        v = x[:3 * N].reshape(N, 3)
        p = x[self.ip:self.isl].reshape(N, 3)
        if status_val == SOLVED:
            return v, p, MPC_OK
        if self._feasible(v, v0):
            return v, p, MPC_INACCURATE
        return None

    def _feasible(self, v: np.ndarray, v0: np.ndarray, tol: float = 1e-3) -> bool:
        """Speed and acceleration constraints hold (for an inaccurate solution)."""
        pr = self.preset
        if (v[:, :2] @ self.sides.T).max() > self.side_rhs + tol:
            return False
        if np.abs(v[:, 2]).max() > pr.max_vertical_speed + tol:
            return False
        dv = np.diff(np.vstack([v0, v]), axis=0)
        return bool(np.abs(dv).max() <= pr.max_acceleration * self.h + tol)

    def shift(self, x: np.ndarray) -> np.ndarray:
        """A solution shifted one horizon step (for warm starts; last step repeated)."""
        return x[self._shift_index]

    def last_solution(self) -> np.ndarray | None:
        """The raw primal solution of the last solve (n)."""
        raw = self.qp._raw
        return np.array(raw.solution.x) if raw is not None else None
