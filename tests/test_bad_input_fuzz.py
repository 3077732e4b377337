"""Fuzzed device bytes and LCM messages through the drivers' parsers (hypothesis, fixed budget).

Contract: every parser either returns a value whose joint/force numbers are finite, or raises
its own error type (``*ProtocolError`` / ``KinectFormatError``, all ValueErrors) — never any
other exception, so a garbled packet can neither crash a driver nor reach the robot.
"""

from __future__ import annotations

import contextlib
import json
import struct

import lcm
import numpy as np
import pytest
from drake import lcmt_force_torque, lcmt_iiwa_command, lcmt_iiwa_status
from hypothesis import given, settings
from hypothesis import strategies as st

from drake_fold.drivers import ati_protocol as ati
from drake_fold.drivers import fri_protocol as fri
from drake_fold.drivers import kvp_protocol as kvp
from drake_fold.drivers import reflex_protocol as reflex
from drake_fold.drivers.base import LatestMessage, LcmPump
from drake_fold.drivers.kinect_protocol import KinectFormatError, lcm_to_body_frame
from drake_fold.drivers.kuka_driver import command_positions
from drake_fold.drivers.lcmtypes import (
    lcmt_df_driver_status,
    lcmt_df_gripper_command,
    lcmt_df_gripper_status,
    lcmt_df_kinect_bodies,
)

FUZZ = settings(max_examples=300, derandomize=True, deadline=None)
LCM_TYPES = (lcmt_df_kinect_bodies, lcmt_df_gripper_command, lcmt_df_gripper_status,
             lcmt_df_driver_status, lcmt_iiwa_command, lcmt_iiwa_status, lcmt_force_torque)
#: What LcmPump's handler drops (a message that does not decode).
LCM_DECODE_ERRORS = (ValueError, KeyError, IndexError, struct.error)


def _finite(*arrays) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)


# ---- KukaVarProxy -------------------------------------------------------------------------

@FUZZ
@given(st.binary(max_size=200), st.one_of(st.none(), st.integers(0, 65535)))
def test_kvp_reply_bytes(data, expect_id):
    try:
        reply = kvp.decode_reply(data, expect_id)
    except kvp.KvpProtocolError:
        return
    assert isinstance(reply.value, str)


@FUZZ
@given(st.integers(0, 65535), st.integers(0, 1), st.binary(max_size=80))
def test_kvp_reply_with_valid_frame_and_garbled_value(msg_id, mode, value):
    """A well-framed reply whose value bytes are hostile."""
    body = struct.pack(">HB", msg_id, mode) + struct.pack(">H", len(value)) + value + b"\x00\x01\x01"
    data = struct.pack(">HH", msg_id, len(body) - 2) + body[2:]
    try:
        reply = kvp.decode_reply(data)
        axes = kvp.parse_axes(kvp.reply_value(reply, "$AXIS_ACT"))
    except kvp.KvpProtocolError:
        return
    assert _finite(list(axes.values()))


@FUZZ
@given(st.binary(max_size=200))
def test_kvp_request_and_header_bytes(data):
    for parse in (kvp.decode_request, kvp.message_length):
        with contextlib.suppress(kvp.KvpProtocolError):
            parse(data)


@FUZZ
@given(st.text(max_size=120))
def test_kvp_axis_and_int_literals(text):
    try:
        axes = kvp.parse_axes(text)
        assert _finite(list(axes.values()))
        assert _finite(kvp.axes_to_joints(axes))
    except kvp.KvpProtocolError:
        pass
    with contextlib.suppress(kvp.KvpProtocolError):
        assert isinstance(kvp.parse_int(text), int)


@FUZZ
@given(st.lists(st.sampled_from(["A1", "A2", "A3", "A4", "A5", "A6", "E1", "A7", "X"]),
                max_size=9),
       st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                          st.sampled_from(["nan", "inf", "1e999", "-", "0x10", ""])),
                min_size=9, max_size=9))
def test_kvp_axis_literal_structured(names, values):
    text = "{E6AXIS: " + ", ".join(f"{n} {v}" for n, v in zip(names, values, strict=False)) + "}"
    try:
        axes = kvp.parse_axes(text)
    except kvp.KvpProtocolError:
        return
    assert _finite(list(axes.values()))


# ---- FRI ----------------------------------------------------------------------------------

def _with_header(payload: bytes, size: int, datagram_id: int) -> bytes:
    data = bytearray(payload.ljust(size, b"\x00")[:size])
    struct.pack_into("<4H", data, 0, 1, 2, size, datagram_id)
    return bytes(data)


@FUZZ
@given(st.binary(max_size=1000))
def test_fri_packets_random_bytes(data):
    for parse in (fri.decode_measurement, fri.decode_command):
        with contextlib.suppress(fri.FriProtocolError):
            parse(data)


@FUZZ
@given(st.binary(min_size=fri.MSR_SIZE, max_size=fri.MSR_SIZE))
def test_fri_measurement_valid_header_random_body(body):
    try:
        m = fri.decode_measurement(_with_header(body, fri.MSR_SIZE, fri.MSR_DATAGRAM_ID))
    except fri.FriProtocolError:
        return
    assert _finite(m.msr_jnt_pos, m.cmd_jnt_pos)


@FUZZ
@given(st.binary(min_size=fri.CMD_SIZE, max_size=fri.CMD_SIZE))
def test_fri_command_valid_header_random_body(body):
    try:
        c = fri.decode_command(_with_header(body, fri.CMD_SIZE, fri.CMD_DATAGRAM_ID))
    except fri.FriProtocolError:
        return
    assert _finite(c.jnt_pos)


# ---- ATI serial and Net F/T (RDT) ---------------------------------------------------------

@FUZZ
@given(st.binary(max_size=120))
def test_ati_ascii_and_binary_records(data):
    try:
        counts = ati.parse_ascii_record(data)
        assert counts.shape == (6,)
    except ati.AtiProtocolError:
        pass
    try:
        counts = ati.parse_binary_record(data)
        assert counts.shape == (6,)
    except ati.AtiProtocolError:
        pass


@FUZZ
@given(st.lists(st.one_of(st.integers(-10**12, 10**12), st.sampled_from(["x", "", "1.5", "-"])),
                max_size=9))
def test_ati_ascii_record_fields(fields):
    line = (",".join(str(f) for f in fields) + "\r\n").encode()
    try:
        counts = ati.parse_ascii_record(line)
    except ati.AtiProtocolError:
        return
    assert counts.shape == (6,)
    assert _finite(ati.counts_to_wrench(counts, 1_000_000.0, 1_000_000.0))


@FUZZ
@given(st.lists(st.binary(max_size=60), max_size=8))
def test_ati_stream_splitter(chunks):
    splitter = ati.AsciiRecordSplitter()
    for chunk in chunks:
        try:
            lines = splitter.feed(chunk)
        except ati.AtiProtocolError:
            continue
        for line in lines:
            with contextlib.suppress(ati.AtiProtocolError):
                ati.parse_ascii_record(line)


@FUZZ
@given(st.binary(max_size=60), st.one_of(st.none(), st.integers(0, 2**32 - 1)))
def test_rdt_datagrams(data, previous):
    try:
        seq, ft_seq, counts = ati.decode_rdt_response(data, previous)
        assert counts.shape == (6,)
    except ati.AtiProtocolError:
        pass
    with contextlib.suppress(ati.AtiProtocolError):
        ati.decode_rdt_request(data)


# ---- Reflex (rosbridge JSON) --------------------------------------------------------------

_JSON = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(), st.text(max_size=5),
                               st.floats(allow_nan=True, allow_infinity=True)),
                     lambda inner: st.one_of(st.lists(inner, max_size=4),
                                             st.dictionaries(st.text(max_size=12), inner,
                                                             max_size=4)),
                     max_leaves=20)


@FUZZ
@given(st.one_of(st.text(max_size=200), st.binary(max_size=200)))
def test_rosbridge_frames(text):
    try:
        msg = reflex.parse_rosbridge(text)
    except reflex.ReflexProtocolError:
        return
    assert isinstance(msg, dict)


@FUZZ
@given(_JSON)
def test_reflex_messages(obj):
    msg = obj if isinstance(obj, dict) else {"motor": obj}
    for parse in (reflex.parse_hand_msg, reflex.parse_pose_command):
        try:
            out = parse(msg)
        except reflex.ReflexProtocolError:
            continue
        values = out.values() if isinstance(out, dict) else [out]
        assert all(_finite(v) for v in values if isinstance(v, np.ndarray) and v.dtype.kind == "f")


@FUZZ
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=5, max_size=5))
def test_reflex_pose_command_values(values):
    msg = json.loads(json.dumps(dict(zip(("f1", "f2", "f3", "preshape", "preshape2"), values,
                                         strict=True))))
    try:
        q = reflex.parse_pose_command(msg)
    except reflex.ReflexProtocolError:
        return
    assert _finite(q)


# ---- LCM messages -------------------------------------------------------------------------

@FUZZ
@given(st.sampled_from(LCM_TYPES), st.binary(max_size=400), st.booleans())
def test_lcm_messages_decode_cleanly(msg_type, payload, with_fingerprint):
    data = (msg_type._get_packed_fingerprint() + payload) if with_fingerprint else payload
    try:
        msg = msg_type.decode(data)
    except LCM_DECODE_ERRORS:
        return
    if msg_type is lcmt_df_kinect_bodies:
        try:
            frame = lcm_to_body_frame(msg)
        except KinectFormatError:
            return
        for b in frame.bodies:
            assert _finite(b.positions)
    if msg_type is lcmt_iiwa_command:
        q = command_positions(msg)
        assert q is None or (q.shape == (7,) and _finite(q))


@FUZZ
@given(st.integers(0, 9), st.lists(st.floats(allow_nan=True, allow_infinity=True),
                                    min_size=75, max_size=75), st.integers(-5, 9))
def test_kinect_message_hostile_values(n, xyz, state):
    """A message that encodes fine but holds too many bodies, NaN/inf joints and bad enums."""
    msg = lcmt_df_kinect_bodies()
    msg.num_bodies = n
    msg.body_id = list(range(n))
    msg.position = [[xyz[3 * j:3 * j + 3] for j in range(25)] for _ in range(n)]
    msg.tracking = [[state] * 25 for _ in range(n)]
    msg.hand_left = [0] * n
    msg.hand_right = [state] * n
    msg.hand_left_confidence = [0] * n
    msg.hand_right_confidence = [1] * n
    decoded = lcmt_df_kinect_bodies.decode(msg.encode())
    try:
        frame = lcm_to_body_frame(decoded)
    except KinectFormatError:
        return
    assert len(frame.bodies) == n <= 6
    for b in frame.bodies:
        assert _finite(b.positions)


def test_lcm_pump_survives_garbled_messages():
    """The drivers' LCM pump drops truncated and foreign messages without dying."""
    lc = lcm.LCM("memq://")
    pump = LcmPump(lc)
    slot = LatestMessage()
    pump.subscribe("CMD", lcmt_iiwa_command, slot)
    good = lcmt_iiwa_command()
    good.num_joints = 7
    good.joint_position = [0.1] * 7
    good.num_torques = 0
    raw = good.encode()
    for data in (raw[:12], raw[:-3], b"", b"\x00" * 7, lcmt_force_torque().encode(), raw):
        lc.publish("CMD", data)
        lc.handle_timeout(10)
    msg, _, count = slot.get()
    assert count == 1
    assert command_positions(msg) == pytest.approx([0.1] * 7)
