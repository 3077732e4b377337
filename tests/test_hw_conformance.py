"""Conformance of the drivers to the devices: emulators written from the specs and the real
captures (never from the driver's codec), and the wire bugs a shared misreading would hide.

Expected values come from the spec's layouts and the capture bytes, decoded here with
``struct`` independently of both the driver and the emulator.
"""

from __future__ import annotations

import ast
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import lcm
import numpy as np
import pytest
from conftest import TEST_DATA
from drake import lcmt_force_torque, lcmt_iiwa_command
from test_hw_faults import wait_for  # noqa: E402  (one bounded poll for every rig test)

from drake_fold.config.hardware import hardware_config_from_text
from drake_fold.drivers import ati_protocol as ati
from drake_fold.drivers.lcmtypes import lcmt_df_gripper_status
from drake_fold.drivers.registry import make_driver
from drake_fold.drivers.selftest import free_udp_port

EMULATORS = Path(__file__).resolve().parents[1] / "drake_fold" / "drivers" / "emulators"
Q0 = np.deg2rad([0.0, 35.0, 0.0, -85.0, 0.0, 60.0, 0.0])


def _driver_imports(path: Path) -> list[str]:
    """Modules under drake_fold.drivers (outside the emulators) that a file imports."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        found += [n for n in names if n.startswith("drake_fold.drivers")
                  and not n.startswith("drake_fold.drivers.emulators")]
    return found


def test_emulators_import_no_driver_code():
    files = sorted(EMULATORS.glob("*.py"))
    assert {f.name for f in files} >= {"fri_krc.py", "kvp_server.py", "ati_device.py",
                                       "rosbridge_server.py"}
    offenders = {f.name: _driver_imports(f) for f in files if _driver_imports(f)}
    assert not offenders, f"emulators import driver code: {offenders}"
    # And at run time: importing every emulator loads no driver protocol module.
    code = ("import sys, importlib\n"
            + "".join(f"importlib.import_module('drake_fold.drivers.emulators.{f.stem}')\n"
                      for f in files if f.stem != "__init__")
            + "bad = [m for m in sys.modules if m.startswith('drake_fold.drivers.') and "
              "not m.startswith('drake_fold.drivers.emulators')]\nprint(bad)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.strip()
    assert out == "[]", out


def test_the_import_check_catches_a_codec_import(tmp_path):
    bad = tmp_path / "emu.py"
    bad.write_text("from drake_fold.drivers import fri_protocol as fri\n")
    assert _driver_imports(bad) == ["drake_fold.drivers", "drake_fold.drivers.fri_protocol"]


class ArmRig:
    """The kuka driver in a thread, commanded to a constant goal over memq LCM."""

    def __init__(self, yaml_text: str, goal: np.ndarray):
        self.cfg = hardware_config_from_text(yaml_text)
        self.lc = lcm.LCM("memq://")
        self.driver = make_driver("kuka", self.cfg, self.lc, log=lambda line: None)
        self.goal = goal
        self.stop = threading.Event()
        self.publishing = threading.Event()
        self.publishing.set()
        self.threads = [threading.Thread(target=self.driver.run, args=(self.stop,), daemon=True),
                        threading.Thread(target=self._publish, daemon=True)]
        for t in self.threads:
            t.start()

    def _publish(self) -> None:
        while not self.stop.wait(0.005):
            if self.publishing.is_set():
                m = lcmt_iiwa_command()
                m.utime, m.num_joints, m.num_torques, m.joint_torque = \
                    int(time.time() * 1e6), 7, 0, []
                m.joint_position = [float(x) for x in self.goal]
                self.lc.publish(self.cfg.channels.lwr_command, m.encode())

    def close(self) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(3.0)


def test_fri_a_0p2_rad_goal_is_reached_with_the_krc_semantics():
    """The KRC commands cmdJntPos + cmdJntPosFriOffset; a driver stepping from cmdJntPos
    alone (the position before FRI) moved 0.001-0.002 rad in 2 s instead."""
    from drake_fold.drivers.emulators.fri_krc import STATE_CMD, FriKrcEmulator

    port = free_udp_port()
    goal = Q0 + 0.2
    rig = ArmRig(f"kuka: {{link: fri, fri_bind: 127.0.0.1, fri_port: {port}, "
                 "io_timeout: 0.1}", goal)
    emu = FriKrcEmulator(port, q0=Q0, cycle=0.005, start_delay=0.02).start()
    try:
        wait_for(lambda: emu.state == STATE_CMD, 5.0, "FRI command mode")
        t0 = time.monotonic()
        wait_for(lambda: np.max(np.abs(emu.joints() - goal)) < 2e-3, 2.0, "the 0.2 rad goal")
        assert time.monotonic() - t0 < 2.0
        # The KRL position stayed where friStart found the arm; FRI carried the motion.
        np.testing.assert_allclose(emu.q_krl, Q0, atol=1e-6)
        np.testing.assert_allclose(emu.fri_offset, 0.2, atol=2e-3)
        assert emu.safety_stops == 0
    finally:
        rig.close()
        emu.stop()


def test_kvp_arm_keeps_up_and_has_one_limited_step_left_when_the_link_dies():
    from drake_fold.drivers.emulators.kvp_server import KvpServerEmulator

    emu = KvpServerEmulator(q0=Q0).start()
    goal = Q0 + 0.6
    rig = ArmRig(f"kuka: {{link: kvp, host: 127.0.0.1, kvp_port: {emu.port}, kvp_period: 0.02, "
                 "io_timeout: 0.1, reconnect_period: 0.1, velocity_scale: 0.3, max_step: 0.02}",
                 goal)
    try:
        wait_for(lambda: len(emu.krc.target_log) > 5, 5.0, "KukaVarProxy streaming")
        lags = []
        for _ in range(20):  # while the arm sweeps towards the far goal
            time.sleep(0.02)
            lags.append(np.max(np.abs(emu.krc.target - emu.krc.joints())))
        # The KRL PTP (50 %) is faster than the driver's 30 %: the arm stays within a few
        # driver steps of its target, never DF_MAX_STEP (3 deg) behind.
        assert max(lags) < np.deg2rad(3.0)
        q_fault = emu.krc.joints()
        emu.inject("disconnect", 1.0)
        time.sleep(0.8)  # the watchdog (0.25 s) has braked
        drift = np.max(np.abs(emu.krc.joints() - q_fault))
        # What is left: the last target (at most one clamped step of 3 deg) plus the brake.
        assert drift <= np.deg2rad(3.0) + 1e-9
        assert emu.krc.hold_log, "the watchdog did not brake"
        wait_for(lambda: rig.driver.stats.faults.get("disconnect", 0) >= 1, 1.0, "fault")
        wait_for(lambda: emu.krc.holding is False, 3.0, "recovery")
    finally:
        rig.close()
        emu.stop()


def _capture_binary_records() -> list[tuple[int, ...]]:
    """13-byte records of the binary capture, decoded here with struct (>B6h)."""
    text = (TEST_DATA / "ati" / "ati_serial_binary_capture_repr.txt").read_text()
    reads = [ast.literal_eval(ln) for ln in text.splitlines() if ln.startswith("b")]
    out = []
    for r in reads[1:]:
        # A streamed record (the next one follows) or a single-query frame; not the one
        # read that starts inside a record and holds the query tail (line 28).
        if r[0] == 0 and b"\r\n>" not in r[:13] and (r[13:] == b"\x06\r\n>QS"
                                                      or b"\x06" not in r[13:]):
            out.append(struct.unpack(">B6h", r[:13])[1:])
    return out


def _capture_ascii_records() -> list[tuple[int, ...]]:
    text = (TEST_DATA / "ati" / "ati_serial_ascii_capture_first1000.txt").read_text()
    return [tuple(int(x) for x in ln.split(",")[1:]) for ln in text.splitlines()
            if ln.count(",") == 6]


@pytest.mark.parametrize("mode", ["binary", "ascii"])
def test_ati_serial_driver_reads_the_real_capture_through_the_emulator(mode):
    from drake_fold.drivers.emulators.ati_device import AtiSerialEmulator

    expected = _capture_binary_records() if mode == "binary" else _capture_ascii_records()
    assert len(expected) >= (170 if mode == "binary" else 990)
    emu = AtiSerialEmulator(max_chunk=29).start()
    cfg = hardware_config_from_text(f"ati: {{serial_port: {emu.port_name}, mode: {mode}, "
                                    "io_timeout: 0.5}")
    lc = lcm.LCM("memq://")
    got: list[np.ndarray] = []
    lc.subscribe(cfg.channels.ft, lambda _c, d: got.append(
        (lambda m: np.array([m.fx, m.fy, m.fz, m.tx, m.ty, m.tz]))(lcmt_force_torque.decode(d))))
    driver = make_driver("ati", cfg, lc, log=lambda line: None)
    stop = threading.Event()
    thread = threading.Thread(target=driver.run, args=(stop,), daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 6.0
        while len(got) < 60 and time.monotonic() < deadline:
            lc.handle_timeout(20)
    finally:
        stop.set()
        thread.join(3.0)
        emu.stop()
    assert len(got) >= 60, f"{len(got)} records published ({driver.stats.message})"
    counts = np.array(expected, dtype=float)
    want = np.hstack([counts[:, :3] / 20.0, counts[:, 3:] / 333.33])
    # 60 consecutive records of the capture, in order: the driver may join the stream a few
    # records late (the emulator streams from its start; on a loaded host the driver's first
    # read can come after it), never skip or reorder one once it has joined.
    first = np.flatnonzero(np.all(np.abs(want - got[0]) <= 1e-9, axis=1))
    assert first.size and first[0] <= 30, (got[0], want[:3])
    k = int(first[0])
    np.testing.assert_allclose(np.array(got[:60]), want[k:k + 60], atol=1e-9)
    assert driver.stats.faults == {}


def test_binary_framer_resynchronises_after_garbage_at_any_chunking():
    records = [struct.pack(">B6h", 0, *r) for r in _capture_binary_records()]
    rng = np.random.default_rng(7)
    stream = b"QS\r\n\x06"
    clean_after_burst = []
    for k in range(0, len(records), 20):
        stream += b"".join(records[k:k + 20])
        if k + 20 < len(records):
            stream += rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8).tobytes()
            clean_after_burst.append(k + 20)
    framer = ati.BinaryRecordFramer()
    out = []
    i = 0
    while i < len(stream):
        n = int(rng.integers(1, 50))
        got, _ = framer.feed(stream[i:i + n])
        out += [tuple(int(x) for x in c) for c in got]
        i += n
    capture = _capture_binary_records()
    # Nothing but real records comes out, in order, and at most the record right after each
    # burst is lost.
    assert all(r in capture for r in out)
    it = iter(capture)
    assert all(r in it for r in out), "records out of order"  # a subsequence of the capture
    assert len(out) >= len(capture) - len(clean_after_burst) - 1
    assert framer.resyncs >= 1 and framer.dropped_bytes > 0


def test_binary_framer_counts_error_status_records_on_their_boundary():
    records = [struct.pack(">B6h", 0, *r) for r in _capture_binary_records()[:30]]
    errors = [bytes((8,)) + r[1:] for r in records[10:15]]
    framer = ati.BinaryRecordFramer()
    out, bad = framer.feed(b"QS\r\n\x06" + b"".join(records[:10] + errors + records[15:]))
    assert framer.error_records == 5 and bad >= 5
    assert len(out) >= 24


def test_reflex_driver_uses_the_configured_types_and_reports_no_tactile_flags():
    from drake_fold.drivers.emulators.rosbridge_server import RosbridgeEmulator

    emu = RosbridgeEmulator().start()
    cfg = hardware_config_from_text(f"reflex: {{host: 127.0.0.1, port: {emu.port}, "
                                    "io_timeout: 0.5}")
    lc = lcm.LCM("memq://")
    got = []
    lc.subscribe(cfg.channels.gripper_status,
                 lambda _c, d: got.append(lcmt_df_gripper_status.decode(d)))
    driver = make_driver("reflex", cfg, lc, log=lambda line: None)
    stop = threading.Event()
    thread = threading.Thread(target=driver.run, args=(stop,), daemon=True)
    thread.start()
    try:  # the driver's own LCM thread delivers its status messages to ``got``
        wait_for(lambda: len(got) >= 3, 5.0, "gripper status")
    finally:
        stop.set()
        thread.join(3.0)
        emu.stop()
    assert emu.types["/reflex_one/hand_state"] == "reflex_msgs/Hand"
    # The Reflex One's driver leaves contact unset: reported as "not tactile", never as
    # "no contact".
    assert not any(m.tactile_reported for m in got)
