"""``TaskManager``: the two-fold task as a Drake LeafSystem (thin shell over ``task_core``).

The phase machine lives in :func:`drake_fold.decision.task_core.task_step`; this system keeps
its :class:`~drake_fold.decision.task_state.TaskState` in abstract state and advances it from a
periodic unrestricted-update event every ``period`` seconds. Nothing is stored on ``self``.

Inputs (vectors, world frame W, SI):
    ``cloth_corners_W`` (12: [BR, BL, TL, TR] × xyz, re-labelled internally with X_WC),
    ``hand_tip_W`` (3), ``hand_line_W`` (3, wrist → hand), ``hand_state`` (1, HandState code),
    ``tracking_lost`` (1, > 0.5 = lost), ``ee_position_W`` (3, gripper grasp point),
    ``force_W`` (3, compensated F/T force), ``contact_force_step`` (1) [N],
    ``gripper_state`` (5) [rad], ``safety_status`` (1: 0 ok, 1 hold, 2 abort), ``ee_yaw_W`` (1,
    gripper yaw [rad]), ``gripper_contact`` (3, finger contact flags).
    ``contact_force_step``, ``gripper_state``, ``safety_status``, ``ee_yaw_W`` and
    ``gripper_contact`` may stay unconnected (read as 0, zeros, OK, unknown and not reported);
    the others must be connected.

Outputs:
    ``phase`` (1, :class:`Phase` code), ``fold_index`` (1, 0 or 1), ``fold_plan`` (abstract:
    :class:`FoldPlan` or None), ``ee_target_W`` (7: xyz [m] + quaternion wxyz; grasp frame z
    along −W z, yaw from the grasp; NaN until the first tick with a finite ee position),
    ``gripper_command`` (5: f1 f2 f3 preshape1 preshape2 [rad]), ``control_mode`` (1,
    :class:`ControlMode` code: 0 hold, 1 pose target, 2 collaborate, 3 done), ``events``
    (abstract: list of :class:`TaskEvent` (t, phase_from, phase_to, reason)).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from drake_fold.config.task import TaskConfig
from drake_fold.control.grasp_core import down_quaternion_wxyz
from drake_fold.decision.corners import as_pose_matrix
from drake_fold.decision.phases import TaskInputs
from drake_fold.decision.task_core import task_step
from drake_fold.decision.task_state import TaskState
from drake_fold.port_read import eval_or

#: Vector inputs: name → size.
TASK_INPUTS: dict[str, int] = {
    "cloth_corners_W": 12, "hand_tip_W": 3, "hand_line_W": 3, "hand_state": 1,
    "tracking_lost": 1, "ee_position_W": 3, "force_W": 3, "contact_force_step": 1,
    "gripper_state": 5, "safety_status": 1, "ee_yaw_W": 1, "gripper_contact": 3,
}
#: Inputs that read as a default when left unconnected.
OPTIONAL_INPUTS: dict[str, np.ndarray] = {
    "contact_force_step": np.zeros(1), "gripper_state": np.zeros(5), "safety_status": np.zeros(1),
    "ee_yaw_W": np.full(1, np.nan), "gripper_contact": np.full(3, np.nan),
}

#: The 1-element outputs: ``_out``'s name → TaskState field.
_SCALAR_OUTPUTS = {"phase": "phase", "fold": "fold_index", "mode": "mode"}


class TaskManager(LeafSystem):
    """Phase machine of the collaborative two-fold task.

    Args:
        period: update period [s] (e.g. the controller tick or the Kinect's 1/30 s).
        X_WC: Kinect pose in W (4×4 array or RigidTransform), used to label corners.
        config: thresholds and timeouts (default :class:`TaskConfig`).
        initial_ee_position_W: optional hold position [m] output before the first tick.
        initial_ee_yaw: yaw [rad] of the held gripper before the first grasp (default 0: the
            grasp x axis along W x); pass the robot's start yaw so that holding never turns it.
        reach: a :class:`~drake_fold.control.reach.ReachModel` that checks each fold plan at
            Decide (a constant model, like ``config``); None: plans are not checked.
    """

    def __init__(self, period: float, X_WC: object, config: TaskConfig | None = None,
                 initial_ee_position_W: np.ndarray | None = None,
                 initial_ee_yaw: float | None = None, reach=None) -> None:
        super().__init__()
        if not period > 0.0:
            raise ValueError(f"period must be > 0, got {period}")
        self._period = float(period)
        self._X_WC = as_pose_matrix(X_WC)
        self._cfg = config or TaskConfig()
        self._reach = reach
        init = TaskState()
        if initial_ee_position_W is not None:
            p = np.asarray(initial_ee_position_W, dtype=float).reshape(3)
            init = TaskState(target_W=tuple(float(x) for x in p))
        if initial_ee_yaw is not None:
            init = dataclasses.replace(
                init, quat_wxyz=tuple(float(v) for v in down_quaternion_wxyz(initial_ee_yaw)))
        self._inputs = {name: self.DeclareVectorInputPort(name, n)
                        for name, n in TASK_INPUTS.items()}
        #: (port, value when unconnected or None if it must be connected), TASK_INPUTS order.
        self._reads = tuple((port, OPTIONAL_INPUTS.get(name))
                            for name, port in self._inputs.items())
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(init))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        # Every output is a function of the TaskState alone: recomputed when the state changes
        # (at the task rate), not whenever an input does (every controller tick).
        deps = {self.abstract_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort("phase", 1, lambda c, o: self._out(c, o, "phase"), deps)
        self.DeclareVectorOutputPort("fold_index", 1, lambda c, o: self._out(c, o, "fold"), deps)
        self.DeclareAbstractOutputPort("fold_plan", lambda: AbstractValue.Make(None),
                                       self._calc_plan, deps)
        self.DeclareVectorOutputPort("ee_target_W", 7, lambda c, o: self._out(c, o, "target"),
                                     deps)
        self.DeclareVectorOutputPort("gripper_command", 5,
                                     lambda c, o: self._out(c, o, "gripper"), deps)
        self.DeclareVectorOutputPort("control_mode", 1, lambda c, o: self._out(c, o, "mode"),
                                     deps)
        self.DeclareAbstractOutputPort("events", lambda: AbstractValue.Make([]), self._calc_events,
                                       deps)

    @property
    def period(self) -> float:
        return self._period

    def task_state(self, context: Context) -> TaskState:
        """The current :class:`TaskState` (for logging and tests)."""
        return context.get_abstract_state(self._state_index).get_value()

    def _read(self, context: Context, name: str) -> np.ndarray:
        port = self._inputs[name]
        if name in OPTIONAL_INPUTS and not port.HasValue(context):
            return OPTIONAL_INPUTS[name]
        return port.Eval(context)

    def _update(self, context: Context, state: State) -> EventStatus:
        # The ports in TASK_INPUTS order, which is from_vectors' argument order.
        r = [port.Eval(context) if default is None else eval_or(port, context, default)
             for port, default in self._reads]
        u = TaskInputs.from_vectors(context.get_time(), *r)
        new = task_step(self.task_state(context), u, self._period, self._cfg, self._X_WC,
                        self._reach)
        state.get_mutable_abstract_state(self._state_index).set_value(new)
        return EventStatus.Succeeded()

    def _out(self, context: Context, output: BasicVector, what: str) -> None:
        s = self.task_state(context)
        if what == "target":
            value = s.ee_target
        elif what == "gripper":
            value = s.gripper
        else:
            value = [getattr(s, _SCALAR_OUTPUTS[what])]
        output.SetFromVector(np.asarray(value, dtype=float))

    def _calc_plan(self, context: Context, output: AbstractValue) -> None:
        output.set_value(self.task_state(context).plan)

    def _calc_events(self, context: Context, output: AbstractValue) -> None:
        output.set_value(list(self.task_state(context).events))
