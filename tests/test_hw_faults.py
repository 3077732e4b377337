"""Injected faults: the robot side holds within one control period, the driver says why, and
the link recovers when the fault clears (driver + emulator in this process, LCM memq)."""

from __future__ import annotations

import threading
import time

import lcm
import numpy as np
import pytest
from drake import lcmt_iiwa_command

from drake_fold.config.hardware import hardware_config_from_text
from drake_fold.drivers.emulators.ati_device import (
    AtiSerialEmulator,
    RdtResponder,
    default_wrench,
)
from drake_fold.drivers.emulators.fri_krc import FriKrcEmulator
from drake_fold.drivers.emulators.kvp_server import KvpServerEmulator
from drake_fold.drivers.emulators.rosbridge_server import RosbridgeEmulator
from drake_fold.drivers.lcmtypes import lcmt_df_gripper_command
from drake_fold.drivers.link_stats import STATE_FAULT, STATE_HOLDING, STATE_OK
from drake_fold.drivers.registry import make_driver
from drake_fold.drivers.selftest import free_udp_port

KVP_PERIOD = 0.02
# friOpen(10): the KRC's FRI cycle may be 1..100 ms. The in-process rig runs the KRC emulator,
# the driver and the command publisher on one GIL, and a 1-2 ms cycle fails on a starved CI host
# (one answered 2 % of 1 ms cycles in time); what these tests check does not depend on the rate.
FRI_CYCLE = 0.01


def wait_for(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.005)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class Rig:
    """A driver in a thread plus a command publisher (a slow sine about q0)."""

    def __init__(self, name: str, yaml_text: str, q0: np.ndarray | None = None,
                 commands: bool = True):
        self.cfg = hardware_config_from_text(yaml_text)
        self.lc = lcm.LCM("memq://")
        self.driver = make_driver(name, self.cfg, self.lc, log=lambda line: None)
        self.stop = threading.Event()
        self.publishing = threading.Event()
        if commands:
            self.publishing.set()
        self.q0 = q0
        self.threads = [threading.Thread(target=self.driver.run, args=(self.stop,), daemon=True),
                        threading.Thread(target=self._publish, daemon=True)]
        for t in self.threads:
            t.start()

    def _publish(self) -> None:
        t0 = time.monotonic()
        while not self.stop.wait(0.005):
            if not self.publishing.is_set():
                continue
            now = time.time()
            if self.q0 is not None:
                m = lcmt_iiwa_command()
                m.utime, m.num_joints, m.num_torques, m.joint_torque = int(now * 1e6), 7, 0, []
                m.joint_position = list(self.q0 + 0.3 * np.sin(time.monotonic() - t0))
                self.lc.publish(self.cfg.channels.lwr_command, m.encode())
            g = lcmt_df_gripper_command()
            g.utime, g.position = int(now * 1e6), [1.0, 1.0, 1.0, 0.5, 0.5]
            self.lc.publish(self.cfg.channels.gripper_command, g.encode())

    def close(self) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(3.0)


def targets_between(log, t_from: float, t_to: float) -> int:
    return sum(1 for t, _ in list(log) if t_from < t < t_to)


# -- KukaVarProxy --------------------------------------------------------------------------
@pytest.fixture
def kvp_rig():
    emu = KvpServerEmulator().start()
    rig = Rig("kuka", f"kuka: {{link: kvp, host: 127.0.0.1, kvp_port: {emu.port}, "
              f"kvp_period: {KVP_PERIOD}, io_timeout: 0.1, reconnect_period: 0.1}}",
              q0=emu.krc.joints())
    wait_for(lambda: rig.driver.stats.state == STATE_OK and len(emu.krc.target_log) > 5, 5.0,
             "KukaVarProxy streaming")
    yield emu, rig
    rig.close()
    emu.stop()


@pytest.mark.parametrize("kind, reported", [("disconnect", "disconnect"),
                                            ("timeout", "timeout"),
                                            ("garbled", "garbled"),
                                            ("empty", "empty_value")])
def test_kvp_fault_holds_reports_and_recovers(kvp_rig, kind, reported):
    emu, rig = kvp_rig
    duration = 0.5
    q_before = emu.krc.joints()
    t_fault = time.monotonic()
    emu.inject(kind, duration)
    wait_for(lambda: rig.driver.stats.state == STATE_FAULT, 1.0, f"{kind} reported")
    time.sleep(max(0.0, t_fault + duration - time.monotonic() - 0.05))
    # The KRC applied no new target after one control period into the fault ...
    assert targets_between(emu.krc.target_log, t_fault + KVP_PERIOD, t_fault + duration) == 0
    # ... so the arm moved at most one limited step (plus its tracking lag of that step).
    step = rig.driver.limits.v_max * KVP_PERIOD * 2
    assert np.all(np.abs(emu.krc.joints() - q_before) <= step + 1e-6)
    # The KRL watchdog (0.25 s without a new DF_SEQ) stopped the arm where it was.
    assert any(t_fault < t < t_fault + duration for t in emu.krc.hold_log)
    assert rig.driver.stats.faults.get(reported, 0) >= 1
    assert "KukaVarProxy at 127.0.0.1" in rig.driver.stats.message
    assert "reconnecting" in rig.driver.stats.message
    # Recovery: streaming again shortly after the fault clears.
    wait_for(lambda: rig.driver.stats.state == STATE_OK
             and targets_between(emu.krc.target_log, t_fault + duration, 1e12) > 3, 3.0,
             "recovery")


def test_kvp_stale_command_holds_within_the_expiry(kvp_rig):
    emu, rig = kvp_rig
    rig.publishing.clear()
    t_stop = time.monotonic()
    wait_for(lambda: rig.driver.stats.state == STATE_HOLDING, 1.0, "holding")
    assert "no fresh command" in rig.driver.stats.message
    time.sleep(0.4)
    expiry = rig.cfg.kuka.command_expiry
    assert targets_between(emu.krc.target_log, t_stop + expiry + KVP_PERIOD, 1e12) <= 1
    rig.publishing.set()
    wait_for(lambda: rig.driver.stats.state == STATE_OK, 1.0, "streaming again")


# -- FRI -----------------------------------------------------------------------------------
@pytest.fixture
def fri_rig():
    port = free_udp_port()
    rig = Rig("kuka", f"kuka: {{link: fri, fri_bind: 127.0.0.1, fri_port: {port}, "
              "io_timeout: 0.1}", q0=np.deg2rad([0.0, 35.0, 0.0, -85.0, 0.0, 60.0, 0.0]))
    emu = FriKrcEmulator(port, cycle=FRI_CYCLE, start_delay=0.02).start()
    try:
        wait_for(lambda: emu.state == 2 and len(emu.target_log) > 50, 10.0, "FRI command mode")
    except AssertionError:
        answered = emu.answered / max(emu.sent, 1)
        rig.close()
        emu.stop()
        if emu.answered > 0 and answered < 0.98:
            pytest.skip(f"this host answered only {answered:.0%} of the emulated KRC's "
                        f"{FRI_CYCLE * 1e3:g} ms FRI cycles in time (command mode needs 98 %)")
        raise
    yield emu, rig
    rig.close()
    emu.stop()


@pytest.mark.parametrize("kind, reported", [("quality_drop", "quality_drop"),
                                            ("timeout", "timeout"),
                                            ("garbled", "garbled"),
                                            ("disconnect", "timeout")])
def test_fri_fault_holds_reports_and_recovers(fri_rig, kind, reported):
    emu, rig = fri_rig
    duration = 0.3
    t_fault = time.monotonic()
    emu.inject(kind, duration)
    time.sleep(duration - 0.02)
    # No command was applied one FRI cycle into the fault (MON, or nothing answered) ...
    late = t_fault + 0.01 if kind in ("garbled",) else t_fault + 2 * FRI_CYCLE
    if kind == "garbled":
        # Junk measurements get no answer: the KRC applies nothing and drops to MON.
        assert targets_between(emu.target_log, t_fault + 2 * FRI_CYCLE, t_fault + duration) == 0
    else:
        assert targets_between(emu.target_log, late, t_fault + duration) == 0
    assert rig.driver.stats.faults.get(reported, 0) >= 1, rig.driver.stats.faults
    assert "FRI on UDP 127.0.0.1" in rig.driver.stats.message
    assert emu.safety_stops == 0  # the driver never sent a step the KRC refused
    # Recovery: back to command mode, the arm follows the commands again.
    wait_for(lambda: emu.state == 2 and targets_between(emu.target_log, t_fault + duration,
                                                        1e12) > 20, 3.0, "FRI recovery")
    wait_for(lambda: rig.driver.stats.state == STATE_OK, 1.0, "driver ok")


# -- ATI -----------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["ascii", "binary"])
def test_ati_serial_garbled_and_silent_recover(mode):
    emu = AtiSerialEmulator(wrench_fn=default_wrench).start()
    rig = Rig("ati", f"ati: {{serial_port: {emu.port_name}, mode: {mode}, io_timeout: 0.2, "
              "reconnect_period: 0.05}", commands=False)
    try:
        wait_for(lambda: rig.driver.stats.total_exchanges > 10, 3.0, "ATI streaming")
        w = rig.driver.last_wrench
        np.testing.assert_allclose(w[:2], [0.2, -0.1], atol=0.05)
        assert -5.6 < w[2] < -4.4
        assert emu.commands[:9] == ["CD A" if mode == "ascii" else "CD B", "SA 16", "SF", "CF",
                                    "CD R", "CF 1", "SF", "SZ", "QS"]
        # Binary junk loses the record boundary (resynchronised); an error status keeps it.
        for kind, reported in (("garbled", "garbled"), ("timeout", "timeout"),
                               ("error_status", "error_status")):
            emu.inject(kind, 0.3)
            wait_for(lambda r=reported: rig.driver.stats.faults.get(r, 0) >= 1, 2.0, kind)
            n = rig.driver.stats.total_exchanges
            wait_for(lambda n=n: rig.driver.stats.total_exchanges > n + 5
                     and rig.driver.stats.state == STATE_OK, 3.0, f"recovery from {kind}")
    finally:
        rig.close()
        emu.stop()


def test_ati_netft_timeout_and_garbled_recover():
    emu = RdtResponder(rate=500.0, wrench_fn=default_wrench).start()
    rig = Rig("ati", f"ati: {{link: netft, host: 127.0.0.1, rdt_port: {emu.port}, "
              "counts_per_force: 1000000, counts_per_torque: 1000000, io_timeout: 0.1, "
              "reconnect_period: 0.05}", commands=False)
    try:
        wait_for(lambda: rig.driver.stats.total_exchanges > 50, 3.0, "RDT streaming")
        assert rig.driver.last_wrench[2] == pytest.approx(-5.0, abs=0.6)
        for kind in ("timeout", "garbled"):
            emu.inject(kind, 0.25)
            wait_for(lambda k=kind: rig.driver.stats.faults.get(k, 0) >= 1, 2.0, kind)
            assert "Net F/T 127.0.0.1" in rig.driver.stats.message
            n = rig.driver.stats.total_exchanges
            wait_for(lambda n=n: rig.driver.stats.total_exchanges > n + 20, 3.0, "recovery")
    finally:
        rig.close()
        emu.stop()


# -- Reflex --------------------------------------------------------------------------------
def test_reflex_disconnect_holds_and_recovers():
    emu = RosbridgeEmulator().start()
    rig = Rig("reflex", f"reflex: {{host: 127.0.0.1, port: {emu.port}, io_timeout: 0.3, "
              "reconnect_period: 0.1, calibrate_on_start: true}")
    try:
        wait_for(lambda: emu.hand.commands_received > 5 and rig.driver.stats.total_exchanges > 3,
                 5.0, "rosbridge streaming")
        assert emu.hand.calibrations == 1
        np.testing.assert_allclose(emu.hand.target, [1.0, 1.0, 1.0, 0.5, 0.5])
        t_fault = time.monotonic()
        emu.inject("disconnect", 0.6)
        wait_for(lambda: rig.driver.stats.state == STATE_FAULT, 2.0, "fault reported")
        assert "rosbridge ws://127.0.0.1" in rig.driver.stats.message
        assert targets_between(emu.hand.command_log, t_fault + 0.05, t_fault + 0.6) == 0
        wait_for(lambda: targets_between(emu.hand.command_log, t_fault + 0.6, 1e12) > 3
                 and rig.driver.stats.state == STATE_OK, 5.0, "reconnected")
        # The clients the outage cut off do not reconnect on their own: roslibpy's backoff
        # starts at 1 s (+-jitter), so a client left retrying would be back within 2.5 s.
        time.sleep(2.5)
        assert emu.clients == 1
    finally:
        rig.close()
        emu.stop()
