"""NTU RGB+D .skeleton reader."""

from __future__ import annotations

import numpy as np
import pytest

from drake_fold.datasets.ntu import SkeletonFormatError, format_ntu_skeleton, parse_ntu_skeleton
from drake_fold.kinect_bodies import Body, BodyFrame, HandState


def _frames():
    rng = np.random.default_rng(0)
    b1 = Body(72057594037931101, rng.normal(size=(25, 3)), np.full(25, 2),
              hand_right=HandState.Closed, hand_right_confidence=1)
    b2 = Body(5, rng.normal(size=(25, 3)), np.r_[np.ones(5, int), np.full(20, 2)])
    return [BodyFrame(0.0, [b1]), BodyFrame(1 / 30, [b1, b2]), BodyFrame(2 / 30, [])]


def test_round_trip_and_fields():
    frames = _frames()
    parsed = parse_ntu_skeleton(format_ntu_skeleton(frames))
    assert [len(f.bodies) for f in parsed] == [1, 2, 0]
    assert parsed[1].timestamp == pytest.approx(1 / 30)
    b = parsed[1].bodies[0]
    assert b.body_id == 72057594037931101
    assert b.hand_right == HandState.Closed and b.hand_right_confidence == 1
    np.testing.assert_allclose(b.positions, frames[0].bodies[0].positions, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(parsed[1].bodies[1].tracking, frames[1].bodies[1].tracking)


def test_real_format_line():
    joint = "0.2181153 0.1725972 3.785547 277.419 191.8218 1036.233 519.1677 -0.2059 0.0054 0.9784 -0.0197 2"
    text = "1\n1\n72057594037931101 0 1 1 1 1 0 0.3 0.1 2\n25\n" + "\n".join([joint] * 25) + "\n"
    f = parse_ntu_skeleton(text)
    np.testing.assert_allclose(f[0].bodies[0].positions[11], [0.2181153, 0.1725972, 3.785547])


def test_malformed_files_name_the_line():
    with pytest.raises(SkeletonFormatError, match="end of file"):
        parse_ntu_skeleton("2\n0\n")
    with pytest.raises(SkeletonFormatError, match="joint count"):
        parse_ntu_skeleton("1\n1\n1 0 1 1 1 1 0 0 0 2\n24\n")
    with pytest.raises(SkeletonFormatError, match="line 1"):
        parse_ntu_skeleton("x\n")
