"""``drake-fold compare``: seed parsing and the per-preset summary."""

from __future__ import annotations

import math

import pytest

from drake_fold.commands.compare import parse_seeds, summarise


def test_parse_seeds():
    assert parse_seeds("1-4") == [1, 2, 3, 4]
    assert parse_seeds("1,3, 7") == [1, 3, 7]
    assert parse_seeds("0-1,5") == [0, 1, 5]
    for bad in ("", "5-2", "a", "1-b"):
        with pytest.raises(ValueError):
            parse_seeds(bad)


def _metrics(errs, completed, corner_ok=(True, True), v=0.4, speed=0.2):
    folds = []
    for i, e in enumerate(errs):
        folds.append({"index": i, "completed": e is not None, "grasp_success": e is not None,
                      "robot_corner_correct": corner_ok[i],
                      "following_error_cm": {"mean": e, "rms": e, "max": e},
                      "fold_accuracy_cm": 1.0 if e is not None else None})
    return {"completed": completed, "folds": folds,
            "safety": {"events": [], "max_tension_n": 2.0, "max_joint_velocity_fraction": v,
                       "max_ee_speed_mps": speed}}


def test_summary_means_over_the_folds_that_collaborated():
    runs = [_metrics([1.0, 3.0], True), _metrics([2.0, None], False, (False, True), v=0.7)]
    s = summarise(runs)
    assert s["runs"] == 2 and s["completed_fraction"] == 0.5
    assert s["folds_with_collaboration"] == 3 and s["folds_completed"] == 3
    assert s["following_error_rms_cm_mean"] == pytest.approx(2.0)
    assert s["first_grasp_correct_corner"] == 1
    assert s["folds_grasp_correct_corner"] == 2  # run 2 fold 2 never grasped
    assert s["max_joint_velocity_fraction"] == 0.7
    assert math.isfinite(s["fold_accuracy_cm_mean"])


def test_resume_reuses_finished_runs_and_reports_the_ratio(tmp_path, capsys):
    import json

    from drake_fold.cli import main

    for name, err in (("original", 6.0), ("default", 1.5)):
        for seed in (1, 2):
            d = tmp_path / name / f"seed_{seed}"
            d.mkdir(parents=True)
            m = _metrics([err, err], True)
            m["task_events"] = []
            d.joinpath("metrics.json").write_text(json.dumps(m))
    rc = main(["compare", "--controllers", "original,default", "--seeds", "1-2",
               "--out", str(tmp_path), "--resume"])
    assert rc == 0
    report = json.loads((tmp_path / "comparison.json").read_text())
    assert report["following_error_ratio_vs_baseline"]["default"] == pytest.approx(4.0)
    assert report["presets"]["original"]["runs"] == 2
    assert "ratio original / default: 4.00" in capsys.readouterr().out
