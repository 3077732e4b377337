"""drake-fold eval-tracker: the real-data table with cv_baseline, its JSON and plots, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drake_fold.cli import main
from drake_fold.datasets.recording import RecordingWriter
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame


def _write(path, times, positions, bodies=True):
    with RecordingWriter(path) as w:
        for t, p in zip(times, positions, strict=True):
            body = [Body(1, np.tile(p, (NUM_JOINTS, 1)), np.full(NUM_JOINTS, 2))] if bodies else []
            w.body_frame(BodyFrame(float(t), body))
    return path


def test_real_table_json_and_plots(tmp_path, capsys):
    rng = np.random.default_rng(0)
    t = np.arange(60) / 30.0
    good = _write(tmp_path / "good.jsonl", t, np.c_[np.sin(t), 0 * t, 1.5 + 0 * t]
                  + rng.normal(0, 0.005, (60, 3)))
    out = tmp_path / "out"
    assert main(["eval-tracker", str(good), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "cv_baseline" in text and "good.jsonl" in text
    result = json.loads((out / "tracker_eval.json").read_text())["real"]
    mine = result[str(good)]
    assert mine["reference"] == "smoothed"
    assert {"raw", "tuned", "original", "cv_baseline", "gated"} <= set(mine)
    assert mine["tuned"]["rms"] < mine["raw"]["rms"]
    assert (out / "good.png").is_file()
    # the shipped Keraal piece is scored against Vicon (tests/data/keraal)
    assert any(r["reference"] == "vicon" for r in result.values())


@pytest.mark.parametrize("case, message", [
    ("short", "need at least 10"), ("backwards", "backwards"), ("nobody", "no body"),
    ("nan", "all-NaN"),
])
def test_bad_recordings_get_a_one_line_warning(tmp_path, capsys, case, message):
    t = np.arange(30) / 30.0
    p = np.c_[0 * t, 0 * t, 1.5 + 0 * t]
    if case == "short":
        t, p = t[:5], p[:5]
    elif case == "backwards":
        t = t.copy()
        t[12] = t[10]
    elif case == "nan":
        p = np.full_like(p, np.nan)
    f = _write(tmp_path / f"{case}.jsonl", t, p, bodies=case != "nobody")
    assert main(["eval-tracker", str(f), "--only-files", "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and f"{case}.jsonl" in err[0] and message in err[0]
    assert "no real recording could be scored" in err[1]


def test_eval_tracker_rejects_bad_arguments(tmp_path, capsys):
    assert main(["eval-tracker", "--seeds", "0"]) == 2
    assert main(["eval-tracker", "--keraal", str(tmp_path / "missing")]) == 2
    assert main(["eval-tracker", "--seeds", "1", "--fit"]) == 2
    assert "not a folder" in capsys.readouterr().err


@pytest.mark.slow
def test_simulated_table(tmp_path, capsys):
    out = tmp_path / "eval.json"
    assert main(["eval-tracker", "--simulated", "--seeds", "1", "--json", str(out),
                 "--out", str(tmp_path / "o")]) == 0
    assert "tuned/original" in capsys.readouterr().out
    result = json.loads(out.read_text())
    assert result["simulated"]["spike"]["influence_max"] < 0.01
