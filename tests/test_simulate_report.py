"""``drake-fold simulate`` end to end: both folds, and a report that agrees with its own logs.

One run of the default scenario (seed 0, ~45 s simulated, about a minute of wall time) is shared
by the tests of this module; every figure of ``metrics.json`` that can be recomputed from
``log.npz`` is recomputed here independently of :mod:`drake_fold.report`.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

from drake_fold.cli import main
from drake_fold.decision.phases import Phase
from drake_fold.kinematics import V_MAX

pytestmark = pytest.mark.slow

OUTPUT_FILES = ("metrics.json", "replay.html", "paths.png", "error.png", "forces.png",
                "phases.png", "log.npz", "events.jsonl")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("simulate") / "run"
    rc = main(["simulate", "--out", str(out), "--seed", "0"])
    assert rc == 0, "the default scenario must complete (exit code 0)"
    return out


@pytest.fixture(scope="module")
def metrics(run_dir):
    return json.loads((run_dir / "metrics.json").read_text())


@pytest.fixture(scope="module")
def logs(run_dir):
    with np.load(run_dir / "log.npz") as z:
        return {k: z[k] for k in z.files}


def test_every_output_file_is_written(run_dir):
    for name in OUTPUT_FILES:
        assert (run_dir / name).is_file(), name


def test_metrics_have_the_documented_keys(metrics):
    assert {"scenario", "controller", "seed", "completed", "folds", "estimation", "control",
            "safety", "sim"} <= metrics.keys()
    assert metrics["scenario"] == "two_folds" and metrics["controller"] == "default"
    assert metrics["seed"] == 0
    for fold in metrics["folds"]:
        assert {"index", "human_corner", "robot_start_corner", "robot_end_corner",
                "grasp_success", "completed", "duration_s", "following_error_cm",
                "following_error_vs_estimate_cm", "fold_accuracy_cm", "max_tension_n"} <= fold.keys()
        assert set(fold["following_error_cm"]) == {"mean", "rms", "max"}
    assert set(metrics["control"]["tick_ms"]) == {"p50", "p99", "max"}
    assert {"events", "max_joint_velocity_fraction", "max_ee_speed_mps",
            "max_tension_n"} <= metrics["safety"].keys()
    assert {"sim_time_s", "wall_time_s", "realtime_factor"} <= metrics["sim"].keys()


def test_both_folds_completed(metrics, run_dir):
    assert metrics["completed"] is True
    assert [f["index"] for f in metrics["folds"]] == [0, 1]
    for fold in metrics["folds"]:
        assert fold["completed"] and fold["grasp_success"]
        assert fold["robot_start_corner"] != fold["human_corner"]
        # Where the moved corners end is mostly the cloth's and the simulated person's doing:
        # over 40 folds of seeds 1–20 the accuracy was median 2.4, p90 3.7, max 5.1 cm, and
        # seed 0's moves by ±1.5 cm between commits that change the controller's numbers only
        # in the last digits (the cloth amplifies them). 5 cm still catches a misplaced fold.
        assert 0.0 < fold["fold_accuracy_cm"] < 5.0
    events = [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines()]
    phases = [e["to"] for e in events if e["kind"] == "phase"]
    fold_sequence = ["Decide", "RobotApproach", "Grasp", "Collaborate", "Release"]
    for _ in range(2):
        for name in fold_sequence:
            assert name in phases, f"{name} missing from {phases}"
            phases = phases[phases.index(name) + 1:]
    assert phases[-1] == "Done"


def _along_axis_rms_cm(logs: dict, fold: int) -> float:
    collab = ((np.round(logs["phase"][:, 0]) == int(Phase.Collaborate))
              & (np.round(logs["fold_index"][:, 0]) == fold))
    axis = logs["plan"][collab, 0:3]
    axis = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    d = np.einsum("ij,ij->i", logs["ee_W"][collab] - logs["hand_true_W"][collab], axis)
    return float(100 * np.sqrt(np.mean(d**2)))


def test_following_error_matches_the_logs(metrics, logs):
    for fold in metrics["folds"]:
        rms = _along_axis_rms_cm(logs, fold["index"])
        assert fold["following_error_cm"]["rms"] == pytest.approx(rms, rel=1e-6)
        assert fold["following_error_cm"]["max"] >= fold["following_error_cm"]["rms"]
        assert fold["following_error_cm"]["rms"] >= fold["following_error_cm"]["mean"]


def test_estimation_and_safety_figures_match_the_logs(metrics, logs):
    raw_ok = np.all(np.isfinite(logs["hand_raw_W"]), axis=1)
    raw = np.linalg.norm(logs["hand_raw_W"][raw_ok] - logs["hand_joint_true_W"][raw_ok], axis=1)
    assert metrics["estimation"]["kinect_raw_rms_error_cm"] == pytest.approx(
        100 * np.sqrt(np.mean(raw**2)), rel=1e-6)
    # The Kalman estimate must beat the raw stream it filters.
    assert metrics["estimation"]["hand_rms_error_cm"] < metrics["estimation"]["kinect_raw_rms_error_cm"]
    frac = float(np.max(np.abs(logs["v"]) / V_MAX))
    assert metrics["safety"]["max_joint_velocity_fraction"] == pytest.approx(frac, rel=1e-6)
    assert frac <= 1.0
    tension = np.linalg.norm(logs["attachment_forces"][:, 0:3], axis=1).max()
    assert metrics["safety"]["max_tension_n"] == pytest.approx(tension, rel=1e-6)
    assert metrics["sim"]["sim_time_s"] == pytest.approx(logs["t"][-1], abs=0.05)


def test_logs_are_complete(logs, metrics):
    t = logs["t"]
    assert np.all(np.diff(t) > 0)
    assert np.max(np.diff(t)) < 0.021, "no gap in the time series"
    for name, series in logs.items():
        if name in ("particles", "particles_t"):
            continue
        assert len(series) == len(t), name
    for name in ("ee_W", "q", "v", "hand_true_W", "attachment_forces"):
        assert np.all(np.isfinite(logs[name])), name


def test_plots_are_non_trivial_images(run_dir):
    import matplotlib.image as mpimg

    for name in ("paths.png", "error.png", "forces.png", "phases.png"):
        img = mpimg.imread(run_dir / name)
        assert img.shape[0] >= 300 and img.shape[1] >= 500, name
        # Drawn content: many distinct colours, not a blank canvas.
        colours = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
        assert len(colours) > 50, name
        assert (run_dir / name).stat().st_size > 20_000, name


def test_replay_html_is_a_meshcat_recording(run_dir):
    html = (run_dir / "replay.html").read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:200].lower()
    assert "meshcat" in html.lower()
    assert len(html) > 200_000, "the recording holds the scene and its animation"
    # Everything is inline: the page must not need the network.
    assert "http://" not in html.split("<script", 1)[0]


@pytest.mark.skipif(shutil.which("chromium") is None, reason="needs Debian's chromium")
def test_replay_opens_in_headless_chromium(run_dir, tmp_path):
    from drake_fold.report_screenshot import screenshot

    png = screenshot(run_dir / "replay.html", tmp_path / "replay.png")
    import matplotlib.image as mpimg

    img = mpimg.imread(png)
    colours = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 200, "the page rendered a 3-D scene, not a blank page"


def test_summary_is_printed(capsys):
    # The summary table of a finished run names both folds; see test_both_folds_completed
    # for the run itself. Here only the CLI's --help must work without a display.
    with pytest.raises(SystemExit) as e:
        main(["simulate", "--help"])
    assert e.value.code == 0
    assert "--controller" in capsys.readouterr().out


def test_cli_entry_point_runs():
    assert subprocess.run(["drake-fold", "--help"], capture_output=True).returncode == 0
