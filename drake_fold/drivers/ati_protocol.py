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


#: The controller's acknowledge byte: after the ``QS`` echo (``QS`` CR LF) and before the first
#: record (the seed cell's binary capture, seed_cell/ati_serial_binary_capture_repr.txt).
ACK = 0x06


class BinaryRecordFramer:
    """Cuts a binary ``QS`` stream into 13-byte records and re-finds their boundaries.

    The stream after ``QS`` is the echo ``QS`` CR LF, the ACK byte 0x06, then records back to
    back (status byte, six big-endian int16), with no delimiter. The framer drops everything
    up to and including the first ACK, then cuts records. A record whose status byte is not 0,
    whose counts exceed ``max_counts``, or which jumps by more than ``max_jump`` counts from
    the last good record is suspect: if it and the next ``confirm`` records at the same
    boundary read plausible, continuous counts (whatever their status), it is a real record (an error status is dropped and counted in ``error_records``; a
    genuine jump is kept); otherwise the boundary is lost and the framer moves to the nearest
    offset where ``confirm`` good records follow each other (dropped bytes counted). After
    ``forget_after`` dropped bytes in a row the last good record no longer anchors the search.

    Args:
        max_jump: largest plausible change of any axis between two records [counts].
        max_counts: largest plausible |count| on any axis (beyond the sensor's range) [counts].
        confirm: good records needed to accept a boundary.
        synced: start already past the ACK (default False: wait for it).
    """

    def __init__(self, max_jump: int = 2000, max_counts: int = 8000, confirm: int = 3,
                 forget_after: int = 8 * BINARY_RECORD_SIZE, synced: bool = False):
        self.max_jump, self.max_counts, self.confirm = max_jump, max_counts, confirm
        self.forget_after = forget_after
        self.synced = synced
        self._buf = b""
        self._last: np.ndarray | None = None
        self._dropped_in_a_row = 0
        self.dropped_bytes = 0
        self.resyncs = 0
        self.error_records = 0
        self.last_error = ""

    @staticmethod
    def _counts(rec: bytes) -> np.ndarray:
        return np.array(struct.unpack(">6h", rec[1:BINARY_RECORD_SIZE]), dtype=int)

    def _plausible(self, rec: bytes, previous: np.ndarray | None,
                   any_status: bool = False) -> bool:
        if rec[0] != 0 and not any_status:
            return False
        c = self._counts(rec)
        if np.any(np.abs(c) > self.max_counts):
            return False
        return previous is None or bool(np.all(np.abs(c - previous) <= self.max_jump))

    def _run_fits(self, start: int, anchor: np.ndarray | None, any_status: bool = False) -> bool:
        """``confirm`` plausible, mutually continuous records from ``start`` in the buffer
        (``any_status``: whatever their status byte, as during a sensor error)."""
        prev = anchor
        for i in range(self.confirm):
            rec = self._buf[start + i * BINARY_RECORD_SIZE:start + (i + 1) * BINARY_RECORD_SIZE]
            if len(rec) < BINARY_RECORD_SIZE or not self._plausible(rec, prev, any_status):
                return False
            prev = self._counts(rec)
        return True

    def _drop(self, n: int, why: str) -> None:
        self._buf = self._buf[n:]
        self.dropped_bytes += n
        self._dropped_in_a_row += n
        self.last_error = why
        if self._dropped_in_a_row >= self.forget_after:
            self._last = None

    def feed(self, data: bytes) -> tuple[list[np.ndarray], int]:
        """(good records' counts, bad events) after appending ``data``.

        A bad event is an error-status record or a lost boundary (garbage dropped).
        """
        self._buf += data
        out: list[np.ndarray] = []
        bad = 0
        window = (self.confirm + 1) * BINARY_RECORD_SIZE + BINARY_RECORD_SIZE
        while True:
            if not self.synced:
                i = self._buf.find(bytes((ACK,)))
                if i < 0:
                    self._buf = self._buf[-64:]  # the echo is short; keep a tail only
                    break
                self._buf = self._buf[i + 1:]
                self.synced = True
                continue
            if len(self._buf) < BINARY_RECORD_SIZE:
                break
            rec = self._buf[:BINARY_RECORD_SIZE]
            if self._plausible(rec, self._last):
                out.append(self._counts(rec))
                self._last = out[-1]
                self._dropped_in_a_row = 0
                self._buf = self._buf[BINARY_RECORD_SIZE:]
                continue
            if len(self._buf) < window:
                break  # judge the boundary once enough bytes have come
            if self._run_fits(BINARY_RECORD_SIZE, self._counts(rec), any_status=True) and \
                    self._plausible(rec, None, any_status=True):
                # The boundary holds: a real record with an error status, or a real jump.
                if rec[0] != 0:
                    self.error_records += 1
                    bad += 1
                    self.last_error = f"sensor error status 0x{rec[0]:02x} in binary record"
                elif not np.any(np.abs(self._counts(rec)) > self.max_counts):
                    out.append(self._counts(rec))
                    self._last = out[-1]
                else:
                    bad += 1
                    self.last_error = "binary record beyond the sensor's range"
                self._buf = self._buf[BINARY_RECORD_SIZE:]
                continue
            shift = next((k for k in range(1, BINARY_RECORD_SIZE)
                          if self._run_fits(k, self._last)), BINARY_RECORD_SIZE)
            self.resyncs += 1
            bad += 1
            self._drop(shift, f"garbled binary stream: record boundary lost, dropped {shift} "
                              "bytes to resynchronise")
        return out, bad
