"""JSONL session recordings: write, read back, reject malformed lines."""

from __future__ import annotations

import numpy as np
import pytest

from drake_fold.datasets.recording import RecordingFormatError, RecordingWriter, read_recording
from drake_fold.kinect_bodies import Body, BodyFrame, HandState


def test_round_trip(tmp_path):
    p = tmp_path / "s.jsonl"
    pos = np.arange(75, dtype=float).reshape(25, 3) / 100
    with RecordingWriter(p, header={"notes": "t"}) as w:
        w.body_frame(BodyFrame(0.5, [Body(3, pos, np.full(25, 2), hand_right=HandState.Open)]))
        w.ft(0.501, np.arange(6.0), q=np.zeros(7))
        w.image(0.52, "img/c0.png", depth="img/d0.npy")
        w.ft(0.503, -np.arange(6.0))
    r = read_recording(p)
    assert r.header["notes"] == "t" and r.header["version"] == 1
    assert len(r.body_frames) == 1 and r.body_frames[0].timestamp == 0.5
    np.testing.assert_allclose(r.body_frames[0].bodies[0].positions, pos)
    assert r.body_frames[0].bodies[0].hand_right == HandState.Open
    assert len(r.ft_samples) == 2 and r.ft_samples[1].q is None
    np.testing.assert_allclose(r.ft_samples[0].wrench, np.arange(6.0))
    assert r.images[0].color == tmp_path / "img/c0.png"
    assert r.images[0].depth == tmp_path / "img/d0.npy"


@pytest.mark.parametrize("body, match", [
    ('{"type":"ft","t":0}', "header"),
    ('{"type":"header","format":"drake_fold.recording","version":1}\nnot json', "line 2: not JSON"),
    ('{"type":"header","format":"drake_fold.recording","version":1}\n{"type":"ft","t":0,'
     '"wrench":[1,2]}', "line 2: bad ft"),
    ('{"type":"header","format":"drake_fold.recording","version":1}\n{"type":"zz","t":0}',
     "unknown type"),
])
def test_malformed(tmp_path, body, match):
    p = tmp_path / "bad.jsonl"
    p.write_text(body + "\n")
    with pytest.raises(RecordingFormatError, match=match):
        read_recording(p)
