"""drake-fold replay on a JSONL recording and an NTU file."""

from __future__ import annotations

import csv

import numpy as np

from drake_fold.cli import main
from drake_fold.datasets.ntu import format_ntu_skeleton
from drake_fold.datasets.recording import RecordingWriter
from drake_fold.kinect_bodies import Body, BodyFrame


def _frames(n=60):
    rng = np.random.default_rng(0)
    out = []
    for k in range(n):
        pos = np.tile([0.01 * k, 0.0, 1.5], (25, 1)) + rng.normal(0, 0.005, (25, 3))
        out.append(BodyFrame(k / 30.0, [Body(1, pos, np.full(25, 2))]))
    return out


def test_replay_jsonl_and_ntu(tmp_path, capsys):
    rec = tmp_path / "s.jsonl"
    with RecordingWriter(rec) as w:
        for f in _frames():
            w.body_frame(f)
    assert main(["replay", str(rec), "--out", str(tmp_path / "a"), "--preset", "original"]) == 0
    rows = list(csv.DictReader((tmp_path / "a" / "estimates.csv").open()))
    assert len(rows) == 60 * 4
    assert {"t", "joint", "raw_x", "est_x", "est_z"} <= set(rows[0])
    hand = [r for r in rows if r["joint"] == "HandRight"]
    assert abs(float(hand[-1]["est_z"]) - 1.5) < 0.02
    assert (tmp_path / "a" / "raw_vs_filtered.png").stat().st_size > 1000
    ntu = tmp_path / "s.skeleton"
    ntu.write_text(format_ntu_skeleton(_frames(30)))
    assert main(["replay", str(ntu), "--out", str(tmp_path / "b")]) == 0
    assert main(["replay", str(tmp_path / "missing.jsonl"), "--out", str(tmp_path)]) == 2
