"""KukaVarProxy (OpenShowVar) wire format and the LWR IV+ axis mapping: pure functions.

Request (big-endian): ``id u16 · N u16 · mode u8 · L u16 · name[L] [· V u16 · value[V]]`` where
N counts the bytes after the first four. Reply: ``id u16 · N u16 · mode u8 · V u16 · value[V] ·
0x00 0x01 · status u8`` (see hardware-protocols.md §1). Values are KRL literals in ASCII;
angles in degrees.

The LWR IV+ on a KRC2 is a six-axis controller plus one external axis: physical joint 3 is
``E1``, so physical joints (q1..q7) map to ``A1=q1, A2=q2, A3=q4, A4=q5, A5=q6, A6=q7, E1=q3``.
"""

from __future__ import annotations

import dataclasses
import math
import re
import struct

import numpy as np

MODE_READ = 0
MODE_WRITE = 1

#: Largest request/reply we accept [bytes] (variable names and E6AXIS literals are short).
MAX_MESSAGE = 4096

#: KRL axis names in the order of physical LWR joints q1..q7.
AXIS_OF_JOINT = ("A1", "A2", "E1", "A3", "A4", "A5", "A6")


class KvpProtocolError(ValueError):
    """A KukaVarProxy message is malformed, or its value is empty or unparsable."""


@dataclasses.dataclass(frozen=True)
class KvpRequest:
    """One decoded request."""

    msg_id: int
    mode: int
    name: str
    value: str | None = None


@dataclasses.dataclass(frozen=True)
class KvpReply:
    """One decoded reply (``ok`` is the status byte == 1)."""

    msg_id: int
    mode: int
    value: str
    ok: bool


def _ascii(b: bytes, what: str) -> str:
    try:
        s = b.decode("ascii")
    except UnicodeDecodeError:
        raise KvpProtocolError(f"{what} is not ASCII: {b[:40]!r}") from None
    if any(ord(c) < 32 for c in s):
        raise KvpProtocolError(f"{what} holds control characters: {s[:40]!r}")
    return s


def encode_request(msg_id: int, mode: int, name: str, value: str | None = None) -> bytes:
    """Bytes of a read (``value=None``) or write request."""
    if not 0 <= msg_id <= 0xFFFF:
        raise KvpProtocolError(f"message id {msg_id} outside 0..65535")
    if mode not in (MODE_READ, MODE_WRITE):
        raise KvpProtocolError(f"mode {mode} is neither read (0) nor write (1)")
    if (mode == MODE_WRITE) != (value is not None):
        raise KvpProtocolError("a write needs a value and a read must not have one")
    nb = name.encode("ascii")
    body = struct.pack(">BH", mode, len(nb)) + nb
    if value is not None:
        vb = value.encode("ascii")
        body += struct.pack(">H", len(vb)) + vb
    if len(body) + 4 > MAX_MESSAGE:
        raise KvpProtocolError(f"request of {len(body) + 4} bytes exceeds {MAX_MESSAGE}")
    return struct.pack(">HH", msg_id, len(body)) + body


def message_length(header: bytes) -> int:
    """Total length [bytes] of a request or reply from its first 4 bytes."""
    if len(header) < 4:
        raise KvpProtocolError(f"header needs 4 bytes, got {len(header)}")
    (n,) = struct.unpack(">H", header[2:4])
    if n + 4 > MAX_MESSAGE:
        raise KvpProtocolError(f"announced length {n} exceeds {MAX_MESSAGE - 4}")
    return n + 4


def decode_request(data: bytes) -> KvpRequest:
    """Parse one whole request (the server side)."""
    total = message_length(data)
    if len(data) != total:
        raise KvpProtocolError(f"request length {len(data)} != announced {total}")
    msg_id, _, mode, nlen = struct.unpack(">HHBH", data[:7])
    if mode not in (MODE_READ, MODE_WRITE):
        raise KvpProtocolError(f"unknown mode {mode}")
    if 7 + nlen > total or nlen == 0:
        raise KvpProtocolError(f"variable-name length {nlen} does not fit")
    name = _ascii(data[7:7 + nlen], "variable name")
    rest = data[7 + nlen:]
    if mode == MODE_READ:
        if rest:
            raise KvpProtocolError(f"{len(rest)} trailing bytes after a read request")
        return KvpRequest(msg_id, mode, name)
    if len(rest) < 2:
        raise KvpProtocolError("write request without a value length")
    (vlen,) = struct.unpack(">H", rest[:2])
    if len(rest) != 2 + vlen:
        raise KvpProtocolError(f"value length {vlen} does not match {len(rest) - 2} bytes")
    return KvpRequest(msg_id, mode, name, _ascii(rest[2:], "value"))


def encode_reply(msg_id: int, mode: int, value: str, ok: bool = True) -> bytes:
    """Bytes of a reply (the server side)."""
    vb = value.encode("ascii")
    body = struct.pack(">BH", mode, len(vb)) + vb + bytes((0, 1, 1 if ok else 0))
    return struct.pack(">HH", msg_id, len(body)) + body


def decode_reply(data: bytes, expect_id: int | None = None) -> KvpReply:
    """Parse one whole reply; checks the id, the tail and the status byte's range."""
    total = message_length(data)
    if len(data) != total:
        raise KvpProtocolError(f"reply length {len(data)} != announced {total}")
    if total < 10:
        raise KvpProtocolError(f"reply of {total} bytes is too short")
    msg_id, _, mode, vlen = struct.unpack(">HHBH", data[:7])
    if expect_id is not None and msg_id != expect_id:
        raise KvpProtocolError(f"reply id {msg_id} does not echo request id {expect_id}")
    if mode not in (MODE_READ, MODE_WRITE):
        raise KvpProtocolError(f"unknown mode {mode} in reply")
    if 7 + vlen + 3 != total:
        raise KvpProtocolError(f"value length {vlen} does not match reply length {total}")
    tail = data[7 + vlen:]
    if tail[:2] != b"\x00\x01" or tail[2] not in (0, 1):
        raise KvpProtocolError(f"bad reply tail {tail!r}")
    return KvpReply(msg_id, mode, _ascii(data[7:7 + vlen], "value"), tail[2] == 1)


def reply_value(reply: KvpReply, name: str) -> str:
    """The value of a successful reply; an empty value (unknown variable) is an error."""
    if not reply.ok:
        raise KvpProtocolError(f"KukaVarProxy reports failure for {name}")
    if reply.value.strip() == "":
        raise KvpProtocolError(
            f"KukaVarProxy returned an empty value for {name} (unknown variable? "
            "is it declared in $config.dat?)")
    return reply.value


_AXIS_RE = re.compile(r"\b([AE][1-6])\s+([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)")


def format_e6axis(axes_deg: dict[str, float]) -> str:
    """KRL E6AXIS literal from axis values [deg] (A1..A6, E1; E2..E6 written as 0)."""
    parts = []
    for name in ("A1", "A2", "A3", "A4", "A5", "A6", "E1", "E2", "E3", "E4", "E5", "E6"):
        v = float(axes_deg.get(name, 0.0))
        if not math.isfinite(v):
            raise KvpProtocolError(f"axis {name} is not finite: {v}")
        parts.append(f"{name} {v:.4f}")
    return "{E6AXIS: " + ", ".join(parts) + "}"


def parse_axes(value: str) -> dict[str, float]:
    """Axis values [deg] of a KRL E6AXIS/AXIS literal such as ``$AXIS_ACT``'s reply.

    Raises:
        KvpProtocolError: not an axis structure, or A1..A6/E1 missing or not finite.
    """
    v = value.strip()
    if not (v.startswith("{") and v.endswith("}")) or "AXIS" not in v[:12].upper():
        raise KvpProtocolError(f"not an AXIS/E6AXIS literal: {value[:60]!r}")
    axes = {m.group(1): float(m.group(2)) for m in _AXIS_RE.finditer(v)}
    missing = [a for a in AXIS_OF_JOINT if a not in axes]
    if missing:
        raise KvpProtocolError(f"axis literal lacks {missing}: {value[:60]!r}")
    if not all(math.isfinite(x) for x in axes.values()):
        raise KvpProtocolError(f"axis literal has non-finite values: {value[:60]!r}")
    return axes


def joints_to_axes(q: np.ndarray) -> dict[str, float]:
    """KRL axes [deg] of physical LWR joints q1..q7 [rad] (joint 3 is E1)."""
    q = np.asarray(q, dtype=float).reshape(7)
    if not np.all(np.isfinite(q)):
        raise KvpProtocolError(f"joint vector is not finite: {q}")
    return {name: float(np.rad2deg(qi)) for name, qi in zip(AXIS_OF_JOINT, q, strict=True)}


def axes_to_joints(axes: dict[str, float]) -> np.ndarray:
    """Physical LWR joints q1..q7 [rad] from KRL axes [deg]."""
    return np.deg2rad([axes[name] for name in AXIS_OF_JOINT])


def format_int(value: int) -> str:
    """KRL INT literal."""
    return str(int(value))


def parse_int(value: str) -> int:
    """Parse a KRL INT reply."""
    try:
        return int(value.strip())
    except ValueError:
        raise KvpProtocolError(f"not an INT: {value[:40]!r}") from None
