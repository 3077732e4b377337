"""``DifferentialIK``: a Drake LeafSystem shell over :class:`~.diff_ik_core.DiffIkCore`.

Ports:
    inputs  ``ee_target_W`` (7: grasp-point position [m] + quaternion wxyz, W; optional),
            ``ee_velocity_W`` (6: feed-forward grasp-point twist [ω; v] [rad/s, m/s]; optional),
            ``q_measured`` (7 [rad]).
    outputs ``q_command`` (7 [rad], the integrated command; NaN before the first tick), ``diff_ik_status`` (1: 0 ok,
            1 inaccurate, 2 solver failed → braking, 3 bad input → braking, −1 not started).

State (discrete, one group of 16): ``[started, q_command (7), v_command (7), status]``. On the
first tick (or at Simulator initialisation) ``q_command`` is set from ``q_measured``. The osqp
workspace in the core is scratch memory: every solve is warm-started from the Context's
``v_command``, so results depend only on the Context (to solver tolerance).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_fold.control.diff_ik_core import STATUS_BAD_INPUT, DiffIkCore
from drake_fold.kinematics import LWR4, ArmSpec
from drake_fold.numerics import vec
from drake_fold.port_read import eval_or

# State: [started, q_cmd (7), v_cmd (7), status, q_cmd of the previous tick (7)].
_N_STATE = 23


def largest_difference(a: list[float], b: list[float]) -> float:
    """``max(|a − b|)`` of two equally long float lists, NaN when any difference is NaN
    (as ``np.abs(a − b).max()``, without array temporaries)."""
    d = [abs(x - y) for x, y in zip(a, b, strict=True)]
    return math.nan if math.isnan(sum(d)) else max(d)
#: The sent command differs from ours (the safety supervisor changed it) beyond this [rad].
_REBASE_TOLERANCE = 1e-7


class DifferentialIK(LeafSystem):
    """QP differential IK that integrates to the joint command.

    Args:
        preset: a :class:`~drake_fold.control.presets.ControllerPreset` (uses ``.diff_ik``) or a
            :class:`~drake_fold.control.presets.DiffIkPreset`.
        period: tick [s]; default the preset's ``period``.
        arm: the arm (:class:`~drake_fold.kinematics.ArmSpec`; default the LWR IV+).

    Optional input ``q_sent`` (7 [rad]): the joint command actually sent to the robot (the
    SafetySupervisor's ``lwr.position``). When it differs from this system's previous command
    — the supervisor is holding or braking — the integration restarts from it at rest, so the
    IK never runs ahead of the robot while it is held and resumes without a jump.
    """

    def __init__(self, preset, period: float | None = None, arm: ArmSpec = LWR4) -> None:
        super().__init__()
        ik_preset = getattr(preset, "diff_ik", preset)
        if period is None:
            period = preset.period
        self.period = float(period)
        self.core = DiffIkCore(ik_preset, self.period, arm)
        self._target = self.DeclareVectorInputPort("ee_target_W", 7)
        self._velocity = self.DeclareVectorInputPort("ee_velocity_W", 6)
        self._q_measured = self.DeclareVectorInputPort("q_measured", 7)
        self._q_sent = self.DeclareVectorInputPort("q_sent", 7)
        initial = np.zeros(_N_STATE)
        initial[15] = -1.0
        self._state = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclareVectorOutputPort("q_command", 7, self._calc_q, {self.xd_ticket()})
        self.DeclareVectorOutputPort("diff_ik_status", 1, self._calc_status, {self.xd_ticket()})

    def set_initial_q(self, context, q: np.ndarray) -> None:
        """Start the command at joints ``q`` [rad] (instead of the first measurement)."""
        x = np.zeros(_N_STATE)
        x[0] = 1.0
        x[1:8] = q
        context.get_mutable_discrete_state(self._state).SetFromVector(x)

    def _initialize(self, context, discrete_state) -> EventStatus:
        x = context.get_discrete_state(self._state).CopyToVector()
        if x[0] < 0.5 and self._q_measured.HasValue(context):
            q = self._q_measured.Eval(context)
            if vec.all_finite(q):
                x[:] = 0.0
                x[0], x[1:8], x[15] = 1.0, q, 0.0
                discrete_state.get_mutable_vector(self._state).SetFromVector(x)
                return EventStatus.Succeeded()
        return EventStatus.DidNothing()

    def _update(self, context, discrete_state) -> EventStatus:
        x = context.get_discrete_state(self._state).CopyToVector()
        if x[0] < 0.5:
            q = self._q_measured.Eval(context) if self._q_measured.HasValue(context) else None
            if q is None or not vec.all_finite(q):
                return EventStatus.DidNothing()  # nothing to integrate from yet
            x[:] = 0.0
            x[0], x[1:8] = 1.0, q
        q_sent = eval_or(self._q_sent, context)
        if q_sent is not None:
            q_sent = np.asarray(q_sent)
            # Depending on event ordering the supervisor has passed on this tick's or the
            # previous tick's command; anything else means it held or braked the robot.
            sent, xl = q_sent.tolist(), x.tolist()
            if vec.all_finite(q_sent) and min(
                    largest_difference(sent, xl[1:8]), largest_difference(sent, xl[16:23])
            ) > _REBASE_TOLERANCE:
                x[1:8], x[8:15] = q_sent, 0.0
        x[16:23] = x[1:8]
        target = eval_or(self._target, context)
        twist = eval_or(self._velocity, context)
        if twist is None:
            twist = np.zeros(6)
        try:
            q_next, v, status = self.core.step(x[1:8], x[8:15], target, twist)
        except (ValueError, np.linalg.LinAlgError):
            v = self.core.braking_velocity(x[1:8], x[8:15])
            q_next, status = x[1:8] + self.period * v, STATUS_BAD_INPUT
        x[1:8], x[8:15], x[15] = q_next, v, float(status)
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
        return EventStatus.Succeeded()

    def _calc_q(self, context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).get_value()
        # Before the first tick there is no command: NaN tells the SafetySupervisor to hold.
        output.SetFromVector(x[1:8] if x[0] >= 0.5 else np.full(7, np.nan))

    def _calc_status(self, context, output: BasicVector) -> None:
        output.SetFromVector([context.get_discrete_state(self._state).get_value()[15]])
