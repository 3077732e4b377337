"""ATI F/T driver: serial F/T controller or Net F/T → ``lcmt_force_torque`` [N, N·m].

Serial: stop any stream (CR until the ``>`` prompt), send the original start-up sequence
(``CD A|B``, ``SA 16``, ``SF``, ``CF``, ``CD R``, ``CF 1``, ``SF``, ``SZ``), then ``QS``; read
through its echo and the ACK byte, then records (binary: framed and resynchronised by
:class:`~drake_fold.drivers.ati_protocol.BinaryRecordFramer`). Net F/T: send the RDT start request and read 36-byte records. A record that does not
parse, or a non-zero sensor status, is dropped and counted; three in a row (or no record for
``io_timeout``) restart the link. The reading is published only when valid, so a faulted
sensor goes quiet rather than reporting zeros; ``DRIVER_STATUS`` says why.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import lcm
import numpy as np
import serial
from drake import lcmt_force_torque

from drake_fold.config.hardware import HardwareConfig
from drake_fold.drivers import ati_protocol as ati
from drake_fold.drivers.base import DriverBase
from drake_fold.drivers.link_stats import STATE_OK

MAX_BAD_IN_A_ROW = 3
#: Bytes received since the last valid record past which a silent-of-records link is garbled,
#: not quiet (two ASCII records' worth) [bytes].
GARBLED_BYTES = 128


def wrench_message(wrench: np.ndarray, now: float) -> lcmt_force_torque:
    """``lcmt_force_torque`` of [fx fy fz tx ty tz] [N, N·m] at wall time ``now`` [s]."""
    msg = lcmt_force_torque()
    msg.timestamp = int(now * 1e6)
    msg.fx, msg.fy, msg.fz, msg.tx, msg.ty, msg.tz = (float(x) for x in wrench)
    return msg


class AtiDriver(DriverBase):
    """Bridges the F/T sensor to LCM over the configured link."""

    def __init__(self, config: HardwareConfig, lc: lcm.LCM | None = None, log=None):
        self.cfg = config.ati
        self.channel = config.channels.ft
        super().__init__("ati", self.cfg.link, lc or lcm.LCM(config.lcm_url),
                         config.channels.driver_status, log)
        self.signs = np.array(self.cfg.axis_signs, dtype=float)
        self.last_wrench: np.ndarray | None = None

    def _publish(self, counts: np.ndarray) -> None:
        w = self.signs * ati.counts_to_wrench(counts, self.cfg.counts_per_force,
                                              self.cfg.counts_per_torque)
        now = time.time()
        self.last_wrench = w
        self.lc.publish(self.channel, wrench_message(w, now).encode())
        self.stats.exchange(now)
        self.report(STATE_OK, f"streaming over {self.cfg.link}")
        self.publish_status()

    def run(self, stop: threading.Event) -> None:
        """Loop until ``stop`` is set."""
        run_once = self._serial_session if self.cfg.link == "serial" else self._netft_session
        while not stop.is_set():
            try:
                run_once(stop)
            except TimeoutError as e:
                self.fault("timeout", f"{e}; restarting in {self.cfg.reconnect_period:g} s")
            except (serial.SerialException, OSError) as e:
                self.fault("disconnect", f"{self.cfg.link}: {e}; retrying")
            except ati.AtiProtocolError as e:
                kind = "garbled" if ("garbled" in str(e) or "status" not in str(e)) \
                    else "error_status"
                self.fault(kind, f"{self.cfg.link}: {e}; restarting the stream")
            stop.wait(self.cfg.reconnect_period)

    # -- serial --------------------------------------------------------------------------
    def _read_until_prompt(self, port: serial.Serial, what: str) -> bytes:
        deadline = time.monotonic() + self.cfg.io_timeout
        buf = b""
        while time.monotonic() < deadline:
            buf += port.read(max(1, port.in_waiting))
            if buf.endswith(ati.PROMPT):
                return buf
        raise TimeoutError(f"serial {self.cfg.serial_port}: no '>' prompt after {what} within "
                           f"{self.cfg.io_timeout:g} s")

    def _read_echo(self, port: serial.Serial) -> bytes:
        """Read through the ``QS`` echo (``QS`` CR LF); returns the bytes that followed it
        (binary mode: the ACK 0x06 and the first records)."""
        deadline = time.monotonic() + self.cfg.io_timeout
        buf = b""
        while time.monotonic() < deadline:
            buf += port.read(max(1, port.in_waiting))
            i = buf.find(b"QS\r\n")
            if i >= 0:
                return buf[i + 4:]
            if len(buf) > 64:
                break
        raise ati.AtiProtocolError(f"QS not echoed (got {buf[:40]!r})")

    def _serial_session(self, stop: threading.Event) -> None:
        port = serial.serial_for_url(self.cfg.serial_port, baudrate=self.cfg.baudrate,
                                     bytesize=8, parity="N", stopbits=1, timeout=0.02)
        try:
            port.reset_input_buffer()
            port.write(b"\r")
            self._read_until_prompt(port, "CR (stop/reset)")
            for command in ati.startup_sequence(self.cfg.mode):
                port.write(ati.encode_command(command))
                self._read_until_prompt(port, command)
            port.write(ati.encode_command("QS"))
            rest = self._read_echo(port)
            self.log(f"streaming {self.cfg.mode} records from {self.cfg.serial_port}")
            splitter = ati.AsciiRecordSplitter()
            framer = ati.BinaryRecordFramer(max_jump=self.cfg.max_jump_counts,
                                            max_counts=self.cfg.max_counts)
            if self.cfg.mode == "ascii" and rest[:1] == bytes((ati.ACK,)):
                rest = rest[1:]  # the ACK after the echo
            bad = 0
            last_good, junk = time.monotonic(), 0
            while not stop.is_set():
                data = rest + port.read(max(1, port.in_waiting))
                rest = b""
                junk += len(data)
                if self.cfg.mode == "ascii":
                    dropped = splitter.dropped
                    records = splitter.feed(data)
                    parse = ati.parse_ascii_record
                    bad += splitter.dropped - dropped  # an over-long line is a bad record
                    if bad >= MAX_BAD_IN_A_ROW:
                        raise ati.AtiProtocolError(
                            f"garbled ASCII stream: {bad} bad records in a row")
                else:
                    counts, n_bad = framer.feed(data)
                    if n_bad:
                        bad += n_bad
                        if bad >= MAX_BAD_IN_A_ROW:
                            raise ati.AtiProtocolError(
                                f"{bad} bad records in a row, last: {framer.last_error}")
                    records = counts
                    parse = None
                for rec in records:
                    if parse is not None and not rec.strip():
                        continue
                    try:
                        self._publish(rec if parse is None else parse(rec))
                        bad, last_good, junk = 0, time.monotonic(), 0
                    except ati.AtiProtocolError as e:
                        bad += 1
                        if bad >= MAX_BAD_IN_A_ROW:
                            raise ati.AtiProtocolError(
                                f"{bad} bad records in a row, last: {e}") from None
                if time.monotonic() - last_good > self.cfg.io_timeout:
                    if junk > GARBLED_BYTES:  # bytes keep coming, none of them a record
                        raise ati.AtiProtocolError(
                            f"garbled stream: bytes but no valid record for "
                            f"{self.cfg.io_timeout:g} s")
                    raise TimeoutError(f"serial {self.cfg.serial_port}: no valid record for "
                                       f"{self.cfg.io_timeout:g} s")
        finally:
            with contextlib.suppress(serial.SerialException, OSError):
                port.write(b"\r")
            port.close()

    # -- Net F/T -------------------------------------------------------------------------
    def _netft_session(self, stop: threading.Event) -> None:
        where = f"Net F/T {self.cfg.host}:{self.cfg.rdt_port}"
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(self.cfg.io_timeout)
        try:
            sock.connect((self.cfg.host, self.cfg.rdt_port))
            sock.send(ati.encode_rdt_request(ati.RDT_CMD_START, 0))
            self.log(f"requested RDT streaming from {where}")
            bad = 0
            last_seq = None
            while not stop.is_set():
                try:
                    data = sock.recv(64)
                except TimeoutError:
                    raise TimeoutError(f"{where}: no RDT record for {self.cfg.io_timeout:g} s")\
                        from None
                try:
                    last_seq, _, counts = ati.decode_rdt_response(data, last_seq)
                    self._publish(counts)
                    bad = 0
                except ati.AtiProtocolError as e:
                    bad += 1
                    if bad >= MAX_BAD_IN_A_ROW:
                        raise ati.AtiProtocolError(f"{where}: {bad} bad records, last: {e}")\
                            from None
        finally:
            with contextlib.suppress(OSError):
                sock.send(ati.encode_rdt_request(ati.RDT_CMD_STOP, 0))
            sock.close()
