"""ATI F/T emulators: a serial F/T controller on a pseudo-terminal, and a Net F/T RDT responder.

The serial controller echoes each CR-terminated command, answers and prints the ``>``
prompt; ``QS`` streams records (ASCII or binary after ``CD A``/``CD B``) at the rate the baud
rate allows, until a CR arrives. The driver opens ``.port_name`` (``/dev/pts/N``) with pyserial.
The RDT responder answers the 8-byte start request on 127.0.0.1 with 36-byte records.

The reading is ``wrench_fn(t)`` [N, N·m] (default: a 5 N tool weight along −z plus a small
slow oscillation), quantised by the sensor's counts per unit.

Faults (serial): ``timeout`` (no output), ``garbled`` (junk bytes instead of records),
``disconnect`` (ignore input and stay silent), ``error_status`` (records with status ≠ 0).
Faults (RDT): ``timeout``, ``garbled``, ``error_status``.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import threading
import time
import tty
from collections.abc import Callable

import numpy as np

from drake_fold.drivers import ati_protocol as ati
from drake_fold.drivers.emulators.faults import LOOPBACK, FaultSwitch

SERIAL_FAULTS = ("timeout", "garbled", "disconnect", "error_status")
RDT_FAULTS = ("timeout", "garbled", "error_status")


def default_wrench(t: float) -> np.ndarray:
    """A hanging 5 N tool with a slow ±0.5 N oscillation [N, N·m]."""
    return np.array([0.2, -0.1, -5.0 + 0.5 * np.sin(2 * np.pi * 0.5 * t), 0.01, -0.02, 0.0])


class AtiSerialEmulator:
    """The serial F/T controller behind a pty.

    Args:
        counts_per_force, counts_per_torque: the emulated calibration [counts/N, counts/N·m].
        baudrate: limits the record rate like the real 8N1 line [bit/s].
        wrench_fn: reading as a function of time [s] → 6 values.
    """

    def __init__(self, counts_per_force: float = 20.0, counts_per_torque: float = 333.33,
                 baudrate: int = 38400, wrench_fn: Callable[[float], np.ndarray] = default_wrench):
        self.cpf, self.cpt, self.baudrate, self.wrench_fn = (counts_per_force, counts_per_torque,
                                                            baudrate, wrench_fn)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port_name = os.ttyname(self._slave)
        self.faults = FaultSwitch(SERIAL_FAULTS)
        self.binary = False
        self.streaming = False
        self.commands: list[str] = []
        self.records_sent = 0
        self._stop = threading.Event()
        self._rng = np.random.default_rng(2)
        self._t0 = time.monotonic()

    def inject(self, kind: str, duration: float) -> None:
        self.faults.inject(kind, duration)

    def start(self) -> AtiSerialEmulator:
        threading.Thread(target=self._loop, daemon=True, name="ati-serial").start()
        return self

    def stop(self) -> None:
        self._stop.set()

    def _write(self, data: bytes) -> None:
        with contextlib.suppress(OSError):
            os.write(self._master, data)

    def _record(self) -> bytes:
        counts = ati.wrench_to_counts(self.wrench_fn(time.monotonic() - self._t0), self.cpf,
                                      self.cpt)
        status = 8 if self.faults.active("error_status") else 0
        if self.binary:
            return ati.encode_binary_record(np.clip(counts, -32768, 32767), status)
        return ati.encode_ascii_record(counts, status)

    def _answer(self, command: str) -> None:
        self.commands.append(command)
        reply = ""
        if command == "CD A":
            self.binary = False
        elif command == "CD B":
            self.binary = True
        elif command == "SF":
            reply = "SF 7812"
        elif command.startswith("CF"):
            reply = "CF 1" if command == "CF 1" else "CF 0"
        if command == "QS":
            self._write(b"QS\r\n")
            self.streaming = True
            return
        self._write(command.encode() + b"\r\n" + (reply.encode() + b"\r\n" if reply else b"")
                    + ati.PROMPT)

    def _loop(self) -> None:
        line = b""
        next_record = time.monotonic()
        while not self._stop.is_set():
            record_len = ati.BINARY_RECORD_SIZE if self.binary else 45
            period = record_len * 10.0 / self.baudrate
            timeout = max(0.0, next_record - time.monotonic()) if self.streaming else 0.05
            ready, _, _ = select.select([self._master], [], [], timeout)
            if ready:
                try:
                    data = os.read(self._master, 256)
                except OSError:
                    return
                if self.faults.active("disconnect"):
                    continue
                for b in data:
                    if b == 13:
                        if self.streaming:
                            self.streaming = False
                            self._write(b"\r\n" + ati.PROMPT)
                        elif line.strip():
                            self._answer(line.decode("ascii", "replace").strip())
                        else:
                            self._write(b"\r\n" + ati.PROMPT)
                        line = b""
                    elif b != 10:
                        line += bytes((b,))
            now = time.monotonic()
            if self.streaming and now >= next_record:
                next_record = max(next_record + period, now - period)
                if self.faults.active("timeout") or self.faults.active("disconnect"):
                    continue
                if self.faults.active("garbled"):
                    self._write(self._rng.integers(0, 256, record_len, dtype=np.uint8).tobytes())
                else:
                    self._write(self._record())
                    self.records_sent += 1


class RdtResponder:
    """Net F/T RDT server on 127.0.0.1 streaming at ``rate`` [Hz] to whoever sent ``start``."""

    def __init__(self, counts_per_force: float = 1000000.0, counts_per_torque: float = 1000000.0,
                 rate: float = 1000.0, wrench_fn: Callable[[float], np.ndarray] = default_wrench,
                 port: int = 0):
        self.cpf, self.cpt, self.rate, self.wrench_fn = (counts_per_force, counts_per_torque,
                                                        rate, wrench_fn)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((LOOPBACK, port))
        self._sock.setblocking(False)
        self.port = self._sock.getsockname()[1]
        self.faults = FaultSwitch(RDT_FAULTS)
        self.client: tuple[str, int] | None = None
        self.records_sent = 0
        self._stop = threading.Event()
        self._rng = np.random.default_rng(3)

    def inject(self, kind: str, duration: float) -> None:
        self.faults.inject(kind, duration)

    def start(self) -> RdtResponder:
        threading.Thread(target=self._loop, daemon=True, name="rdt").start()
        return self

    def stop(self) -> None:
        self._stop.set()

    def _loop(self) -> None:
        t0 = next_t = time.monotonic()
        rdt_seq = 0
        while not self._stop.is_set():
            try:
                data, addr = self._sock.recvfrom(64)
                cmd, _ = ati.decode_rdt_request(data)
                self.client = addr if cmd == ati.RDT_CMD_START else None
            except (BlockingIOError, ati.AtiProtocolError):
                pass
            now = time.monotonic()
            if self.client is not None and not self.faults.active("timeout"):
                rdt_seq += 1
                if self.faults.active("garbled"):
                    out = self._rng.integers(0, 256, 36, dtype=np.uint8).tobytes()
                else:
                    counts = ati.wrench_to_counts(self.wrench_fn(now - t0), self.cpf, self.cpt)
                    status = 0x80000000 if self.faults.active("error_status") else 0
                    out = ati.encode_rdt_response(rdt_seq, rdt_seq, status, counts)
                try:
                    self._sock.sendto(out, self.client)
                    self.records_sent += 1
                except OSError:
                    pass
            next_t += 1.0 / self.rate
            time.sleep(max(0.0, next_t - time.monotonic()))
        self._sock.close()
