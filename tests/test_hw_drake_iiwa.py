"""The kuka driver speaks the IIWA LCM protocol as Drake's own driver systems read and write it:
``pydrake.manipulation.IiwaCommandSender`` (through an ``LcmPublisherSystem`` with Drake's C++
serializer) drives the arm (the FRI KRC emulator), and the driver's status decodes in
``IiwaStatusReceiver`` (through an ``LcmSubscriberSystem``) to the emulator's joints. Between
Drake's LCM and the driver's only the raw message bytes are copied, unchanged.

The rig's DrakeLcm is pumped from Python between ``AdvanceTo`` calls, not by an
``LcmInterfaceSystem`` inside them: ``AdvanceTo`` releases the GIL, and a ``DrakeLcm.Subscribe``
handler dispatched there builds its ``bytes`` argument without the GIL while the driver and
emulator threads run Python, which crashed 9 of 40 runs (segfault) on drake 1.51.1 and 0 of 40
pumped this way (docs/hardware.md, "Python threads and Drake's LCM")."""

from __future__ import annotations

import threading

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import IiwaCommandSender, IiwaControlMode, IiwaStatusReceiver
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource
from test_hw_conformance import Q0, ArmRig
from test_hw_faults import wait_for

from drake_fold.drivers.selftest import free_udp_port

PERIOD = 0.005  # drake-iiwa-driver's status/command period [s]


class DrakeSideRig(ArmRig):
    """The kuka driver on its LCM; Drake's IIWA systems on a DrakeLcm; bytes copied across."""

    def __init__(self, yaml_text: str, goal: np.ndarray):
        self._pending: list[bytes] = []
        self._lock = threading.Lock()
        super().__init__(yaml_text, goal)
        ch = self.cfg.channels
        self.drake_lcm = DrakeLcm("memq://")
        b = DiagramBuilder()
        src = b.AddSystem(ConstantVectorSource(goal))
        sender = b.AddSystem(IiwaCommandSender(7, IiwaControlMode.kPositionOnly))
        pub = b.AddSystem(LcmPublisherSystem.Make(ch.lwr_command, lcmt_iiwa_command,
                                                  self.drake_lcm, publish_period=PERIOD,
                                                  use_cpp_serializer=True))
        sub = b.AddSystem(LcmSubscriberSystem.Make(ch.lwr_status, lcmt_iiwa_status,
                                                   self.drake_lcm, use_cpp_serializer=True))
        self.receiver = b.AddSystem(IiwaStatusReceiver(7))
        b.Connect(src.get_output_port(), sender.GetInputPort("position"))
        b.Connect(sender.get_output_port(), pub.get_input_port())
        b.Connect(sub.get_output_port(), self.receiver.get_input_port())
        self.diagram = b.Build()
        self.simulator = Simulator(self.diagram)
        self.simulator.set_target_realtime_rate(1.0)
        # Drake → driver: the command bytes as published; driver → Drake: the status bytes.
        self.drake_lcm.Subscribe(ch.lwr_command,
                                 lambda data: self.lc.publish(ch.lwr_command, data))
        self.lc.subscribe(ch.lwr_status, self._on_status)

    def _publish(self) -> None:  # the ArmRig's own command thread is not used here
        return

    def _on_status(self, channel: str, data: bytes) -> None:
        with self._lock:
            self._pending.append(data)

    def step(self, seconds: float) -> None:
        """Run Drake's side for ``seconds`` of (real) time, feeding it the driver's status."""
        end = self.simulator.get_context().get_time() + seconds
        while self.simulator.get_context().get_time() < end:
            with self._lock:
                pending, self._pending = self._pending, []
            for data in pending:
                self.drake_lcm.Publish(self.cfg.channels.lwr_status, data)
            self.drake_lcm.HandleSubscriptions(0)  # with the GIL held: see the module docstring
            self.simulator.AdvanceTo(self.simulator.get_context().get_time() + PERIOD)

    def received(self, name: str) -> np.ndarray:
        ctx = self.receiver.GetMyContextFromRoot(self.simulator.get_context())
        return np.asarray(self.receiver.GetOutputPort(name).Eval(ctx), dtype=float)


def test_drake_command_sender_moves_the_arm_and_drake_status_receiver_reads_it():
    from drake_fold.drivers.emulators.fri_krc import STATE_CMD, FriKrcEmulator

    port = free_udp_port()
    goal = Q0 + np.deg2rad([5.0, -4.0, 3.0, 6.0, -5.0, 4.0, -3.0])
    rig = DrakeSideRig(f"kuka: {{link: fri, fri_bind: 127.0.0.1, fri_port: {port}, "
                       "io_timeout: 0.1}", goal)
    emu = FriKrcEmulator(port, q0=Q0, cycle=PERIOD, start_delay=0.02).start()
    try:
        def reached() -> bool:
            rig.step(0.05)
            return emu.state == STATE_CMD and np.max(np.abs(emu.joints() - goal)) < 2e-3

        wait_for(reached, 5.0, "the goal sent by IiwaCommandSender")
        rig.step(0.1)  # statuses sent after the arm settled
        measured = rig.received("position_measured")
        np.testing.assert_allclose(measured, emu.joints(), atol=1e-4)
        np.testing.assert_allclose(measured, goal, atol=2e-3)
        np.testing.assert_allclose(rig.received("position_commanded"), goal, atol=2e-3)
        assert np.max(np.abs(rig.received("velocity_estimated"))) < 0.05  # settled [rad/s]
        assert rig.received("torque_measured").shape == (7,)
        assert emu.safety_stops == 0
    finally:
        rig.close()
        emu.stop()
