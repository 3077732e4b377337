"""Follower systems: ``CollaborativeMpc`` (the default), ``AdmittanceFollower``, and their shell.

Every follower has the same ports, so a preset can swap one for another:

    inputs  ``hand_position_W`` (3 [m]), ``hand_velocity_W`` (3 [m/s]) — the HandTracker's
            estimate of the operator's hand; ``fold_plan`` (abstract: a
            :class:`drake_fold.decision.fold_plan.FoldPlan` or None, or any object with its
            fields); ``ee_position_W`` (3 [m], measured grasp point); ``force_W`` (3 [N], the
            force the cloth exerts on the gripper, in W); optional ``ee_yaw_W`` (1 [rad],
            measured gripper yaw; if unconnected the yaw starts from the held-edge heading);
            optional ``hand_time`` (1 [s], capture time of the frame behind the estimate);
            optional ``control_mode`` (1: the task's ControlMode; before Collaborate the MPC
            refines its hand-to-corner offset, see ``mpc_core.refine_grip_offset``).
    outputs ``ee_target_W`` (7: grasp-point position + quaternion wxyz, gripper pointing down),
            ``ee_velocity_W`` (6: feed-forward twist [ω; v]), ``mpc_status`` (1: 0 ok,
            1 inaccurate solve used, 2 no plan → hold, 3 bad input → hold, 4 solver failed →
            hold). Before the first tick ``ee_target_W`` is NaN (the IK then brakes).

State: one abstract value, a :class:`~.mpc_core.FollowerState`, updated by a periodic
unrestricted event. The osqp workspace inside the core is scratch memory warm-started from the
state's last solution.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_fold.control import follower_kernels
from drake_fold.control.admittance import AdmittanceCore, AdmittanceFollowerCore, AdmittanceState
from drake_fold.control.mpc_core import (
    FollowerState,
    braking_step,
    finite,
    grip_offset,
    refine_grip_offset,
    seed_yaw,
    step_plan_and_start,
    with_outputs,
    wrap_angle,
    yaw_track_step,
)
from drake_fold.control.mpc_qp import (
    MPC_BAD_INPUT,
    MPC_INACCURATE,
    MPC_NO_PLAN,
    MPC_OK,
    MPC_SOLVER_FAILED,
    CollaborativeMpcCore,
)
from drake_fold.decision.phases import ControlMode
from drake_fold.numerics import vec
from drake_fold.numerics.compiled import as_f64, fmax, fmin
from drake_fold.numerics.frozen import replace
from drake_fold.port_read import eval_or


class MpcFollowerCore:
    """Pure tick of the collaborative MPC follower (see :mod:`~.mpc_core`).

    Args:
        preset: :class:`~drake_fold.control.presets.ControllerPreset`.
        period: controller tick [s].
        table_top_height: table top above the base [m].
    """

    def __init__(self, preset, period: float, table_top_height: float = 0.20) -> None:
        self.preset = preset
        self.h = float(period)
        self.mpc = CollaborativeMpcCore(preset.mpc, table_top_height)
        self.admittance = AdmittanceCore(preset.admittance, self.h)
        N, H = self.mpc.N, self.mpc.h
        self.times = H * np.arange(1, N + 1)
        # The reference's buffers (rewritten each tick; the QP copies them)
        self._corner, self._ref, self._ref_vel = (np.zeros((N, 3)) for _ in range(3))
        # A tick much shorter than the horizon step moves the plan by a small fraction of a
        # step: the last solution as it is warm-starts osqp in half the iterations of the
        # one-step shift (same solution to the solver tolerance).
        self.shift_warm_start = self.h >= 0.5 * H
        m = preset.mpc
        self._pinch = (m.pinch_forward, m.pinch_drop) if m.grip_point == "hand_model" else None
        self._yaw_offset = np.deg2rad(m.yaw_offset_deg)

    def step(self, state: FollowerState, hand_p, hand_v, plan, ee_p, force, ee_yaw=None,
             solver_fault: bool = False, hand_line=None, hand_age: float = 0.0,
             collaborating: bool | None = None) -> FollowerState:
        """One controller tick; returns the new state with outputs filled.

        ``solver_fault`` (fault injection, :mod:`drake_fold.faults`): the QP is not solved and
        reports failure, exactly as when osqp fails. ``hand_age`` [s]: how old the hand
        estimate is (used with ``mpc.frame_age_compensation``). ``collaborating``: the task's
        control mode is Collaborate (None: unknown); before it the grip offset is refined
        (:func:`~.mpc_core.refine_grip_offset`), the yaw follows the gripper's
        (:func:`~.mpc_core.seed_yaw`) and the command rests on the measured grasp point with
        no QP solved, so the fold starts from the grasp, at rest.
        """
        m, pinch = self.preset.mpc, self._pinch
        try:
            state = step_plan_and_start(state, plan, hand_p, ee_p, ee_yaw, self._yaw_offset,
                                        hand_line, pinch)
        except ValueError:
            return braking_step(state, self.h, m.max_acceleration, MPC_BAD_INPUT)
        if not state.started:
            return replace(state, status=MPC_BAD_INPUT)
        state = refine_grip_offset(state, hand_p, collaborating, self.h,
                                   m.grip_offset_window, m.grip_offset_radius, hand_line, pinch)
        if collaborating is False:
            state = seed_yaw(state, ee_yaw, ee_p, hand_p)
            if finite(ee_p):
                # Before the fold nothing is planned or integrated: the command rests on the
                # measured grasp point, so the fold's first tick starts there at rest (the
                # reference may be centimetres away: the grasp raised the corner).
                return with_outputs(state, MPC_NO_PLAN if state.plan is None else MPC_OK,
                                    p=np.array(ee_p, dtype=float), v=np.zeros(3),
                                    yaw_rate=0.0, admittance=None, warm=None)
        if state.plan is None:
            return braking_step(state, self.h, m.max_acceleration, MPC_NO_PLAN)
        if not finite(hand_p, hand_v):
            return braking_step(state, self.h, m.max_acceleration, MPC_BAD_INPUT)
        if finite(ee_p) and vec.norm(state.p - ee_p) > m.resync_distance:
            state = replace(state, p=np.array(ee_p, dtype=float), v=np.zeros(3),
                            warm=None)
        geom = state.plan
        adm = self.admittance.step(state.admittance or AdmittanceState(),
                                   force if force is not None else np.zeros(3), geom.fold_axis)
        offset = grip_offset(state, hand_line) if m.rotate_grip_offset else state.hand_to_corner
        corner_now = np.asarray(hand_p) - offset
        lead = m.latency_compensation + (hand_age if m.frame_age_compensation else 0.0)
        # corner: predict_hand's extrapolation; ref = corner + edge (+ admittance in-plane)
        corner, ref, ref_vel = self._corner, self._ref, self._ref_vel
        follower_kernels.reference_into(
            as_f64(corner_now), as_f64(hand_v), self.times, float(lead),
            float(m.max_extrapolation), as_f64(state.edge), as_f64(adm.offset),
            as_f64(adm.velocity), corner, ref, ref_vel)
        # The edge normals are linearised about the one-step-shifted last plan (as always);
        # osqp is warm-started from the unshifted one when the tick is short (see __init__).
        shifted = self.mpc.shift(state.warm) if state.warm is not None else None
        warm = shifted if self.shift_warm_start else state.warm
        if solver_fault:
            v_plan, status = None, MPC_SOLVER_FAILED
        else:
            v_plan, _, status = self.mpc.solve(state.p, state.v, ref, ref_vel, corner,
                                               geom.held_edge_length + m.edge_margin, warm,
                                               linearize_at=shifted)
        if status == MPC_SOLVER_FAILED:
            held = braking_step(state, self.h, m.max_acceleration, MPC_SOLVER_FAILED)
            return replace(held, admittance=adm, warm=None)
        frac = min(1.0, self.h / self.mpc.h)
        a_h = m.max_acceleration * self.h  # exact per-tick bound despite solver tolerance
        # per axis, in float math (the values of the 3-vector expressions):
        # v⁺ = v + clip((v_plan[0] − v)·frac, ±a h), p⁺ = p + h/2 (v + v⁺)
        half_h, v_l, v_new_l, p_new_l = 0.5 * self.h, state.v.tolist(), [], []
        for vp, v, p in zip(v_plan[0].tolist(), v_l, state.p.tolist(), strict=True):
            vn = v + fmin(fmax((vp - v) * frac, -a_h), a_h)
            v_new_l.append(vn)
            p_new_l.append(p + half_h * (v + vn))
        v_new, p_new = np.array(v_new_l), np.array(p_new_l)
        c = corner_now.tolist()
        yaw_ref = state.yaw0 + wrap_angle(np.arctan2(p_new_l[1] - c[1], p_new_l[0] - c[0])
                                          - state.edge_angle0)
        yaw, yaw_rate = yaw_track_step(state.yaw, state.yaw_rate, yaw_ref, self.h,
                                       m.max_yaw_rate, m.max_yaw_acceleration)
        return with_outputs(state, MPC_OK if status == MPC_OK else MPC_INACCURATE, p=p_new,
                            v=v_new, yaw=yaw, yaw_rate=yaw_rate, admittance=adm,
                            warm=self.mpc.last_solution())


#: The Collaborate control mode's code.
_COLLABORATE = int(ControlMode.COLLABORATE)


class FollowerSystem(LeafSystem):
    """The Drake shell shared by every follower core (ports in the module docstring).

    Args:
        core: object with ``step(state, hand_p, hand_v, plan, ee_p, force, ee_yaw) -> state``.
        period: update period [s].
    """

    def __init__(self, core, period: float) -> None:
        super().__init__()
        self.core = core
        self.period = float(period)
        self._hand_p = self.DeclareVectorInputPort("hand_position_W", 3)
        self._hand_v = self.DeclareVectorInputPort("hand_velocity_W", 3)
        self._plan = self.DeclareAbstractInputPort("fold_plan", AbstractValue.Make(object()))
        self._ee_p = self.DeclareVectorInputPort("ee_position_W", 3)
        self._force = self.DeclareVectorInputPort("force_W", 3)
        self._ee_yaw = self.DeclareVectorInputPort("ee_yaw_W", 1)
        self._hand_line = self.DeclareVectorInputPort("hand_line_W", 3)
        self._hand_time = self.DeclareVectorInputPort("hand_time", 1)
        self._mode = self.DeclareVectorInputPort("control_mode", 1)
        self._state = self.DeclareAbstractState(AbstractValue.Make(FollowerState()))
        self._solver_faults: tuple = ()
        self._is_mpc = isinstance(core, MpcFollowerCore)
        #: The core takes ``collaborating`` (the task's control mode is Collaborate).
        self._reads_mode = self._is_mpc or getattr(core, "reads_control_mode", False)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._update)
        deps = {self.abstract_state_ticket(self._state)}
        self.DeclareVectorOutputPort("ee_target_W", 7, self._calc_target, deps)
        self.DeclareVectorOutputPort("ee_velocity_W", 6, self._calc_twist, deps)
        self.DeclareVectorOutputPort("mpc_status", 1, self._calc_status, deps)

    def inject_solver_failures(self, windows) -> None:
        """Fault injection (before the Diagram is built): the QP fails in each ``[begin, end)``
        window [s]. Only the MPC follower has a QP."""
        if not isinstance(self.core, MpcFollowerCore):
            raise ValueError("solver_failure needs the mpc follower")
        self._solver_faults = tuple((float(b), float(e)) for b, e in windows)

    def _read(self, port, context, default=None):
        return eval_or(port, context, default)

    def _update(self, context, state) -> EventStatus:
        old = context.get_abstract_state(self._state).get_value()
        plan = eval_or(self._plan, context)
        if type(plan) is object:
            plan = None
        yaw = self._read(self._ee_yaw, context)
        args = (old, self._read(self._hand_p, context), self._read(self._hand_v, context), plan,
                self._read(self._ee_p, context), self._read(self._force, context),
                None if yaw is None else float(yaw[0]))
        t = context.get_time()
        kw = {}
        if self._reads_mode:
            mode = self._read(self._mode, context)
            if mode is not None and math.isfinite(mode[0]):
                kw["collaborating"] = int(round(float(mode[0]))) == _COLLABORATE
        if self._is_mpc:
            kw["hand_line"] = self._read(self._hand_line, context)
            kw["hand_age"] = estimate_age(t, self._read(self._hand_time, context),
                                          self.core.preset.mpc.max_extrapolation)
            if self._solver_faults and any(b <= t < e for b, e in self._solver_faults):
                kw["solver_fault"] = True
        new = self.core.step(*args, **kw)
        state.get_mutable_abstract_state(self._state).set_value(new)
        return EventStatus.Succeeded()

    def follower_state(self, context) -> FollowerState:
        """The current :class:`~.mpc_core.FollowerState` in this system's context."""
        return context.get_abstract_state(self._state).get_value()

    def _calc_target(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.follower_state(context).target)

    def _calc_twist(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.follower_state(context).twist)

    def _calc_status(self, context, output: BasicVector) -> None:
        output.SetFromVector([float(self.follower_state(context).status)])


def estimate_age(t: float, hand_time, cap: float) -> float:
    """Age [s] of a hand estimate stamped ``hand_time`` (1-vector or None) at time ``t``, in
    ``[0, cap]``; 0 when unknown (no input, NaN, or a stamp from the future)."""
    if hand_time is None:
        return 0.0
    stamp = float(hand_time[0])
    if not math.isfinite(stamp) or stamp > t:
        return 0.0
    return min(t - stamp, cap)


class CollaborativeMpc(FollowerSystem):
    """The collaborative MPC follower at the controller rate.

    Args:
        preset: :class:`~drake_fold.control.presets.ControllerPreset`.
        period: tick [s]; default the preset's ``period``.
        table_top_height: table top above the base [m] (the scenario's ``cell``).
    """

    def __init__(self, preset, period: float | None = None,
                 table_top_height: float = 0.20) -> None:
        period = preset.period if period is None else period
        super().__init__(MpcFollowerCore(preset, period, table_top_height), period)


class AdmittanceFollower(FollowerSystem):
    """Admittance-only follower (no vision in the loop), same ports as CollaborativeMpc."""

    def __init__(self, preset, period: float | None = None,
                 table_top_height: float = 0.20) -> None:
        period = preset.period if period is None else period
        super().__init__(AdmittanceFollowerCore(preset, period, table_top_height), period)


__all__ = ["MPC_OK", "MPC_INACCURATE", "MPC_NO_PLAN", "MPC_BAD_INPUT", "MPC_SOLVER_FAILED",
           "MpcFollowerCore", "FollowerSystem", "CollaborativeMpc", "AdmittanceFollower"]
