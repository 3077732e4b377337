"""``GraspSequencer``: the corner grasp as a stand-alone LeafSystem (shell over ``grasp_core``).

The :class:`~drake_fold.decision.task_manager.TaskManager` runs the same core inside its own
state machine (with the approach, the retry and the abort); use this system when a diagram
needs only the grasp, e.g. to test the gripper model or to tune the contact threshold.

Inputs (W, SI): ``corner_W`` (3, the cloth corner), ``corner_inward_W`` (3, unit vector from
the corner into the cloth along its bisector), ``ee_position_W`` (3, grasp point),
``force_W`` (3, compensated F/T force) [N], ``contact_force_step`` (1) [N], ``start`` (1): a
rising edge above 0.5 begins an attempt at the pre-grasp point above the corner; going back to
≤ 0.5 returns to idle.

Outputs: ``ee_target_W`` (7: xyz + quaternion wxyz, grasp frame z down, the thumb towards the
corner; NaN position while idle), ``gripper_command`` (5) [rad], ``status`` (1: 0 idle,
1 running, 2 done, 3 failed), ``step`` (1: :class:`GraspStep`, −1 idle), ``failure``
(abstract str, empty unless failed). No retry here: the caller decides.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from drake_fold.config.task import GraspConfig
from drake_fold.control.grasp_core import (
    GRIPPER_OPEN,
    GraspState,
    GraspStep,
    down_quaternion_wxyz,
    grasp_begin,
    grasp_gripper_command,
    grasp_point_W,
    grasp_update,
    grasp_yaw,
)

STATUS_IDLE, STATUS_RUNNING, STATUS_DONE, STATUS_FAILED = 0, 1, 2, 3


@dataclasses.dataclass(frozen=True)
class SequencerState:
    """Abstract state: the running attempt (or None), its yaw [rad] and the last start input."""

    grasp: GraspState | None = None
    yaw: float = 0.0
    start_was_high: bool = False


class GraspSequencer(LeafSystem):
    """Corner grasp sequencer.

    Args:
        period: update period [s].
        config: grasp parameters (default :class:`GraspConfig`).
    """

    def __init__(self, period: float, config: GraspConfig | None = None) -> None:
        super().__init__()
        if not period > 0.0:
            raise ValueError(f"period must be > 0, got {period}")
        self._period = float(period)
        self._cfg = config or GraspConfig()
        names = {"corner_W": 3, "corner_inward_W": 3, "ee_position_W": 3, "force_W": 3,
                 "contact_force_step": 1, "start": 1}
        self._in = {n: self.DeclareVectorInputPort(n, k) for n, k in names.items()}
        self._s = self.DeclareAbstractState(AbstractValue.Make(SequencerState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort("ee_target_W", 7, self._calc_target)
        self.DeclareVectorOutputPort("gripper_command", 5, self._calc_gripper)
        self.DeclareVectorOutputPort("status", 1, self._calc_status)
        self.DeclareVectorOutputPort("step", 1, self._calc_step)
        self.DeclareAbstractOutputPort("failure", lambda: AbstractValue.Make(""),
                                       self._calc_failure)

    def _state(self, context: Context) -> SequencerState:
        return context.get_abstract_state(self._s).get_value()

    def _update(self, context: Context, state: State) -> EventStatus:
        s = self._state(context)
        start = float(self._in["start"].Eval(context)[0]) > 0.5
        t = context.get_time()
        if not start:
            new = SequencerState(None, s.yaw, False)
        elif not s.start_was_high:
            corner = np.asarray(self._in["corner_W"].Eval(context), dtype=float)
            inward = np.asarray(self._in["corner_inward_W"].Eval(context), dtype=float)
            n = float(np.linalg.norm(inward[:2]))
            if not (np.all(np.isfinite(corner)) and math.isfinite(n) and n > 1e-6):
                g = dataclasses.replace(grasp_begin(t, np.zeros(3), self._cfg),
                                        step=int(GraspStep.FAILED),
                                        failure="corner or inward direction not usable")
                new = SequencerState(g, s.yaw, True)
            else:
                inward = np.array([inward[0] / n, inward[1] / n, 0.0])
                g = grasp_begin(t, grasp_point_W(corner, inward, self._cfg), self._cfg)
                new = SequencerState(g, grasp_yaw(inward), True)
        else:
            g = grasp_update(s.grasp, t, self._period, self._in["ee_position_W"].Eval(context),
                             self._in["force_W"].Eval(context),
                             float(self._in["contact_force_step"].Eval(context)[0]), self._cfg)
            new = SequencerState(g, s.yaw, True)
        state.get_mutable_abstract_state(self._s).set_value(new)
        return EventStatus.Succeeded()

    def _calc_target(self, context: Context, output: BasicVector) -> None:
        s = self._state(context)
        p = s.grasp.target_W if s.grasp is not None else (math.nan,) * 3
        output.SetFromVector(np.array([*p, *down_quaternion_wxyz(s.yaw)]))

    def _calc_gripper(self, context: Context, output: BasicVector) -> None:
        s = self._state(context)
        output.SetFromVector(GRIPPER_OPEN if s.grasp is None
                             else grasp_gripper_command(s.grasp, self._cfg))

    def _calc_status(self, context: Context, output: BasicVector) -> None:
        g = self._state(context).grasp
        code = (STATUS_IDLE if g is None else STATUS_DONE if g.step == GraspStep.DONE
                else STATUS_FAILED if g.step == GraspStep.FAILED else STATUS_RUNNING)
        output.SetFromVector([float(code)])

    def _calc_step(self, context: Context, output: BasicVector) -> None:
        g = self._state(context).grasp
        output.SetFromVector([-1.0 if g is None else float(g.step)])

    def _calc_failure(self, context: Context, output: AbstractValue) -> None:
        g = self._state(context).grasp
        output.set_value("" if g is None else g.failure)
