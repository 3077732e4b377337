"""The hardware station: the sim station's ports, backed by LCM and the device drivers.

``make_hardware_station(scenario, hardware_config)`` returns a Diagram with exactly the port
names of :mod:`drake_fold.ports` (inputs ``lwr.position`` (7, rad), ``gripper.command`` (5,
rad); outputs ``lwr.position_measured`` / ``lwr.velocity_estimated`` /
``lwr.position_commanded`` (7, rad, rad/s), ``ft.wrench_measured`` (6, N, N·m, sensor frame),
``gripper.state`` (5, rad), ``gripper.contact`` (3, finger contact flags),
``lwr.status_stale`` (1), ``kinect.body_frames`` (AbstractValue of BodyFrame)). The arm's
side is Drake's ``IiwaCommandSender`` / ``IiwaStatusReceiver`` on the IIWA LCM protocol
(:mod:`drake_fold.station.iiwa_link`); the other devices are ``LcmSubscriberSystem`` /
``LcmPublisherSystem`` and thin converters over the pure functions below. Run it in real time (``Simulator.set_target_realtime_rate(1)``): the outgoing messages
carry the host wall clock in ``utime`` so the drivers can measure command latency.

Staleness: each receiver compares its message's ``utime`` (the driver's wall clock at receipt)
with the host wall clock (the arm: the time since its status packet arrived,
:mod:`~drake_fold.station.iiwa_link`); a message older than its expiry
(``HardwareConfig.expiry``) gives NaN outputs, so the controller never acts on a frozen
reading. ``lwr.status_stale`` is 1.0 while the arm status is stale, before the first one, or
while the ``kuka`` driver reports a link fault on ``DRIVER_STATUS``; the SafetySupervisor holds
on it (cause ``arm_stale``).
``gripper.contact`` is NaN (not reported) unless ``reflex.tactile`` is set and the message
carried tactile flags: the Reflex One's own driver leaves them unset.
"""

from __future__ import annotations

import math
import time

import numpy as np
from drake import lcmt_force_torque
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.lcm import (
    LcmInterfaceSystem,
    LcmPublisherSystem,
    LcmSubscriberSystem,
    SerializerInterface,
)

from drake_fold import ports
from drake_fold.config.hardware import HardwareConfig
from drake_fold.drivers import kinect_protocol as kp
from drake_fold.drivers.lcmtypes import (
    lcmt_df_driver_status,
    lcmt_df_gripper_command,
    lcmt_df_gripper_status,
    lcmt_df_kinect_bodies,
)
from drake_fold.kinect_bodies import BodyFrame, empty_body_frame
from drake_fold.scenario import Scenario, arm_driver
from drake_fold.station.iiwa_link import add_iiwa_link
from drake_fold.station.lcm_messages import (  # noqa: F401  (FrozenMessage: re-exported)
    DriverStatusSerializer,
    FrozenMessage,
    FrozenSerializer,
    _message,
)


def _wall_utime() -> int:
    return int(time.time() * 1e6)


def message_age(utime: int, now: float) -> float:
    """Age [s] of a message stamped ``utime`` [µs, wall clock] at wall time ``now`` [s]
    (inf before the first message, ``utime`` 0)."""
    return math.inf if utime <= 0 else now - utime * 1e-6


def wrench_vector(msg: lcmt_force_torque, now: float | None = None,
                  expiry: float = math.inf) -> np.ndarray:
    """[fx fy fz tx ty tz] [N, N·m] of a message; NaN before the first message, if not
    finite, or older than ``expiry`` [s] at wall time ``now`` [s] (``timestamp`` in µs)."""
    w = np.array([msg.fx, msg.fy, msg.fz, msg.tx, msg.ty, msg.tz], dtype=float)
    if now is not None and message_age(msg.timestamp, now) > expiry:
        return np.full(6, np.nan)
    return w if np.all(np.isfinite(w)) else np.full(6, np.nan)


def gripper_state_vector(msg: lcmt_df_gripper_status, q_default: np.ndarray,
                         now: float | None = None, expiry: float = math.inf) -> np.ndarray:
    """Five motor positions [rad] of a status (``q_default`` before the first message, NaN
    when older than ``expiry`` [s] at wall time ``now`` [s])."""
    if msg.utime == 0:
        return q_default.copy()
    if now is not None and message_age(msg.utime, now) > expiry:
        return np.full(5, np.nan)
    q = np.array(msg.position, dtype=float)
    return q if np.all(np.isfinite(q)) else q_default.copy()


def gripper_contact_vector(msg: lcmt_df_gripper_status, tactile: bool = False,
                           now: float | None = None, expiry: float = math.inf) -> np.ndarray:
    """[f1, f2, f3]: 1.0 where any of the finger's nine tactile flags is set, else 0.0.

    NaN (not reported) unless the hand has tactile sensing (``tactile``) and the message
    carried the flags (``tactile_reported``); NaN before the first message and when older
    than ``expiry`` [s] at wall time ``now`` [s].
    """
    if (not tactile or msg.utime == 0 or not msg.tactile_reported
            or (now is not None and message_age(msg.utime, now) > expiry)):
        return np.full(3, np.nan)
    return np.array([1.0 if any(bool(c) for c in row) else 0.0 for row in msg.contact[:3]])


def gripper_command_message(q: np.ndarray, utime: int) -> lcmt_df_gripper_command:
    """``lcmt_df_gripper_command`` of five motor targets [rad]."""
    msg = lcmt_df_gripper_command()
    msg.utime = int(utime)
    msg.position = [float(x) for x in np.asarray(q).reshape(5)]
    return msg


def body_frame_of(msg: lcmt_df_kinect_bodies) -> BodyFrame:
    """BodyFrame of a message; an empty frame before the first or for a malformed message."""
    if msg.utime == 0:
        return empty_body_frame()
    try:
        return kp.lcm_to_body_frame(msg)
    except (kp.KinectFormatError, ValueError, IndexError):
        return BodyFrame(timestamp=float(msg.timestamp), bodies=[])


def _subscriber(channel: str, lcm_type, lcm, wait: float = 0.0,
                serializer: SerializerInterface | None = None) -> LcmSubscriberSystem:
    return LcmSubscriberSystem(channel, serializer or FrozenSerializer(lcm_type), lcm,
                               wait_for_message_on_initialization_timeout=wait)


def _abstract(msg_type) -> AbstractValue:
    return AbstractValue.Make(msg_type())


class WrenchReceiver(LeafSystem):
    """``lcmt_force_torque`` → 6-vector [N, N·m] (NaN past ``expiry`` [s])."""

    def __init__(self, expiry: float = math.inf):
        super().__init__()
        self._expiry = float(expiry)
        self.msg_input = self.DeclareAbstractInputPort("lcmt_force_torque",
                                                       _abstract(lcmt_force_torque))
        self.DeclareVectorOutputPort("wrench", 6, lambda c, out: out.SetFromVector(
            wrench_vector(_message(self.msg_input.Eval(c)), time.time(), self._expiry)))


class GripperStatusReceiver(LeafSystem):
    """``lcmt_df_gripper_status`` → ``state`` (5 motor angles [rad]) and ``contact`` (3 finger
    contact flags, :func:`gripper_contact_vector`); NaN past ``expiry`` [s]."""

    def __init__(self, q_default: np.ndarray, tactile: bool = False,
                 expiry: float = math.inf):
        super().__init__()
        self._q0 = np.asarray(q_default, dtype=float).copy()
        self._tactile, self._expiry = bool(tactile), float(expiry)
        self.msg_input = self.DeclareAbstractInputPort("lcmt_df_gripper_status",
                                                       _abstract(lcmt_df_gripper_status))
        self.DeclareVectorOutputPort("state", BasicVector(5), lambda c, out: out.SetFromVector(
            gripper_state_vector(_message(self.msg_input.Eval(c)), self._q0, time.time(),
                                 self._expiry)))
        self.DeclareVectorOutputPort("contact", BasicVector(3), lambda c, out: out.SetFromVector(
            gripper_contact_vector(_message(self.msg_input.Eval(c)), self._tactile,
                                   time.time(), self._expiry)))


class GripperCommandSender(LeafSystem):
    """5-vector → ``lcmt_df_gripper_command``."""

    def __init__(self):
        super().__init__()
        self.position_input = self.DeclareVectorInputPort("position", 5)
        self.DeclareAbstractOutputPort(
            "lcmt_df_gripper_command", lambda: _abstract(lcmt_df_gripper_command),
            lambda c, out: out.set_value(gripper_command_message(self.position_input.Eval(c),
                                                                 _wall_utime())))


class BodyFrameReceiver(LeafSystem):
    """``lcmt_df_kinect_bodies`` → AbstractValue of BodyFrame."""

    def __init__(self):
        super().__init__()
        self.msg_input = self.DeclareAbstractInputPort("lcmt_df_kinect_bodies",
                                                       _abstract(lcmt_df_kinect_bodies))
        self.DeclareAbstractOutputPort(
            "body_frames", lambda: AbstractValue.Make(empty_body_frame()),
            lambda c, out: out.set_value(body_frame_of(_message(self.msg_input.Eval(c)))))


def make_hardware_station(scenario: Scenario, hardware_config: HardwareConfig | None = None,
                          lcm: DrakeLcm | None = None) -> Diagram:
    """The hardware station Diagram (ports as in :mod:`drake_fold.ports`).

    Args:
        scenario: supplies ``control_period`` (arm command publish period [s]), the initial
            joints and gripper command (outputs before the first status), the arm's
            ``model_drivers`` IiwaDriver (its control mode; its bus's URL from ``lcm_buses``
            when no ``hardware_config`` is given).
        hardware_config: channels, drivers and ``lcm_url``; ``status_wait`` [s] is how long
            ``Simulator.Initialize`` waits for the first arm status.
        lcm: an existing DrakeLcm, or the LcmInterfaceSystem of an ``ApplyLcmBusConfig`` bus
            in the diagram the station joins (default: a new DrakeLcm on
            ``hardware_config.lcm_url``).
    """
    hw = hardware_config or HardwareConfig(lcm_url=arm_driver(scenario)[1])
    ch = hw.channels
    lcm = lcm or DrakeLcm(hw.lcm_url)
    q0 = np.deg2rad(scenario.arm.initial_q_deg)
    g0 = np.array(scenario.gripper.initial_command, dtype=float)
    builder = DiagramBuilder()
    if not isinstance(lcm, LcmInterfaceSystem):  # (one from ApplyLcmBusConfig is pumped
        builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))  # by the diagram it is in)

    driver, _ = arm_driver(scenario)
    arm = add_iiwa_link(builder, lcm, status_channel=ch.lwr_status,
                        command_channel=ch.lwr_command, control_mode=driver.control_mode,
                        publish_period=scenario.control_period, q_default=q0,
                        expiry=hw.expiry.arm_status, driver_expiry=hw.expiry.driver_status,
                        status_wait=hw.status_wait)
    status = arm["gate"]
    health_sub = builder.AddNamedSystem("kuka_health_subscriber", _subscriber(
        ch.driver_status, lcmt_df_driver_status, lcm,
        serializer=DriverStatusSerializer("kuka")))
    builder.Connect(health_sub.get_output_port(), status.driver_input)
    builder.ExportOutput(status.GetOutputPort("status_stale"), ports.LWR_STATUS_STALE)
    builder.ExportOutput(status.GetOutputPort("position_measured"), ports.LWR_POSITION_MEASURED)
    builder.ExportOutput(status.GetOutputPort("velocity_estimated"), ports.LWR_VELOCITY_ESTIMATED)
    builder.ExportOutput(status.GetOutputPort("position_commanded"), ports.LWR_POSITION_COMMANDED)
    builder.ExportInput(arm["sender"].get_position_input_port(), ports.LWR_POSITION)

    ft_sub = builder.AddNamedSystem("ft_subscriber", _subscriber(
        ch.ft, lcmt_force_torque, lcm))
    ft = builder.AddNamedSystem("ft_receiver", WrenchReceiver(hw.expiry.wrench))
    builder.Connect(ft_sub.get_output_port(), ft.msg_input)
    builder.ExportOutput(ft.get_output_port(), ports.FT_WRENCH_MEASURED)

    g_sub = builder.AddNamedSystem("gripper_status_subscriber", _subscriber(
        ch.gripper_status, lcmt_df_gripper_status, lcm))
    g_state = builder.AddNamedSystem("gripper_status_receiver", GripperStatusReceiver(
        g0, hw.reflex.tactile, hw.expiry.gripper_status))
    builder.Connect(g_sub.get_output_port(), g_state.msg_input)
    builder.ExportOutput(g_state.GetOutputPort("state"), ports.GRIPPER_STATE)
    builder.ExportOutput(g_state.GetOutputPort("contact"), ports.GRIPPER_CONTACT)

    g_cmd = builder.AddNamedSystem("gripper_command_sender", GripperCommandSender())
    g_pub = builder.AddNamedSystem("gripper_command_publisher", LcmPublisherSystem.Make(
        ch.gripper_command, lcmt_df_gripper_command, lcm,
        publish_period=hw.reflex.command_period))
    builder.Connect(g_cmd.get_output_port(), g_pub.get_input_port())
    builder.ExportInput(g_cmd.position_input, ports.GRIPPER_COMMAND)

    k_sub = builder.AddNamedSystem("kinect_subscriber", _subscriber(
        ch.kinect, lcmt_df_kinect_bodies, lcm))
    bodies = builder.AddNamedSystem("kinect_receiver", BodyFrameReceiver())
    builder.Connect(k_sub.get_output_port(), bodies.msg_input)
    builder.ExportOutput(bodies.get_output_port(), ports.KINECT_BODY_FRAMES)

    diagram = builder.Build()
    diagram.set_name("hardware_station")
    return diagram


def make_hardware_station_from_scenario(scenario: Scenario) -> Diagram:
    """The hardware station with the default channels on the arm driver's LCM bus
    (what ``drake_fold.station.make_station`` builds for ``station: hardware``)."""
    return make_hardware_station(scenario, HardwareConfig(lcm_url=arm_driver(scenario)[1]))
