"""ATI F/T wire formats: the serial F/T controller and Net F/T RDT (pure functions).

Serial (hardware-protocols.md §3): ASCII commands ending in CR; the controller echoes,
answers and prints a ``>`` prompt. ASCII records ``err, Fx, Fy, Fz, Tx, Ty, Tz`` in counts
ending CR LF (err 0 = ok); binary records are one status byte and six big-endian int16
counts (13 bytes). Net F/T RDT over UDP (big-endian): 8-byte request, 36-byte response.
Counts → SI by counts-per-force [counts/N] and counts-per-torque [counts/N·m] of the sensor's
calibration (never hard-coded here).
"""

from __future__ import annotations

import re
import struct

import numpy as np

#: The original cell's start-up sequence for ASCII output (then ``QS`` starts streaming).
STARTUP_ASCII = ("CD A", "SA 16", "SF", "CF", "CD R", "CF 1", "SF", "SZ")
#: The same for binary output.
STARTUP_BINARY = ("CD B", "SA 16", "SF", "CF", "CD R", "CF 1", "SF", "SZ")
PROMPT = b">"
BINARY_RECORD_SIZE = 13

RDT_PORT = 49152
RDT_HEADER = 0x1234
RDT_CMD_STOP = 0
RDT_CMD_START = 2
RDT_REQUEST = struct.Struct(">HHI")
RDT_RESPONSE = struct.Struct(">III6i")

_ASCII_RECORD = re.compile(r"^\s*(-?\d+)\s*(?:,\s*-?\d+\s*){6}$")


class AtiProtocolError(ValueError):
    """A record or packet is malformed, or the sensor reports an error status."""


def encode_command(command: str) -> bytes:
    """Bytes of one serial command (ASCII, CR-terminated)."""
    if not command.isascii() or "\r" in command or "\n" in command:
        raise AtiProtocolError(f"bad serial command {command!r}")
    return command.encode("ascii") + b"\r"


def startup_sequence(mode: str) -> tuple[str, ...]:
    """Serial commands sent before ``QS`` for ``mode`` 'ascii' or 'binary'."""
    if mode == "ascii":
        return STARTUP_ASCII
    if mode == "binary":
        return STARTUP_BINARY
    raise AtiProtocolError(f"unknown serial output mode {mode!r} (ascii or binary)")


def counts_to_wrench(counts: np.ndarray, counts_per_force: float,
                     counts_per_torque: float) -> np.ndarray:
    """[fx fy fz tx ty tz] in N and N·m from six counts."""
    if not (counts_per_force > 0 and counts_per_torque > 0):
        raise AtiProtocolError("counts per force and per torque must be > 0")
    c = np.asarray(counts, dtype=float).reshape(6)
    return np.concatenate([c[:3] / counts_per_force, c[3:] / counts_per_torque])


def wrench_to_counts(wrench: np.ndarray, counts_per_force: float,
                     counts_per_torque: float) -> np.ndarray:
    """Six integer counts of a wrench [N, N·m] (the emulator side)."""
    w = np.asarray(wrench, dtype=float).reshape(6)
    return np.round(np.concatenate([w[:3] * counts_per_force,
                                    w[3:] * counts_per_torque])).astype(int)


def parse_ascii_record(line: bytes) -> np.ndarray:
    """Six counts from one ASCII record (with or without its CR LF).

    Raises:
        AtiProtocolError: not seven integers, or a non-zero error status.
    """
    try:
        text = line.decode("ascii").strip("\r\n")
    except UnicodeDecodeError:
        raise AtiProtocolError(f"ASCII record is not ASCII: {line[:50]!r}") from None
    if not _ASCII_RECORD.match(text):
        raise AtiProtocolError(f"not an ASCII F/T record: {text[:60]!r}")
    fields = [int(f) for f in text.split(",")]
    if fields[0] != 0:
        raise AtiProtocolError(f"sensor error status {fields[0]} in record {text[:60]!r}")
    return np.array(fields[1:], dtype=int)


def encode_ascii_record(counts: np.ndarray, status: int = 0) -> bytes:
    """One ASCII record in the controller's fixed-width layout (the emulator side)."""
    c = [int(x) for x in np.asarray(counts).reshape(6)]
    return (", ".join(f"{v:6d}" for v in [status, *c]) + "\r\n").encode("ascii")


def parse_binary_record(data: bytes) -> np.ndarray:
    """Six counts from one 13-byte binary record (status byte, 6 × big-endian int16)."""
    if len(data) != BINARY_RECORD_SIZE:
        raise AtiProtocolError(f"binary record of {len(data)} bytes, expected 13")
    if data[0] != 0:
        raise AtiProtocolError(f"sensor error status 0x{data[0]:02x} in binary record")
    return np.array(struct.unpack(">6h", data[1:]), dtype=int)


def encode_binary_record(counts: np.ndarray, status: int = 0) -> bytes:
    """One binary record (the emulator side); counts must fit int16."""
    c = [int(x) for x in np.asarray(counts).reshape(6)]
    if any(not -32768 <= v <= 32767 for v in c):
        raise AtiProtocolError(f"counts {c} do not fit int16")
    return bytes((status,)) + struct.pack(">6h", *c)


def encode_rdt_request(command: int, sample_count: int = 0) -> bytes:
    """8-byte RDT request (command 2 = start streaming, 0 = stop; count 0 = infinite)."""
    if command not in (RDT_CMD_STOP, RDT_CMD_START):
        raise AtiProtocolError(f"unsupported RDT command {command}")
    return RDT_REQUEST.pack(RDT_HEADER, command, sample_count)


def decode_rdt_request(data: bytes) -> tuple[int, int]:
    """(command, sample_count) of an RDT request (the Net F/T side)."""
    if len(data) != RDT_REQUEST.size:
        raise AtiProtocolError(f"RDT request of {len(data)} bytes, expected 8")
    header, command, count = RDT_REQUEST.unpack(data)
    if header != RDT_HEADER:
        raise AtiProtocolError(f"RDT request header 0x{header:04x} != 0x1234")
    return command, count


def encode_rdt_response(rdt_seq: int, ft_seq: int, status: int, counts: np.ndarray) -> bytes:
    """36-byte RDT record (the Net F/T side)."""
    return RDT_RESPONSE.pack(rdt_seq & 0xFFFFFFFF, ft_seq & 0xFFFFFFFF, status,
                             *[int(x) for x in np.asarray(counts).reshape(6)])


def decode_rdt_response(data: bytes, previous_seq: int | None = None
                        ) -> tuple[int, int, np.ndarray]:
    """(rdt_sequence, ft_sequence, counts) of an RDT record.

    Args:
        data: the 36-byte datagram.
        previous_seq: the last accepted rdt_sequence; a record that does not move it forward
            by 1..100000 (lost datagrams skip a few) is garbled.

    Raises:
        AtiProtocolError: wrong size, implausible sequence ("garbled"), non-zero status.
    """
    if len(data) != RDT_RESPONSE.size:
        raise AtiProtocolError(f"RDT record of {len(data)} bytes, expected 36")
    rdt_seq, ft_seq, status, *counts = RDT_RESPONSE.unpack(data)
    if previous_seq is not None and not 0 < (rdt_seq - previous_seq) % 2**32 <= 100000:
        raise AtiProtocolError(f"garbled RDT record: sequence {rdt_seq} after {previous_seq}")
    if status != 0:
        raise AtiProtocolError(f"Net F/T status word 0x{status:08x} reports an error")
    return rdt_seq, ft_seq, np.array(counts, dtype=int)


class AsciiRecordSplitter:
    """Splits a serial byte stream into CR LF-terminated ASCII lines (a thin buffer).

    ``feed`` returns complete lines; a partial line waits for its end. Lines longer than
    ``max_line`` bytes are dropped as garbled (counted in ``dropped``).
    """

    def __init__(self, max_line: int = 120):
        self._buffer = b""
        self.max_line = max_line
        self.dropped = 0

    def feed(self, data: bytes) -> list[bytes]:
        self._buffer += data
        *lines, self._buffer = self._buffer.split(b"\n")
        if len(self._buffer) > self.max_line:
            self._buffer = b""
            self.dropped += 1
        out = []
        for line in lines:
            if len(line) > self.max_line:
                self.dropped += 1
                continue
            out.append(line.rstrip(b"\r"))
        return out
