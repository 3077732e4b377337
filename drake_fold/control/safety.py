"""``SafetySupervisor``: the Drake shell over :class:`~.safety_core.SafetyCore`.

Ports (vectors SI; unconnected optional inputs skip their check):
    inputs  ``q_command`` (7 [rad]), ``q_measured`` (7 [rad]), ``v_estimated`` (7 [rad/s]),
            ``wrench_measured`` (6 [N, N·m], sensor frame), ``force_W`` (3 [N]),
            ``kinect_timestamp`` (1: time of the last body frame [s]), ``ft_timestamp`` (1 [s]),
            ``tracking_lost`` (1: > 0.5 = lost), ``task_phase`` (1: TaskManager phase code),
            ``arm_status_stale`` (1: > 0.5 = the arm status is stale or its link faulted).
    outputs ``lwr.position`` (7 [rad]: the command for the station), ``safety_status`` (1:
            0 ok, 1 hold, 2 abort), ``events`` (abstract: tuple of ``(t, cause, detail)``).

State: one abstract :class:`~.safety_core.SafetyState`, updated by a periodic unrestricted
event and initialised from ``q_measured`` at Simulator initialisation.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_fold import ports
from drake_fold.control.safety_core import SafetyCore, SafetyInputs, SafetyState
from drake_fold.kinematics import LWR4, ArmSpec
from drake_fold.port_read import eval_or

_VECTOR_INPUTS = {"q_command": 7, "q_measured": 7, "v_estimated": 7, "wrench_measured": 6,
                  "force_W": 3, "kinect_timestamp": 1, "ft_timestamp": 1, "tracking_lost": 1,
                  "task_phase": 1, "arm_status_stale": 1}


class SafetySupervisor(LeafSystem):
    """The only place where limits are enforced.

    Args:
        preset: :class:`~drake_fold.control.presets.ControllerPreset` (uses ``.safety``) or a
            :class:`~drake_fold.control.presets.SafetyPreset`.
        period: tick [s]; default the preset's ``period`` (required for a SafetyPreset).
        q_initial: joints [rad] to output before the first valid ``q_measured`` (default: the
            first measurement; until then the output is the clipped zero posture).
        arm_lag: the cell's declared command-to-motion delay beyond one tick [s]
            (:class:`~.safety_core.SafetyCore`).
        arm: the arm (:class:`~drake_fold.kinematics.ArmSpec`; default the LWR IV+).
    """

    def __init__(self, preset, period: float | None = None, q_initial=None,
                 arm_lag: float = 0.0, arm: ArmSpec = LWR4) -> None:
        super().__init__()
        safety = getattr(preset, "safety", preset)
        if period is None:
            period = preset.period
        self.period = float(period)
        self.core = SafetyCore(safety, self.period, arm_lag, arm)
        self._inputs = {name: self.DeclareVectorInputPort(name, n)
                        for name, n in _VECTOR_INPUTS.items()}
        #: (field name, port, read as a float) in SafetyInputs field order.
        self._ports = tuple((name, port, _VECTOR_INPUTS[name] == 1)
                            for name, port in self._inputs.items())
        initial = SafetyState() if q_initial is None else self.core.start(q_initial)
        self._state = self.DeclareAbstractState(AbstractValue.Make(initial))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        deps = {self.abstract_state_ticket(self._state)}
        self.DeclareVectorOutputPort(ports.LWR_POSITION, 7, self._calc_position, deps)
        self.DeclareVectorOutputPort("safety_status", 1, self._calc_status, deps)
        self.DeclareAbstractOutputPort("events", lambda: AbstractValue.Make(()),
                                       self._calc_events, deps)

    def _read(self, context) -> SafetyInputs:
        values = {}
        for name, port, scalar in self._ports:
            v = eval_or(port, context)  # a new float array (pydrake copies the value)
            values[name] = None if v is None else (float(v[0]) if scalar else v)
        # Every field given: the frozen dataclass's __init__ would only set them one by one.
        x = object.__new__(SafetyInputs)
        x.__dict__.update(values)
        return x

    def _initialize(self, context, state) -> EventStatus:
        current = context.get_abstract_state(self._state).get_value()
        port = self._inputs["q_measured"]
        if current.started or not port.HasValue(context):
            return EventStatus.DidNothing()
        q = port.Eval(context)
        if not np.all(np.isfinite(q)):
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._state).set_value(self.core.start(q))
        return EventStatus.Succeeded()

    def _update(self, context, state) -> EventStatus:
        old = context.get_abstract_state(self._state).get_value()
        new = self.core.step(old, context.get_time(), self._read(context))
        state.get_mutable_abstract_state(self._state).set_value(new)
        return EventStatus.Succeeded()

    def safety_state(self, context) -> SafetyState:
        """The current :class:`~.safety_core.SafetyState`."""
        return context.get_abstract_state(self._state).get_value()

    def _calc_position(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.safety_state(context).q_out)

    def _calc_status(self, context, output: BasicVector) -> None:
        output.SetFromVector([float(self.safety_state(context).status)])

    def _calc_events(self, context, output) -> None:
        output.set_value(self.safety_state(context).events)
