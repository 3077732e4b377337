"""Wiring of a Scenario's faults between the sim station and the controller.

:class:`FaultWiring` gives :func:`drake_fold.simulation.run_simulation` its ``interpose``
callback: for every fault in ``scenario.faults`` an injector is put on the station port it
corrupts, and the controller is connected to the injector instead (by the station's port
names). ``gripper_slip`` is injected inside the sim station (:mod:`drake_fold.station.sim_scene`) and
``solver_failure`` inside the follower; their windows are still recorded here.

A :class:`FaultRecorder` writes the trigger time of every fault into :attr:`FaultWiring.record`
(a publish event's side effect, like a logger), so the judge knows each window exactly.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, Multiplexer

from drake_fold import ports
from drake_fold.cell_geometry import kinect_pose
from drake_fold.config.faults import ARM_STATUS_EXPIRY, FaultConfig
from drake_fold.faults import core
from drake_fold.faults.systems import (
    TRIGGER_PERIOD,
    ArmStatusStale,
    BodyFrameDelivery,
    BodyFrameTransform,
    CommandLinkFault,
    VectorFault,
    add_lift_trigger,
)
from drake_fold.kinect_bodies import JointType, empty_body_frame
from drake_fold.scenario import Scenario

#: Station port each fault corrupts (None: injected elsewhere).
FAULT_PORTS: dict[str, tuple[str, ...]] = {
    "kinect_dropout": (ports.KINECT_BODY_FRAMES,),
    "kinect_spike": (ports.KINECT_BODY_FRAMES,),
    "kinect_hand_drop": (ports.KINECT_BODY_FRAMES,),
    "kinect_reorder": (ports.KINECT_BODY_FRAMES,),
    "second_person": (ports.KINECT_BODY_FRAMES,),
    "hand_flip_storm": (ports.KINECT_BODY_FRAMES,),
    "joint_nan": (ports.LWR_POSITION_MEASURED, ports.LWR_VELOCITY_ESTIMATED),
    "ft_spike": (ports.FT_WRENCH_MEASURED,),
    "ft_level": (ports.FT_WRENCH_MEASURED,),
    "ft_stale": (ports.FT_WRENCH_MEASURED,),
    "ft_bias_drift": (ports.FT_WRENCH_MEASURED,),
    "robot_link_lost": (ports.LWR_POSITION_MEASURED, ports.LWR_VELOCITY_ESTIMATED, ports.LWR_POSITION,
                        ports.LWR_STATUS_STALE),
    "gripper_slip": (),
    "solver_failure": (),
}
#: Sizes of the station's vector ports (the faults' vector injectors need them).
_VECTOR_SIZES = {**ports.STATION_INPUTS, **ports.STATION_OUTPUTS}


def trigger_name(fold: int) -> str:
    """The name of the ``grasped`` trigger of fold ``fold`` in a run's Diagram."""
    return "fault.trigger_grasped" + ("" if fold == 1 else f"_fold{fold}")


class FaultRecorder(LeafSystem):
    """Records ``(t, t0 vector)`` into ``sink`` each time a trigger time changes.

    Args:
        size: number of faults.
        sink: a list the publish event appends to.
    """

    def __init__(self, size: int, sink: list) -> None:
        super().__init__()
        self._sink = sink
        self._in = self.DeclareVectorInputPort("t0", size)
        self.DeclarePeriodicPublishEvent(TRIGGER_PERIOD, 0.0, self._publish)

    def _publish(self, context) -> EventStatus:
        t0 = np.asarray(self._in.Eval(context), float)
        last = self._sink[-1][1] if self._sink else None
        if last is None or not np.array_equal(np.isnan(last), np.isnan(t0)) or not np.allclose(
                np.nan_to_num(last), np.nan_to_num(t0)):
            self._sink.append((float(context.get_time()), t0.copy()))
        return EventStatus.Succeeded()


class SeenHandRecorder(LeafSystem):
    """Records every right hand the controller is given: ``(frame time [s], p_W [m])`` of each
    body's HandRight in each new body frame, appended to ``sink`` (a spike or a bystander's hand
    is then known to the judge by where it was).

    Args:
        X_WC: the Kinect's pose in W (4×4).
        sink: a list the publish event appends to.
    """

    def __init__(self, X_WC: np.ndarray, sink: list) -> None:
        super().__init__()
        self._R, self._p = X_WC[:3, :3], X_WC[:3, 3]
        self._sink = sink
        self._frames = self.DeclareAbstractInputPort("body_frames",
                                                     AbstractValue.Make(empty_body_frame()))
        self.DeclarePeriodicPublishEvent(TRIGGER_PERIOD, 0.0, self._publish)

    def _publish(self, context) -> EventStatus:
        frame = self._frames.Eval(context)
        if not self._sink or frame.timestamp > self._sink[-1][0]:  # a frame not yet recorded
            j = int(JointType.HandRight)
            for body in frame.bodies:
                if body.tracking[j] > 0 and np.all(np.isfinite(body.positions[j])):
                    self._sink.append((float(frame.timestamp),
                                       self._R @ body.positions[j] + self._p))
        return EventStatus.Succeeded()


class _Ports:
    """Station ports as the controller sees them: injector outputs where a fault sits."""

    def __init__(self, station, outputs: dict, inputs: dict) -> None:
        self._station, self._outputs, self._inputs = station, outputs, inputs

    def GetOutputPort(self, name: str):  # noqa: N802 (Drake naming)
        return self._outputs.get(name) or self._station.GetOutputPort(name)

    def GetInputPort(self, name: str):  # noqa: N802
        return self._inputs.get(name) or self._station.GetInputPort(name)


class FaultWiring:
    """Builds the injectors of ``scenario.faults`` (use :meth:`interpose` as the runner's hook).

    After the run, :meth:`windows` gives every fault's ``(begin, end)`` [s] (NaN if it never
    triggered).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.faults: list[FaultConfig] = list(scenario.faults)
        self.record: list[tuple[float, np.ndarray]] = []
        self.seen: list[tuple[float, np.ndarray]] = []

    def _trigger(self, builder: DiagramBuilder, station, fault: FaultConfig, cache: dict):
        if fault.trigger == "time":
            if "time" not in cache:
                cache["time"] = builder.AddNamedSystem("fault.t0_time",
                                                       ConstantVectorSource(np.zeros(1)))
            return cache["time"].get_output_port()
        key = f"grasped_{fault.fold}"
        if key not in cache:
            cache[key] = add_lift_trigger(
                builder, trigger_name(fault.fold), station.GetOutputPort(ports.TRUTH_GRASP_HELD),
                station.GetOutputPort(ports.TRUTH_EE_W), self.scenario.cell.table_top_height,
                fault.fold)
        return cache[key].get_output_port()

    def interpose(self, builder: DiagramBuilder, station) -> _Ports:
        """Add the injectors; returns the ports the controller connects to."""
        outputs: dict = {}
        inputs: dict = {}
        cache: dict = {}
        t0_ports = []
        X_WC = kinect_pose(self.scenario).GetAsMatrix4()
        feet = self.scenario.operator.standing_position
        for i, f in enumerate(self.faults):
            t0 = self._trigger(builder, station, f, cache)
            t0_ports.append(t0)
            for port in FAULT_PORTS[f.kind]:
                name = f"fault.{i}.{f.kind}.{port}"
                if port == ports.KINECT_BODY_FRAMES:
                    if f.kind in BodyFrameDelivery.KINDS:
                        sys = builder.AddNamedSystem(name, BodyFrameDelivery(f))
                    else:
                        sys = builder.AddNamedSystem(name, BodyFrameTransform(f, X_WC, feet))
                elif port == ports.LWR_POSITION:
                    sys = builder.AddNamedSystem(name, CommandLinkFault(
                        f, self.scenario.plant_config.time_step))
                elif port == ports.LWR_STATUS_STALE:  # the frozen status, as the hw station flags it
                    sys = builder.AddNamedSystem(name, ArmStatusStale(f, ARM_STATUS_EXPIRY))
                    builder.Connect(t0, sys.GetInputPort("t0"))
                    outputs[port] = sys.GetOutputPort("value")
                    continue
                else:
                    sys = builder.AddNamedSystem(name, VectorFault(f, _VECTOR_SIZES[port],
                                                                   self.scenario.plant_config.time_step))
                builder.Connect(t0, sys.GetInputPort("t0"))
                if port == ports.LWR_POSITION:  # a station input: controller → fault → station
                    builder.Connect(sys.GetOutputPort("value"), station.GetInputPort(port))
                    inputs[port] = sys.GetInputPort("value")
                    continue
                src = outputs.get(port) or station.GetOutputPort(port)
                in_name = "body_frames" if port == ports.KINECT_BODY_FRAMES else "value"
                builder.Connect(src, sys.GetInputPort(in_name))
                outputs[port] = sys.GetOutputPort(in_name)
        if ports.KINECT_BODY_FRAMES in outputs:
            seen = builder.AddNamedSystem("fault.seen_hands", SeenHandRecorder(X_WC, self.seen))
            builder.Connect(outputs[ports.KINECT_BODY_FRAMES], seen.get_input_port())
        if t0_ports:
            mux = builder.AddNamedSystem("fault.t0_all", Multiplexer([1] * len(t0_ports)))
            for k, p in enumerate(t0_ports):
                builder.Connect(p, mux.get_input_port(k))
            rec = builder.AddNamedSystem("fault.recorder", FaultRecorder(len(t0_ports),
                                                                         self.record))
            builder.Connect(mux.get_output_port(), rec.get_input_port())
        return _Ports(station, outputs, inputs)

    def extend(self, builder: DiagramBuilder, station, parts) -> None:
        """The runner's ``extend`` hook: the follower's solver-failure windows."""
        windows = [core.window(0.0, f.start, f.duration) for f in self.faults
                   if f.kind == "solver_failure"]
        if windows:
            parts.follower.inject_solver_failures(windows)

    def seen_hands(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(frame times [s], HandRight positions in W [m]) the controller was given, when a
        fault sits on the Kinect stream; None otherwise."""
        if not any(ports.KINECT_BODY_FRAMES in FAULT_PORTS[f.kind] for f in self.faults):
            return None
        if not self.seen:
            return np.zeros(0), np.zeros((0, 3))
        return (np.array([t for t, _ in self.seen]), np.array([p for _, p in self.seen]))

    def trigger_times(self) -> np.ndarray:
        """Each fault's trigger time [s] (NaN: never fired)."""
        if not self.record:
            return np.full(len(self.faults), math.nan)
        return np.asarray(self.record[-1][1], float)

    def windows(self) -> list[tuple[float, float]]:
        """Each fault's window ``(begin, end)`` [s]."""
        return [core.window(float(t0), f.start, f.duration)
                for t0, f in zip(self.trigger_times(), self.faults, strict=True)]


__all__ = ["FAULT_PORTS", "FaultRecorder", "FaultWiring", "trigger_name"]
