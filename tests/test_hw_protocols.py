"""Wire formats of the drivers: round trips, garbled input, and the real ATI captures."""

from __future__ import annotations

import ast
import struct

import numpy as np
import pytest
from conftest import TEST_DATA, shared_data
from hypothesis import given, settings
from hypothesis import strategies as st

from drake_fold.drivers import ati_protocol as ati
from drake_fold.drivers import fri_protocol as fri
from drake_fold.drivers import kinect_protocol as kp
from drake_fold.drivers import kvp_protocol as kvp
from drake_fold.drivers import reflex_protocol as rp
from drake_fold.drivers.lcmtypes import lcmt_df_kinect_bodies
from drake_fold.kinect_bodies import Body, BodyFrame

FAST = settings(max_examples=60, derandomize=True, deadline=None)
angles = st.floats(-2.9, 2.9, allow_nan=False)
joints = st.lists(angles, min_size=7, max_size=7).map(np.array)
names = st.text("ABCDEFGHIJKLMNOPQRSTUVWXYZ_$0123456789", min_size=1, max_size=30)


# -- KukaVarProxy --------------------------------------------------------------------------
@FAST
@given(st.integers(0, 0xFFFF), names, st.one_of(st.none(), st.text(
    st.characters(min_codepoint=32, max_codepoint=126), max_size=200)))
def test_kvp_request_round_trip(msg_id, name, value):
    mode = kvp.MODE_READ if value is None else kvp.MODE_WRITE
    data = kvp.encode_request(msg_id, mode, name, value)
    assert kvp.message_length(data[:4]) == len(data)
    assert kvp.decode_request(data) == kvp.KvpRequest(msg_id, mode, name, value)


def test_kvp_request_layout_matches_the_reference():
    data = kvp.encode_request(7, kvp.MODE_WRITE, "COM_ACTION", "2")
    # id, N = bytes after the first four, mode, name length, name, value length, value
    assert data == struct.pack(">HHBH", 7, 1 + 2 + 10 + 2 + 1, 1, 10) + b"COM_ACTION" + \
        struct.pack(">H", 1) + b"2"


@FAST
@given(st.integers(0, 0xFFFF), st.text(st.characters(min_codepoint=32, max_codepoint=126),
                                       max_size=200), st.booleans())
def test_kvp_reply_round_trip(msg_id, value, ok):
    r = kvp.decode_reply(kvp.encode_reply(msg_id, kvp.MODE_READ, value, ok), expect_id=msg_id)
    assert (r.msg_id, r.value, r.ok) == (msg_id, value, ok)


@FAST
@given(st.binary(min_size=0, max_size=40))
def test_kvp_garbled_reply_is_rejected_or_well_formed(junk):
    try:
        r = kvp.decode_reply(junk, expect_id=1)
    except kvp.KvpProtocolError:
        return
    # Anything accepted must re-encode to exactly the same bytes.
    assert kvp.encode_reply(r.msg_id, r.mode, r.value, r.ok) == junk


def test_kvp_reply_checks_id_tail_and_empty_value():
    good = kvp.encode_reply(5, 0, "{E6AXIS: A1 1.0}")
    with pytest.raises(kvp.KvpProtocolError, match="does not echo"):
        kvp.decode_reply(good, expect_id=6)
    with pytest.raises(kvp.KvpProtocolError, match="tail"):
        kvp.decode_reply(good[:-3] + b"\x01\x01\x01", expect_id=5)
    empty = kvp.decode_reply(kvp.encode_reply(5, 0, ""), expect_id=5)
    with pytest.raises(kvp.KvpProtocolError, match="empty value for \\$AXIS_ACT"):
        kvp.reply_value(empty, "$AXIS_ACT")


@FAST
@given(joints)
def test_kvp_axes_round_trip_and_e1_is_joint_3(q):
    axes = kvp.joints_to_axes(q)
    assert axes["E1"] == pytest.approx(np.rad2deg(q[2]))
    assert axes["A3"] == pytest.approx(np.rad2deg(q[3]))
    assert axes["A6"] == pytest.approx(np.rad2deg(q[6]))
    back = kvp.axes_to_joints(kvp.parse_axes(kvp.format_e6axis(axes)))
    np.testing.assert_allclose(back, q, atol=np.deg2rad(1e-4))


def test_kvp_axis_literal_rejects_incomplete_and_nonfinite():
    with pytest.raises(kvp.KvpProtocolError, match="lacks"):
        kvp.parse_axes("{E6AXIS: A1 0, A2 0, A3 0, A4 0, A5 0, A6 0}")
    with pytest.raises(kvp.KvpProtocolError, match="not an AXIS"):
        kvp.parse_axes("PONG")
    with pytest.raises(kvp.KvpProtocolError, match="not finite"):
        kvp.joints_to_axes(np.array([np.nan] * 7))


# -- FRI ---------------------------------------------------------------------------------
@FAST
@given(joints, joints, st.integers(0, 0xFFFF), st.sampled_from([0, 1, 2]),
       st.sampled_from([0, 1, 2, 3]))
def test_fri_measurement_round_trip(q, qc, seq, state, quality):
    m = fri.FriMeasurement(send_seq=seq, state=state, quality=quality, msr_jnt_pos=q,
                           cmd_jnt_pos=qc, msr_jnt_trq=q * 3)
    data = fri.encode_measurement(m)
    assert len(data) == fri.MSR_SIZE == 916
    back = fri.decode_measurement(data)
    assert (back.send_seq, back.state, back.quality) == (seq, state, quality)
    np.testing.assert_allclose(back.msr_jnt_pos, q, atol=1e-6)
    np.testing.assert_allclose(back.cmd_jnt_pos, qc, atol=1e-6)
    np.testing.assert_allclose(back.msr_jnt_trq, q * 3, atol=1e-5)


@FAST
@given(joints, st.integers(0, 0xFFFF), st.integers(0, 0xFFFF))
def test_fri_command_round_trip(q, seq, refl):
    data = fri.encode_command(fri.FriCommand(seq, refl, fri.CMD_JNTPOS, q))
    assert len(data) == fri.CMD_SIZE == 376
    assert struct.unpack_from("<4H", data) == (seq, refl, 376, 0x1005)
    back = fri.decode_command(data)
    assert (back.send_seq, back.refl_seq, back.cmd_flags) == (seq, refl, fri.CMD_JNTPOS)
    np.testing.assert_allclose(back.jnt_pos, q, atol=1e-6)


@FAST
@given(st.binary(min_size=0, max_size=1000))
def test_fri_garbled_packets_are_rejected(junk):
    with pytest.raises(fri.FriProtocolError):
        fri.decode_measurement(junk)
    with pytest.raises(fri.FriProtocolError):
        fri.decode_command(junk)


def test_fri_measurement_with_bad_state_or_nan_is_rejected():
    data = bytearray(fri.encode_measurement(fri.FriMeasurement()))
    struct.pack_into("<H", data, 8 + 132 + 4, 7)  # state field
    with pytest.raises(fri.FriProtocolError, match="state"):
        fri.decode_measurement(bytes(data))
    data = bytearray(fri.encode_measurement(fri.FriMeasurement()))
    struct.pack_into("<f", data, 8 + 132 + 40 + 36, float("nan"))  # msrJntPos[0]
    with pytest.raises(fri.FriProtocolError, match="non-finite"):
        fri.decode_measurement(bytes(data))


# -- ATI ---------------------------------------------------------------------------------
counts = st.lists(st.integers(-32768, 32767), min_size=6, max_size=6).map(np.array)


@FAST
@given(counts)
def test_ati_ascii_and_binary_records_round_trip(c):
    np.testing.assert_array_equal(ati.parse_ascii_record(ati.encode_ascii_record(c)), c)
    np.testing.assert_array_equal(ati.parse_binary_record(ati.encode_binary_record(c)), c)


@FAST
@given(st.binary(max_size=60))
def test_ati_garbled_ascii_is_rejected(junk):
    try:
        c = ati.parse_ascii_record(junk)
    except ati.AtiProtocolError:
        return
    assert c.shape == (6,)  # only a real record parses


def test_ati_error_status_and_counts_conversion():
    with pytest.raises(ati.AtiProtocolError, match="status 4"):
        ati.parse_ascii_record(b"4, 1, 2, 3, 4, 5, 6\r\n")
    with pytest.raises(ati.AtiProtocolError, match="status"):
        ati.parse_binary_record(b"\x01" + bytes(12))
    w = ati.counts_to_wrench(np.array([20, -40, 100, 333, 0, -666]), 20.0, 333.0)
    np.testing.assert_allclose(w, [1, -2, 5, 1, 0, -2])
    assert ati.startup_sequence("ascii") == ("CD A", "SA 16", "SF", "CF", "CD R", "CF 1", "SF",
                                             "SZ")
    assert ati.startup_sequence("binary")[0] == "CD B"


@FAST
@given(st.integers(0, 2**32 - 1), counts)
def test_ati_rdt_round_trip(seq, c):
    assert ati.decode_rdt_request(ati.encode_rdt_request(2, 0)) == (2, 0)
    assert len(ati.encode_rdt_request(2)) == 8
    data = ati.encode_rdt_response(seq, seq, 0, c)
    assert len(data) == 36
    s, _, back = ati.decode_rdt_response(data)
    assert s == seq
    np.testing.assert_array_equal(back, c)
    with pytest.raises(ati.AtiProtocolError, match="status"):
        ati.decode_rdt_response(ati.encode_rdt_response(seq, seq, 1, c))


def test_ati_real_ascii_capture_parses_to_plausible_wrench():
    lines = (TEST_DATA / "ati" / "ati_serial_ascii_capture_first1000.txt").read_bytes()
    splitter = ati.AsciiRecordSplitter()
    records = [ati.parse_ascii_record(ln) for ln in splitter.feed(lines) if ln.strip()]
    assert len(records) >= 900
    # An independent parse of the same text: numpy reading the comma-separated columns.
    table = np.array([[int(x) for x in ln.split(",")] for ln in lines.decode().splitlines()
                      if ln.count(",") == 6])
    np.testing.assert_array_equal(np.array(records), table[:, 1:])
    w = np.array([ati.counts_to_wrench(c, 20.0, 333.33) for c in records])
    # Unbiased readings of a lightly loaded Gamma: fx about -5 N, all well inside its range.
    assert -6.0 < np.median(w[:, 0]) < -4.5
    assert np.all(np.abs(w[:, :3]) < 65.0) and np.all(np.abs(w[:, 3:]) < 5.0)


def test_ati_real_binary_capture_decodes_as_signed_int16():
    text = shared_data("seed_cell/ati_serial_binary_capture_repr.txt").read_text()
    reads = [ast.literal_eval(ln) for ln in text.splitlines() if ln.startswith("b'")]
    # Reads without the ACK/prompt/QS echo of single-query mode start with one whole record.
    clean = [r for r in reads[1:] if b">" not in r and b"\x06" not in r]
    c = np.array([ati.parse_binary_record(r[:13]) for r in clean])
    assert len(c) >= 20
    # The same unloaded sensor as the ASCII capture: Fx ≈ -100 counts (0xFF9C), not 411.
    assert np.all(np.abs(c[:20, 0] + 100) <= 3)
    assert np.all(np.abs(c[:20, 2] + 235) <= 10)
    assert np.all(np.abs(c[:, :3]) < 65 * 20)  # inside the original's 65 N limit throughout


# -- Reflex / rosbridge -------------------------------------------------------------------
@FAST
@given(st.lists(st.floats(-1.0, 5.0), min_size=5, max_size=5).map(np.array))
def test_reflex_pose_command_round_trip_and_clip(q):
    back = rp.parse_pose_command(rp.pose_command_msg(q))
    np.testing.assert_allclose(back, np.clip(q, rp.MOTOR_MIN, rp.MOTOR_MAX))
    assert back[3] <= 1.75 and back[0] <= 3.75


def test_reflex_hand_state_parse_and_rejects():
    pos = np.array([1.0, 1.1, 1.2, 0.3, 0.4])
    s = rp.parse_hand_msg(rp.hand_msg(pos, np.zeros(5), np.ones(5)))
    np.testing.assert_allclose(s["position"], pos)
    assert s["contact"].shape == (3, 9)
    with pytest.raises(rp.ReflexProtocolError, match="5 motors"):
        rp.parse_hand_msg({"motor": [], "finger": []})
    with pytest.raises(rp.ReflexProtocolError, match="not finite"):
        rp.pose_command_msg(np.array([np.nan] * 5))
    with pytest.raises(rp.ReflexProtocolError, match="not JSON"):
        rp.parse_rosbridge(b"\x00\xff{")


# -- Kinect ------------------------------------------------------------------------------
def _frame(rng, n_bodies):
    bodies = [Body(int(rng.integers(1, 1 << 40)), rng.normal(size=(25, 3)),
                   rng.integers(0, 3, 25), int(rng.integers(0, 5)), int(rng.integers(0, 5)), 1, 0)
              for _ in range(n_bodies)]
    return BodyFrame(float(rng.uniform(0, 100)), bodies)


@FAST
@given(st.integers(0, 6), st.integers(0, 1000))
def test_kinect_lcm_round_trip(n_bodies, seed):
    f = _frame(np.random.default_rng(seed), n_bodies)
    data = kp.body_frame_to_lcm(f, utime=123).encode()
    back = kp.lcm_to_body_frame(lcmt_df_kinect_bodies.decode(data))
    assert back.timestamp == f.timestamp and len(back.bodies) == n_bodies
    for a, b in zip(f.bodies, back.bodies, strict=True):
        np.testing.assert_allclose(a.positions, b.positions)
        np.testing.assert_array_equal(a.tracking, b.tracking)
        assert (a.body_id, a.hand_left, a.hand_right) == (b.body_id, b.hand_left, b.hand_right)


def test_kinect_nan_joint_becomes_not_tracked_and_bad_enums_fail():
    f = _frame(np.random.default_rng(0), 1)
    msg = kp.body_frame_to_lcm(f)
    msg.position[0][11][0] = float("nan")
    back = kp.lcm_to_body_frame(msg)
    assert back.bodies[0].tracking[11] == 0
    msg.hand_left[0] = 9
    with pytest.raises(kp.KinectFormatError, match="hand_left"):
        kp.lcm_to_body_frame(msg)


def _ntu_text(frames):
    out = [str(len(frames))]
    for f in frames:
        out.append(str(len(f.bodies)))
        for b in f.bodies:
            out.append(f"{b.body_id} 0 1 {b.hand_left} 1 {b.hand_right} 0 0.1 0.2 2")
            out.append("25")
            for j in range(25):
                x, y, z = b.positions[j]
                out.append(f"{x} {y} {z} 0 0 0 0 1 0 0 0 {b.tracking[j]}")
    return "\n".join(out) + "\n"


def test_ntu_skeleton_parse_and_truncation_names_the_line():
    rng = np.random.default_rng(4)
    frames = [_frame(rng, k % 3) for k in range(5)]
    parsed = kp.parse_ntu_skeleton(_ntu_text(frames))
    assert [p.timestamp for p in parsed] == pytest.approx([k / 30 for k in range(5)])
    for a, b in zip(frames, parsed, strict=True):
        assert len(a.bodies) == len(b.bodies)
        for x, y in zip(a.bodies, b.bodies, strict=True):
            np.testing.assert_allclose(x.positions, y.positions)
            assert x.hand_right == y.hand_right
    text = _ntu_text(frames)
    with pytest.raises(kp.KinectFormatError, match="line"):
        kp.parse_ntu_skeleton(text[: len(text) // 2])
    assert kp.playback_schedule(parsed, 2.0)[-1] == pytest.approx(4 / 30 / 2)
