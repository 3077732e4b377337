"""The hardware station's arm link: the IIWA LCM protocol through Drake's own systems.

The arm side of :func:`drake_fold.station.hardware_station.make_hardware_station` is what a
Drake user's iiwa station is: ``IiwaCommandSender`` → ``LcmPublisherSystem`` on the command
channel, and ``LcmSubscriberSystem`` → ``IiwaStatusReceiver`` on the status channel, both with
Drake's C++ message types, so any process that speaks ``lcmt_iiwa_command`` /
``lcmt_iiwa_status`` drives it: drake-iiwa-driver (an iiwa on ``IIWA_COMMAND`` /
``IIWA_STATUS``), our KUKA driver for the LWR (``LWR_COMMAND`` / ``LWR_STATUS``, the same
messages), or Drake's simulated ``IiwaDriver``.

Two pieces of ours sit around them, for safety:

* :class:`GuardedStatusSerializer`: Drake's C++ deserializer ends the process on a packet it
  cannot decode (a ``DRAKE_DEMAND``), so every status packet is checked first
  (:func:`status_packet_problem`) and a bad one is dropped, counted and logged; the last good
  status stays, and goes stale by its age.
* :class:`ArmStatusGate`: ``IiwaStatusReceiver`` outputs its last message forever; the gate
  turns a status received longer ago than its expiry into NaN and raises ``lwr.status_stale``
  (as before the first status, or while the ``kuka`` driver reports a link fault), so the
  controller never acts on a frozen reading (:func:`gated_arm_status`).

A status's age is the station's wall clock since the guard let its packet through, not its
``utime``: drivers stamp that on different clocks (ours and drake-iiwa-driver: the host's wall
clock; Drake's simulated ``IiwaDriver``: simulation time).
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.common.value import AbstractValue
from pydrake.manipulation import IiwaCommandSender, IiwaStatusReceiver, ParseIiwaControlMode
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.lcm import (
    LcmPublisherSystem,
    LcmSubscriberSystem,
    SerializerInterface,
    _Serializer_,
)

from drake_fold.drivers.lcmtypes import lcmt_df_driver_status
from drake_fold.station.lcm_messages import FrozenMessage, _message

log = logging.getLogger(__name__)

#: Link state code of a driver fault in ``lcmt_df_driver_status`` (link_stats.STATE_FAULT).
DRIVER_FAULT = 3
#: A dropped status packet is logged the first time and then every this many.
LOG_EVERY = 100


def status_packet_problem(data: bytes) -> str | None:
    """Why an ``lcmt_iiwa_status`` packet must not reach Drake's decoder (None: it may).

    A packet may when it is exactly the encoding of a 7-joint status (no extra bytes, the type's
    fingerprint) whose measured, commanded positions and estimated velocities are finite.
    """
    try:
        msg = lcmt_iiwa_status.decode(data)
    except Exception as e:  # noqa: BLE001  (lcm-gen raises ValueError, struct.error, ...)
        return f"does not decode as lcmt_iiwa_status ({type(e).__name__})"
    if msg.encode() != bytes(data):
        return "carries bytes beyond its lcmt_iiwa_status encoding"
    if msg.num_joints != 7:
        return f"has {msg.num_joints} joints, not 7"
    for name in ("joint_position_measured", "joint_velocity_estimated",
                 "joint_position_commanded"):
        if not all(math.isfinite(x) for x in getattr(msg, name)):
            return f"has a non-finite {name}"
    return None


class GuardedStatusSerializer(SerializerInterface):
    """Drake's C++ ``lcmt_iiwa_status`` serializer behind :func:`status_packet_problem`.

    Args:
        channel: the status channel (for the log).
    """

    def __init__(self, channel: str) -> None:
        SerializerInterface.__init__(self)
        self._cpp = _Serializer_[lcmt_iiwa_status]()
        self._channel = channel
        #: packets dropped so far
        self.dropped = 0
        #: host wall clock [s] when the last good packet arrived (None: none yet)
        self.received_at: float | None = None

    def CreateDefaultValue(self):
        return self._cpp.CreateDefaultValue()

    def Deserialize(self, buffer, abstract_value) -> None:
        problem = status_packet_problem(bytes(buffer))
        if problem is not None:
            if self.dropped % LOG_EVERY == 0:
                log.warning("%s: dropped a status packet that %s (%d dropped so far)",
                            self._channel, problem, self.dropped + 1)
            self.dropped += 1
            return
        self._cpp.Deserialize(buffer, abstract_value)
        self.received_at = time.time()

    def Serialize(self, abstract_value) -> bytes:
        return self._cpp.Serialize(abstract_value)


def status_stale(received_at: float | None, now: float, expiry: float) -> bool:
    """No status yet, or the last one arrived more than ``expiry`` [s] before ``now`` [s]."""
    return received_at is None or now - received_at > expiry


def gated_arm_status(q: np.ndarray, v: np.ndarray, qc: np.ndarray, received_at: float | None,
                     now: float, q_default: np.ndarray, expiry: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """(q measured, v estimated, q commanded [rad, rad/s], stale) from the last status.

    Args:
        q, v, qc: ``IiwaStatusReceiver``'s outputs (7 each).
        received_at: host wall clock when that status arrived [s] (None: none yet).
        now: host wall clock [s].
        q_default: joints to report before the first status [rad].
        expiry: a status older than this [s] is stale: NaN outputs.
    """
    if received_at is None:
        return q_default.copy(), np.zeros(7), q_default.copy(), True
    if status_stale(received_at, now, expiry):
        nan = np.full(7, np.nan)
        return nan, nan.copy(), nan.copy(), True
    return np.asarray(q, float), np.asarray(v, float), np.asarray(qc, float), False


def driver_faulted(driver, now: float, driver_expiry: float) -> bool:
    """True when the ``kuka`` driver's last ``lcmt_df_driver_status`` (younger than
    ``driver_expiry`` [s] at wall time ``now`` [s]) reports a link fault."""
    return (driver.driver == "kuka" and driver.state == DRIVER_FAULT and driver.utime > 0
            and now - driver.utime * 1e-6 <= driver_expiry)


class ArmStatusGate(LeafSystem):
    """``IiwaStatusReceiver``'s vectors (+ the kuka driver status) → the station's arm outputs
    (stateless; the wall clock decides staleness; :func:`gated_arm_status`).

    Args:
        serializer: the status subscriber's :class:`GuardedStatusSerializer` (when its last
            good packet arrived).
        q_default: joints before the first status [rad] (7).
        expiry: status expiry [s].
        driver_expiry: a driver fault older than this is ignored [s].
    """

    def __init__(self, serializer: GuardedStatusSerializer, q_default: np.ndarray,
                 expiry: float = math.inf, driver_expiry: float = 2.0) -> None:
        super().__init__()
        self._serializer = serializer
        self._q0 = np.asarray(q_default, dtype=float).copy()
        self._expiry, self._driver_expiry = float(expiry), float(driver_expiry)
        self._message = _message
        self._inputs = [self.DeclareVectorInputPort(n, 7) for n in
                        ("position_measured", "velocity_estimated", "position_commanded")]
        self.driver_input = self.DeclareAbstractInputPort(
            "lcmt_df_driver_status", AbstractValue.Make(FrozenMessage(lcmt_df_driver_status())))
        for i, name in enumerate(("position_measured", "velocity_estimated",
                                  "position_commanded")):
            self.DeclareVectorOutputPort(name, 7, lambda c, out, i=i: out.SetFromVector(
                self._gate(c)[i]))
        self.DeclareVectorOutputPort("status_stale", 1, lambda c, out: out.SetAtIndex(
            0, float(self._stale(c))))

    def _gate(self, context):
        q, v, qc = (p.Eval(context) for p in self._inputs)
        return gated_arm_status(q, v, qc, self._serializer.received_at, time.time(),
                                self._q0, self._expiry)

    def _stale(self, context) -> bool:
        now = time.time()
        driver = self._message(self.driver_input.Eval(context))
        return (status_stale(self._serializer.received_at, now, self._expiry)
                or driver_faulted(driver, now, self._driver_expiry))


class WallClock(LeafSystem):
    """``time`` (1): the host wall clock [s] (the commands' ``utime``, so the drivers can
    measure their age)."""

    def __init__(self) -> None:
        super().__init__()
        self.DeclareVectorOutputPort("time", 1, lambda c, out: out.SetAtIndex(0, time.time()))


def add_iiwa_link(builder: DiagramBuilder, lcm, *, status_channel: str, command_channel: str,
                  control_mode: str, publish_period: float, q_default: np.ndarray,
                  expiry: float, driver_expiry: float, status_wait: float) -> dict:
    """Add the arm's LCM link to ``builder`` (systems named ``lwr_*``).

    Args:
        builder: the station's builder.
        lcm: the DrakeLcm of the arm's bus.
        status_channel, command_channel: its ``lcmt_iiwa_status`` / ``lcmt_iiwa_command``
            channels.
        control_mode: Drake's IiwaDriver control mode (``position_only``).
        publish_period: command period [s].
        q_default: joints before the first status [rad].
        expiry, driver_expiry: :class:`ArmStatusGate`'s [s].
        status_wait: ``Simulator.Initialize`` waits this long for the first status [s].

    Returns:
        ``{"gate": ArmStatusGate, "sender": IiwaCommandSender, "serializer":
        GuardedStatusSerializer}``.
    """
    add = builder.AddNamedSystem
    serializer = GuardedStatusSerializer(status_channel)
    sub = add("lwr_status_subscriber", LcmSubscriberSystem(
        status_channel, serializer, lcm, wait_for_message_on_initialization_timeout=status_wait))
    receiver = add("lwr_status_receiver", IiwaStatusReceiver())
    builder.Connect(sub.get_output_port(), receiver.get_input_port())
    gate = add("lwr_status_gate", ArmStatusGate(serializer, q_default, expiry, driver_expiry))
    for name in ("position_measured", "velocity_estimated", "position_commanded"):
        builder.Connect(receiver.GetOutputPort(name), gate.GetInputPort(name))
    sender = add("lwr_command_sender",
                 IiwaCommandSender(control_mode=ParseIiwaControlMode(control_mode)))
    clock = add("lwr_command_clock", WallClock())
    builder.Connect(clock.get_output_port(), sender.GetInputPort("time"))
    pub = add("lwr_command_publisher", LcmPublisherSystem.Make(
        command_channel, lcmt_iiwa_command, lcm, publish_period=publish_period,
        use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(), pub.get_input_port())
    return {"gate": gate, "sender": sender, "serializer": serializer}
