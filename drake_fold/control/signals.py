"""Small controller-side systems: end-effector pose, sensor clocks, target selection.

Each is a thin shell over a pure function in this module.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    Diagram,
    DiagramBuilder,
    EventStatus,
    InputPortIndex,
    LeafSystem,
    ValueProducer,
)
from pydrake.systems.primitives import ConstantVectorSource, PortSwitch

from drake_fold.control.diff_ik_core import grasp_kinematics_view
from drake_fold.kinect_bodies import empty_body_frame
from drake_fold.kinematics import LWR4, ArmSpec
from drake_fold.numerics import vec
from drake_fold.scenario import Scenario

#: ``control_mode`` codes of the TaskManager.
MODE_HOLD, MODE_POSE, MODE_COLLABORATE, MODE_DONE = 0, 1, 2, 3


def layout_corners_W(scenario: Scenario) -> np.ndarray:
    """The cloth's corners as laid out in the Scenario, in label order [BR, BL, TL, TR] (12,).

    This is the prior the original cell used (its RoboDK reset layout); labels follow the
    decision model's rule as seen from the Kinect.
    """
    from drake_fold.cell_geometry import kinect_pose
    from drake_fold.decision.corners import label_corners_world
    from drake_fold.scenario import cloth_corners_xy

    c = scenario.cell
    xy = cloth_corners_xy(scenario)
    z = c.table_top_height + 0.5 * scenario.fabric.thickness
    p = np.column_stack([xy, np.full(4, z)])
    order = label_corners_world(p, kinect_pose(scenario).GetAsMatrix4())
    return p[np.asarray(order)].ravel()


def ee_pose_from_q(q: np.ndarray, arm: ArmSpec = LWR4) -> tuple[np.ndarray, float]:
    """Grasp-point position [m] and yaw [rad] (of the grasp x axis about W z) for joints q
    of ``arm``."""
    R, p, _ = grasp_kinematics_view(np.asarray(q, dtype=float), arm)
    return p, float(np.arctan2(R.item(1, 0), R.item(0, 0)))


def ee_pose_vector(q: np.ndarray, arm: ArmSpec = LWR4) -> np.ndarray:
    """[grasp-point position (3) [m], yaw [rad]] for joints q of ``arm``; NaN when q is not
    finite."""
    if not vec.all_finite(q):
        return np.full(4, np.nan)
    p, yaw = ee_pose_from_q(q, arm)
    return np.array(p.tolist() + [yaw])


class EePose(LeafSystem):
    """``ee_position_W`` (3 [m]) and ``ee_yaw_W`` (1 [rad]) of the grasp point from ``q`` (7).

    The kinematics run once per new ``q`` (a cache entry both outputs read).

    Args:
        arm: the arm (default the LWR IV+).
    """

    def __init__(self, arm: ArmSpec = LWR4):
        super().__init__()
        self._arm = arm
        self._q = self.DeclareVectorInputPort("q", 7)
        self._pose = self.DeclareCacheEntry(
            "ee_pose", ValueProducer(allocate=lambda: AbstractValue.Make(np.full(4, np.nan)),
                                     calc=self._calc_pose),
            {self._q.ticket()})
        deps = {self._pose.ticket()}
        self.DeclareVectorOutputPort("ee_position_W", BasicVector(3), self._calc_p, deps)
        self.DeclareVectorOutputPort("ee_yaw_W", BasicVector(1), self._calc_yaw, deps)

    def _calc_pose(self, context, value) -> None:
        value.set_value(ee_pose_vector(np.asarray(self._q.Eval(context)), self._arm))

    def _calc_p(self, context, output) -> None:
        output.SetFromVector(self._pose.Eval(context)[:3])

    def _calc_yaw(self, context, output) -> None:
        output.SetAtIndex(0, self._pose.Eval(context)[3])


class FrameTimestamp(LeafSystem):
    """``timestamp`` (1 [s]) of the latest Kinect body frame (0 before the first frame, so
    staleness counts from the start of the run)."""

    def __init__(self):
        super().__init__()
        self._frames = self.DeclareAbstractInputPort("body_frames",
                                                     AbstractValue.Make(empty_body_frame()))
        # Recomputed only when a new frame arrives (not at every tick, as all_sources would).
        self.DeclareVectorOutputPort("timestamp", BasicVector(1), self._calc,
                                     {self._frames.ticket()})

    def _calc(self, context, output) -> None:
        f = self._frames.Eval(context)
        t = float(f.timestamp) if f is not None and np.isfinite(f.timestamp) else 0.0
        output.SetAtIndex(0, t)


def sample_changed(previous: np.ndarray, current: np.ndarray) -> bool:
    """True when a sampled sensor vector differs from the previous one (a new sample)."""
    cur = np.asarray(current, float)
    if not vec.all_finite(cur):
        return False
    # list comparison: element by element, as ``(cur != prev).any()`` (NaN ≠ anything)
    return cur.tolist() != np.asarray(previous, float).tolist()


class SampleClock(LeafSystem):
    """``timestamp`` (1 [s]): the last time a sampled vector input changed value.

    A live ATI stream always changes (its noise spans several counts on some axis every
    sample), so a reading frozen for longer than the staleness limit means a stale sensor.
    State: [last value (n), last change time] in discrete state, polled every ``period``.
    """

    def __init__(self, size: int, period: float):
        super().__init__()
        self._n = int(size)
        self._in = self.DeclareVectorInputPort("value", self._n)
        self._state = self.DeclareDiscreteState(np.concatenate([np.full(self._n, np.nan), [0.0]]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("timestamp", BasicVector(1), self._calc,
                                     {self.xd_ticket()})

    def _update(self, context, discrete_state) -> EventStatus:
        x = context.get_discrete_state(self._state).get_value()
        v = np.asarray(self._in.Eval(context))
        if sample_changed(x[: self._n], v):
            discrete_state.get_mutable_vector(self._state).SetFromVector(
                v.tolist() + [context.get_time()])
        return EventStatus.Succeeded()

    def _calc(self, context, output) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._state).get_value()[-1])


def select_target(mode: int, task_target: np.ndarray, follower_target: np.ndarray,
                  follower_velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The IK's pose target (7) and feed-forward twist (6) for a TaskManager control mode.

    Collaborate → the follower's target and twist; pose and hold → the task's target (frozen
    by the TaskManager in hold) with no feed-forward. A non-finite target stays non-finite,
    which makes the IK brake to a stop. (The rule :class:`TargetSelector` applies.)
    """
    if mode == MODE_COLLABORATE:
        return np.asarray(follower_target, float), np.asarray(follower_velocity, float)
    return np.asarray(task_target, float), np.zeros(6)


#: Input ports of the selector's switches, in declaration order: the task's target (with no
#: feed-forward) and the follower's target and twist. Port 0 of a PortSwitch is its selector.
TASK_SOURCE, FOLLOWER_SOURCE = InputPortIndex(1), InputPortIndex(2)


def selected_source(mode: float) -> InputPortIndex:
    """Which switch input the IK takes for a ``control_mode`` value (see :func:`select_target`):
    :data:`FOLLOWER_SOURCE` in Collaborate, else :data:`TASK_SOURCE` (also for NaN, ±inf)."""
    mode = float(mode)
    if math.isfinite(mode) and int(mode) == MODE_COLLABORATE:
        return FOLLOWER_SOURCE
    return TASK_SOURCE


class ControlModeSource(LeafSystem):
    """``source`` (abstract InputPortIndex): :func:`selected_source` of ``control_mode`` (1)."""

    def __init__(self):
        super().__init__()
        self._mode = self.DeclareVectorInputPort("control_mode", 1)
        self.DeclareAbstractOutputPort(
            "source", lambda: AbstractValue.Make(TASK_SOURCE),
            lambda context, out: out.set_value(selected_source(self._mode.Eval(context)[0])),
            {self._mode.ticket()})


class TargetSelector(Diagram):
    """Chooses the IK target by ``control_mode`` (the rule of :func:`select_target`).

    Inputs ``control_mode`` (1), ``task_target_W`` (7), ``follower_target_W`` (7),
    ``follower_velocity_W`` (6); outputs ``ee_target_W`` (7 [m, quaternion wxyz]) and
    ``ee_velocity_W`` (6 [rad/s, m/s]). Two of Drake's PortSwitch systems pass the chosen
    inputs through (in C++, evaluating only the chosen source); a small system turns the mode
    into the switches' port choice, once per new mode.
    """

    def __init__(self):
        super().__init__()
        b = DiagramBuilder()
        mode = b.AddNamedSystem("control_mode_source", ControlModeSource())
        target = b.AddNamedSystem("target_switch", PortSwitch(7))
        twist = b.AddNamedSystem("twist_switch", PortSwitch(6))
        no_twist = b.AddNamedSystem("no_feed_forward", ConstantVectorSource(np.zeros(6)))
        task_in, follower_in = (target.DeclareInputPort(n) for n in ("task", "follower"))
        hold_in, follower_twist_in = (twist.DeclareInputPort(n) for n in ("task", "follower"))
        for port in (task_in, hold_in, follower_in, follower_twist_in):
            expected = TASK_SOURCE if port.get_name() == "task" else FOLLOWER_SOURCE
            if port.get_index() != expected:
                raise RuntimeError(f"PortSwitch input {port.get_name()!r} is port "
                                   f"{int(port.get_index())}, not {int(expected)}")
        for switch in (target, twist):
            b.Connect(mode.get_output_port(), switch.get_port_selector_input_port())
        b.Connect(no_twist.get_output_port(), hold_in)
        b.ExportInput(mode.get_input_port(), "control_mode")
        b.ExportInput(task_in, "task_target_W")
        b.ExportInput(follower_in, "follower_target_W")
        b.ExportInput(follower_twist_in, "follower_velocity_W")
        b.ExportOutput(target.get_output_port(), "ee_target_W")
        b.ExportOutput(twist.get_output_port(), "ee_velocity_W")
        b.BuildInto(self)
