"""Fault injectors as Drake LeafSystems: thin shells over :mod:`drake_fold.faults.core`.

Every injector has an input ``t0`` (1: the trigger time [s], NaN before it fired) and an output
``active`` (1: 1.0 while its window is open) for the logs. State lives in the Context.

- :class:`FaultTrigger`: ``t0`` from the sim station's ground truth (``grasp_held``,
  ``grasp_point_W``): the first time the robot's grasp holds the cloth lifted.
- :class:`BodyFrameTransform`: spike, hand-state flip storm, walking bystander (per frame, no
  delay): ``body_frames`` in → ``body_frames`` out.
- :class:`BodyFrameDelivery`: dropout and reordering (frames are delivered at ``period``).
- :class:`VectorFault`: NaN/inf joints, F/T spike, F/T bias drift, freeze (stale F/T, lost
  robot link) on a vector signal.
- :class:`CommandLinkFault`: the arm command of a lost robot link: held in the window, then
  step-limited by the driver's limits as the link comes back (what the KUKA driver does).
- :class:`GripperSlip`: inside the sim station, the robot's grasp lets go of the cloth.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_fold.config.faults import FaultConfig
from drake_fold.drivers.safety import MotionLimits, limit_step
from drake_fold.faults import core
from drake_fold.kinect_bodies import BodyFrame, empty_body_frame
from drake_fold.sim.operator.body import rest_pinch_point, synthesize_body
from drake_fold.sim.operator.core import robot_holding

#: Update period of the frame-delivery injector [s] (frames come at 30 Hz).
DELIVERY_PERIOD = 1.0 / 240.0
#: Update period of the trigger [s].
TRIGGER_PERIOD = 0.01


def trigger_time(t0: float, t: float, holding: bool) -> float:
    """The trigger time [s] after one update: ``t`` the first time ``holding`` is seen."""
    if math.isfinite(t0) or not holding:
        return t0
    return float(t)


class FaultTrigger(LeafSystem):
    """``t0`` (1 [s]): the update at which the robot holds its corner lifted in fold ``fold``
    (its ``fold``-th lift, :func:`drake_fold.faults.core.nth_lift_update`; NaN before).

    Args:
        num_grasps: size of ``grasp_held`` (the cloth's grasps; 0 is the robot's).
        table_height: table top height [m].
        fold: which lift (1 = the first fold's).
    """

    def __init__(self, num_grasps: int, table_height: float, fold: int = 1) -> None:
        super().__init__()
        self._table = float(table_height)
        self._fold = int(fold)
        self._held = self.DeclareVectorInputPort("grasp_held", num_grasps)
        self._point = self.DeclareVectorInputPort("grasp_point_W", 3)
        # [t0, lifts counted, holding since, released since]
        self._t0 = self.DeclareDiscreteState(np.array([math.nan, 0.0, math.nan, math.nan]))
        self.DeclarePeriodicDiscreteUpdateEvent(TRIGGER_PERIOD, 0.0, self._update)
        self.DeclareVectorOutputPort("t0", BasicVector(1), self._calc, {self.xd_ticket()})

    def _update(self, context, discrete_state) -> EventStatus:
        x = context.get_discrete_state(self._t0).get_value()
        holding = robot_holding(self._held.Eval(context), self._point.Eval(context), self._table)
        new = core.nth_lift_update(float(x[0]), float(x[1]), float(x[2]), float(x[3]),
                                   context.get_time(), holding, self._fold)
        discrete_state.get_mutable_vector(self._t0).SetFromVector(np.array(new))
        return EventStatus.Succeeded()

    def _calc(self, context, output) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._t0).get_value()[0])


def add_lift_trigger(builder, name: str, grasp_held_port, grasp_point_port,
                     table_height: float, fold: int = 1) -> FaultTrigger:
    """Add a :class:`FaultTrigger` named ``name`` for fold ``fold``'s lift, wired to the sim
    station's ``grasp_held`` and grasp-point ports (``table_height`` [m])."""
    trigger = builder.AddNamedSystem(name, FaultTrigger(grasp_held_port.size(), table_height,
                                                        fold))
    builder.Connect(grasp_held_port, trigger.GetInputPort("grasp_held"))
    builder.Connect(grasp_point_port, trigger.GetInputPort("grasp_point_W"))
    return trigger


class _Windowed(LeafSystem):
    """Base: a ``t0`` input and an ``active`` output for one FaultConfig."""

    def __init__(self, fault: FaultConfig) -> None:
        super().__init__()
        self.fault = fault
        self._t0 = self.DeclareVectorInputPort("t0", 1)
        self.DeclareVectorOutputPort("active", BasicVector(1), self._calc_active)

    def _window(self, context) -> tuple[float, float]:
        return core.window(float(self._t0.Eval(context)[0]), self.fault.start, self.fault.duration)

    def _active(self, context) -> bool:
        begin, end = self._window(context)
        return bool(math.isfinite(begin) and begin <= context.get_time() < end)

    def _calc_active(self, context, output) -> None:
        output.SetAtIndex(0, 1.0 if self._active(context) else 0.0)


class BodyFrameTransform(_Windowed):
    """Spike / hand drop / flip storm / walking bystander on ``body_frames`` (abstract
    BodyFrame, C).

    Args:
        fault: a ``kinect_spike``, ``kinect_hand_drop``, ``hand_flip_storm`` or
            ``second_person`` fault.
        X_WC: 4×4 pose of the Kinect in W (for the bystander).
        operator_feet_W: the operator's feet [m] (the bystander stops 0.6 m to their side).
        height: bystander height [m].
    """

    KINDS = ("kinect_spike", "kinect_hand_drop", "hand_flip_storm", "second_person")

    def __init__(self, fault: FaultConfig, X_WC: np.ndarray | None = None,
                 operator_feet_W=(1.35, 0.0, -0.70), height: float = 1.70) -> None:
        if fault.kind not in self.KINDS:
            raise ValueError(f"BodyFrameTransform does not inject {fault.kind}")
        super().__init__(fault)
        X = np.eye(4) if X_WC is None else np.asarray(X_WC, float)
        self._R_CW, self._p_WC = X[:3, :3].T, X[:3, 3].copy()
        feet = np.asarray(operator_feet_W, float)
        self._goal_W = feet + np.array([0.0, 0.6, 0.0])
        self._from_W = feet + np.array([0.0, 2.5, 0.0])
        self._height = float(height)
        self._in = self.DeclareAbstractInputPort("body_frames",
                                                 AbstractValue.Make(empty_body_frame()))
        self.DeclareAbstractOutputPort("body_frames", lambda: AbstractValue.Make(
            empty_body_frame()), self._calc)

    def walker_C(self, t: float, begin: float) -> np.ndarray:
        """The bystander's 25 joints in C at time ``t`` [m]."""
        feet = core.walker_feet_W(t, begin, self.fault.magnitude, self._from_W, self._goal_W)
        forward = np.array([-1.0, 0.0, 0.0])
        g = rest_pinch_point(feet, self._height, forward)
        P_W = synthesize_body(g, forward, feet, self._height, forward)
        return (P_W - self._p_WC) @ self._R_CW.T

    def _calc(self, context, output) -> None:
        frame: BodyFrame = self._in.Eval(context)
        f = self.fault
        begin, end = self._window(context)
        ts = float(frame.timestamp)
        if not (math.isfinite(begin) and begin <= ts < end and frame.bodies is not None):
            output.set_value(frame)
            return
        if f.kind == "kinect_spike":
            frame = core.spike_frame(frame, f.magnitude, f.rate, f.seed)
        elif f.kind == "kinect_hand_drop":
            frame = core.drop_hand_frame(frame, f.rate, f.seed)
        elif f.kind == "hand_flip_storm":
            frame = core.flip_frame(frame, f.rate, f.seed)
        else:
            frame = core.add_walker(frame, self.walker_C(ts, begin))
        output.set_value(frame)


class BodyFrameDelivery(_Windowed):
    """Dropout / reordering of ``body_frames``: frames are delivered at ``period`` [s].

    Outside the window every new frame reaches the output within ``period``.
    """

    KINDS = ("kinect_dropout", "kinect_reorder")

    def __init__(self, fault: FaultConfig, period: float = DELIVERY_PERIOD) -> None:
        if fault.kind not in self.KINDS:
            raise ValueError(f"BodyFrameDelivery does not inject {fault.kind}")
        super().__init__(fault)
        self._in = self.DeclareAbstractInputPort("body_frames",
                                                 AbstractValue.Make(empty_body_frame()))
        self._state = self.DeclareAbstractState(AbstractValue.Make(core.DeliveryState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareAbstractOutputPort(
            "body_frames", lambda: AbstractValue.Make(empty_body_frame()), self._calc,
            {self.abstract_state_ticket(self._state)})

    def _update(self, context, state) -> EventStatus:
        s = context.get_abstract_state(self._state).get_value()
        frame = self._in.Eval(context)
        u = float(core.frame_rng(self.fault.seed, frame.timestamp).random())
        new = core.delivery_update(s, frame, self.fault.kind, self._active(context), u,
                                   self.fault.rate)
        state.get_mutable_abstract_state(self._state).set_value(new)
        return EventStatus.Succeeded()

    def _calc(self, context, output) -> None:
        out = context.get_abstract_state(self._state).get_value().out
        output.set_value(out if out is not None else empty_body_frame())


class VectorFault(_Windowed):
    """A fault on a vector signal ``value`` (n) → ``value`` (n).

    Kinds: ``joint_nan`` (NaN, then ±inf), ``ft_spike`` (+magnitude on ``axis``), ``ft_level``
    (``axis`` reads magnitude), ``ft_bias_drift``
    (bias growing at magnitude N/s on x), and the freezes ``ft_stale`` / ``robot_link_lost``
    (the value sampled every ``period`` before the window stays on the output).
    """

    KINDS = ("joint_nan", "ft_spike", "ft_level", "ft_bias_drift", "ft_stale",
             "robot_link_lost")

    def __init__(self, fault: FaultConfig, size: int, period: float = 0.002) -> None:
        if fault.kind not in self.KINDS:
            raise ValueError(f"VectorFault does not inject {fault.kind}")
        super().__init__(fault)
        self._n = int(size)
        self._in = self.DeclareVectorInputPort("value", self._n)
        self._freeze = fault.kind in ("ft_stale", "robot_link_lost")
        deps = {self.all_sources_ticket()}
        if self._freeze:
            self._held = self.DeclareDiscreteState(np.full(self._n, np.nan))
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._sample)
        self.DeclareVectorOutputPort("value", BasicVector(self._n), self._calc, deps)

    def _sample(self, context, discrete_state) -> EventStatus:
        if self._active(context):
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._held).SetFromVector(self._in.Eval(context))
        return EventStatus.Succeeded()

    def _calc(self, context, output) -> None:
        x = np.asarray(self._in.Eval(context), float)
        t = context.get_time()
        begin, end = self._window(context)
        active = bool(math.isfinite(begin) and begin <= t < end)
        kind = self.fault.kind
        if kind == "joint_nan":
            y = core.corrupt_joints(x, t, begin, end, self.fault.magnitude == 1.0)
        elif kind == "ft_spike":
            y = core.ft_spike(x, active, self.fault.magnitude, self.fault.axis)
        elif kind == "ft_level":
            y = core.ft_level(x, active, self.fault.magnitude, self.fault.axis)
        elif kind == "ft_bias_drift":
            y = core.ft_drift(x, core.drift_bias(t, begin, end, self.fault.magnitude))
        else:
            held = context.get_discrete_state(self._held).get_value()
            y = held.copy() if active and np.all(np.isfinite(held)) else x
        output.SetFromVector(y)


class ArmStatusStale(_Windowed):
    """``lwr.status_stale`` (1) of a lost robot link: 1 while the status frozen at the
    window's start is older than ``expiry`` [s] (as the hardware station flags it), else 0."""

    def __init__(self, fault: FaultConfig, expiry: float) -> None:
        super().__init__(fault)
        self._expiry = float(expiry)
        self.DeclareVectorOutputPort("value", BasicVector(1), self._calc_stale)

    def _calc_stale(self, context, output) -> None:
        begin, end = self._window(context)
        t = context.get_time()
        stale = math.isfinite(begin) and begin + self._expiry < t < end
        output.SetAtIndex(0, 1.0 if stale else 0.0)


class CommandLinkFault(_Windowed):
    """``value`` (7 [rad], the controller's arm command) → ``value`` (7, what the arm receives)
    for a ``robot_link_lost`` fault.

    Before the window the command passes unchanged; in the window the arm keeps the last command
    it received (the driver's command expiry → hold); afterwards every new command is limited to
    one driver step from the last one (:func:`drake_fold.drivers.safety.limit_step`).

    Args:
        fault: a ``robot_link_lost`` fault.
        period: update period [s] (the plant step).
        limits: the driver's limits (default :meth:`MotionLimits.lwr`).
    """

    def __init__(self, fault: FaultConfig, period: float, limits: MotionLimits | None = None,
                 ) -> None:
        if fault.kind != "robot_link_lost":
            raise ValueError(f"CommandLinkFault does not inject {fault.kind}")
        super().__init__(fault)
        self._dt = float(period)
        self._limits = limits or MotionLimits.lwr()
        self._in = self.DeclareVectorInputPort("value", 7)
        # [last target (7), 1 once the link was lost]
        self._x = self.DeclareDiscreteState(np.r_[np.full(7, np.nan), 0.0])
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareVectorOutputPort("value", BasicVector(7), self._calc, {self.all_sources_ticket()})

    def _next(self, context) -> np.ndarray:
        x = context.get_discrete_state(self._x).get_value()
        cmd = np.asarray(self._in.Eval(context), float)
        last, lost = x[:7], x[7] > 0.5
        if not np.all(np.isfinite(last)):
            return cmd
        if self._active(context):
            return last.copy()
        if lost:
            return limit_step(last, cmd, self._dt, self._limits)
        return cmd

    def _update(self, context, discrete_state) -> EventStatus:
        lost = 1.0 if (self._active(context) or
                       context.get_discrete_state(self._x).get_value()[7] > 0.5) else 0.0
        discrete_state.get_mutable_vector(self._x).SetFromVector(np.r_[self._next(context), lost])
        return EventStatus.Succeeded()

    def _calc(self, context, output) -> None:
        output.SetFromVector(self._next(context))


class GripperSlip(_Windowed):
    """``closed`` (1: the gripper's closed flag) → ``closed`` (1: what the cloth's grasp sees).

    At the first update in the window the grasp lets go (the flag reads 0) and it stays so until
    the controller opens the gripper (:func:`drake_fold.faults.core.slip_latch`). State: [latched,
    fired] in discrete state.
    """

    def __init__(self, fault: FaultConfig) -> None:
        if fault.kind != "gripper_slip":
            raise ValueError(f"GripperSlip does not inject {fault.kind}")
        super().__init__(fault)
        self._in = self.DeclareVectorInputPort("closed", 1)
        self._x = self.DeclareDiscreteState(np.zeros(2))
        self.DeclarePeriodicDiscreteUpdateEvent(TRIGGER_PERIOD, 0.0, self._update)
        self.DeclareVectorOutputPort("closed", BasicVector(1), self._calc,
                                     {self.xd_ticket(), self._in.ticket()})

    def _update(self, context, discrete_state) -> EventStatus:
        latched, fired = (bool(v > 0.5) for v in context.get_discrete_state(self._x).get_value())
        begin, end = self._window(context)
        latched, fired = core.slip_latch(latched, fired, context.get_time(), begin, end,
                                         bool(self._in.Eval(context)[0] > 0.5))
        discrete_state.get_mutable_vector(self._x).SetFromVector([float(latched), float(fired)])
        return EventStatus.Succeeded()

    def _calc(self, context, output) -> None:
        latched = context.get_discrete_state(self._x).get_value()[0] > 0.5
        output.SetAtIndex(0, 0.0 if latched else float(self._in.Eval(context)[0]))


def add_gripper_slip(builder, faults: list, closed_port, grasp_held_port, grasp_point_port,
                     table_height: float):
    """Put a :class:`GripperSlip` per fault on the grasp's closed flag inside the sim station.

    Returns the port the cloth's grasp 0 should read instead of ``closed_port``.
    """
    trigger = None
    port = closed_port
    for i, f in enumerate(faults):
        if f.trigger == "time":
            t0 = builder.AddNamedSystem(f"fault.slip{i}.t0", _ZeroTime()).get_output_port()
        else:
            if trigger is None:
                trigger = add_lift_trigger(builder, "fault.slip_trigger", grasp_held_port,
                                           grasp_point_port, table_height)
            t0 = trigger.get_output_port()
        slip = builder.AddNamedSystem(f"fault.slip{i}", GripperSlip(f))
        builder.Connect(t0, slip.GetInputPort("t0"))
        builder.Connect(port, slip.GetInputPort("closed"))
        port = slip.GetOutputPort("closed")
    return port


class _ZeroTime(LeafSystem):
    """``t0`` = 0 (a ``trigger: time`` fault)."""

    def __init__(self) -> None:
        super().__init__()
        self.DeclareVectorOutputPort("t0", BasicVector(1), lambda c, o: o.SetAtIndex(0, 0.0))
