"""``drake-fold compare``: seeds and speeds parsing, per-preset and paired figures, the sweep."""

from __future__ import annotations

import json
import math

import pytest

from drake_fold.analysis.comparison import paired, preset_summary, usable_speed
from drake_fold.cli import main
from drake_fold.commands import compare
from drake_fold.commands.compare import expected_provenance, parse_seeds, parse_speeds
from drake_fold.control.presets import load_preset


def test_parse_seeds():
    assert parse_seeds("1-4") == [1, 2, 3, 4]
    assert parse_seeds("1,3, 7") == [1, 3, 7]
    assert parse_seeds("0-1,5") == [0, 1, 5]
    for bad in ("", "5-2", "a", "1-b", "-3", "0-99999999", "99999999999"):
        with pytest.raises(ValueError):
            parse_seeds(bad)


def test_parse_speeds():
    assert parse_speeds("0.02,0.05, 0.1") == [0.02, 0.05, 0.1]
    for bad, named in (("0.02,0", "'0'"), ("-0.1", "'-0.1'"), ("nan", "'nan'"),
                       ("0.1,fast", "'fast'"), ("inf", "'inf'")):
        with pytest.raises(ValueError, match=named):
            parse_speeds(bad)


def _fold(i, err, est=None, done=True):
    return {"index": i, "completed": done, "grasp_success": done, "robot_corner_correct": True,
            "following_error_cm": {"mean": err, "rms": err, "max": err},
            "following_error_vs_estimate_cm": {"mean": est, "rms": est or err, "max": est},
            "fold_accuracy_cm": 1.0, "hand_travel_cm": 30.0, "robot_travel_cm": 28.5,
            "operator_speed_cm_s": 1.2}


def _metrics(folds):
    return {"completed": all(f["completed"] for f in folds), "folds": folds,
            "safety": {"events": [], "max_tension_n": 2.0, "max_joint_velocity_fraction": 0.4,
                       "max_ee_speed_mps": 0.2}}


def test_preset_summary_counts_and_lists_failed_folds():
    runs = {1: _metrics([_fold(0, 3.0), _fold(1, 4.0)]),
            2: _metrics([_fold(0, 0.0), _fold(1, 99.0, done=False)])}
    s = preset_summary(runs)
    assert (s["runs"], s["folds_total"], s["folds_completed"]) == (2, 4, 3)
    assert s["failed_folds"] == [{"seed": 2, "fold": 1}]
    # RMS over the completed folds' RMS: sqrt((9 + 16 + 0) / 3); the failed 99 cm is not in it
    assert s["following_error_cm"]["rms"] == pytest.approx(math.sqrt(25 / 3))
    assert s["robot_to_hand_travel_min"] == pytest.approx(0.95)
    # mean over the seeds per fold number, completed folds only (28.5 / 30 each)
    assert s["robot_to_hand_travel_mean_by_fold"] == pytest.approx({"1": 0.95, "2": 0.95})
    runs[1]["folds"][1]["robot_travel_cm"] = 24.0
    by_fold = preset_summary(runs)["robot_to_hand_travel_mean_by_fold"]
    assert by_fold["2"] == pytest.approx(0.8)  # seed 2's fold 2 failed: only seed 1's counts
    assert by_fold["1"] == pytest.approx(0.95)


def test_paired_ratio_only_over_folds_both_completed():
    a = {1: _metrics([_fold(0, 4.0), _fold(1, 8.0)]), 2: _metrics([_fold(0, 4.0), _fold(1, 1.0)])}
    b = {1: _metrics([_fold(0, 2.0), _fold(1, 1.0, done=False)]),
         2: _metrics([_fold(0, 1.0, done=False), _fold(1, 0.5)])}
    p = paired(a, b)
    assert p["folds"] == [[1, 0], [2, 1]]
    assert p["only_baseline_completed"] == [[1, 1], [2, 0]]
    fe = p["following_error_cm"]
    assert fe["baseline_rms"] == pytest.approx(math.sqrt((16 + 1) / 2))
    assert fe["other_rms"] == pytest.approx(math.sqrt((4 + 0.25) / 2))
    assert fe["ratio"] == pytest.approx(fe["baseline_rms"] / fe["other_rms"])


def test_usable_speed_is_the_fastest_all_completed_under_one_cm():
    def row(v, errs, done=True):
        runs = {1: _metrics([_fold(i, e, done=done) for i, e in enumerate(errs)])}
        return {"operator_speed_m_s": v, "presets": {"p": preset_summary(runs)}}

    sweep = [row(0.02, [0.4, 0.5]), row(0.05, [0.8, 0.9]), row(0.1, [0.5, 0.6], done=False),
             row(0.2, [2.0, 3.0])]
    assert usable_speed(sweep, "p") == 0.05
    assert usable_speed([row(0.02, [1.5, 0.5])], "p") is None


def _write_runs(root, names_errs, seeds=(1, 2), speed=None, scenario="two_folds"):
    """Finished runs as `compare` leaves them, with the provenance --resume checks."""
    for name, err in names_errs:
        preset = load_preset(name)
        for seed in seeds:
            d = root / name / f"seed_{seed}"
            d.mkdir(parents=True)
            m = _metrics([_fold(0, err), _fold(1, err)])
            m["task_events"] = []
            m["seed"] = seed
            m["provenance"] = expected_provenance(scenario, preset, seed, speed)
            d.joinpath("metrics.json").write_text(json.dumps(m))


def test_resume_reuses_finished_runs_and_reports_the_paired_ratio(tmp_path, capsys):
    _write_runs(tmp_path, (("original", 6.0), ("default", 1.5)))
    rc = main(["compare", "--controllers", "original,default", "--seeds", "1-2",
               "--out", str(tmp_path), "--resume"])
    assert rc == 0
    report = json.loads((tmp_path / "comparison.json").read_text())
    assert report["paired"]["default"]["following_error_cm"]["ratio"] == pytest.approx(4.0)
    assert report["following_error_ratio_vs_baseline"]["default"] == pytest.approx(4.0)
    assert report["presets"]["original"]["runs"] == 2
    assert report["presets"]["default"]["folds_completed"] == 4
    assert "paired folds original / default: 4; following error ratio 4.00x" in \
        capsys.readouterr().out


def test_sweep_writes_usable_speeds_and_the_plot(tmp_path):
    for v, (eo, ed) in ((0.02, (0.8, 0.3)), (0.1, (3.0, 0.7)), (0.2, (6.0, 1.4))):
        _write_runs(tmp_path / f"speed_{v:g}", (("original", eo), ("default", ed)), seeds=(1,),
                    speed=v)
    rc = main(["compare", "--controllers", "original,default", "--seeds", "1",
               "--operator-speeds", "0.02,0.1,0.2", "--out", str(tmp_path), "--resume"])
    assert rc == 0
    report = json.loads((tmp_path / "comparison.json").read_text())
    assert [r["operator_speed_m_s"] for r in report["sweep"]] == [0.02, 0.1, 0.2]
    assert report["usable_speed_m_s"] == {"original": 0.02, "default": 0.1}
    assert (tmp_path / "speed_sweep.png").stat().st_size > 10_000


@pytest.mark.parametrize("bad", ["0.02,-0.05", "nan", "0.1,x", "0"])
def test_bad_operator_speeds_one_line_exit_2_nothing_written(tmp_path, capsys, bad):
    out = tmp_path / "cmp"
    rc = main(["compare", "--operator-speeds", bad, "--seeds", "1", "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--operator-speeds" in err[0] and "Traceback" not in err[0]
    assert not out.exists()


def test_resume_runs_again_what_does_not_match_and_says_why(tmp_path, capsys, monkeypatch):
    _write_runs(tmp_path, (("original", 6.0), ("default", 1.5)))
    stale = {
        ("original", 1): lambda m: m["provenance"].update(scenario_sha256="0" * 64),
        ("original", 2): lambda m: m["provenance"].update(code_version="0.0.0+gdeadbeef"),
        ("default", 1): lambda m: m.update(seed=7),
    }
    for (name, seed), change in stale.items():
        path = tmp_path / name / f"seed_{seed}" / "metrics.json"
        m = json.loads(path.read_text())
        change(m)
        path.write_text(json.dumps(m))
    truncated = tmp_path / "default" / "seed_2" / "metrics.json"
    truncated.write_text(truncated.read_text()[:40])
    ran = []

    def fake_run(scenario, name, seed, speed):  # stands in for the simulation
        ran.append((name, seed))
        m = _metrics([_fold(0, 2.0), _fold(1, 2.0)])
        m.update(seed=seed, task_events=[],
                 provenance=expected_provenance(scenario, load_preset(name), seed, speed))
        return m, 0.0

    monkeypatch.setattr(compare, "_run_one", fake_run)
    assert main(["compare", "--controllers", "original,default", "--seeds", "1-2",
                 "--out", str(tmp_path), "--resume"]) == 0
    assert sorted(ran) == [("default", 1), ("default", 2), ("original", 1), ("original", 2)]
    err = capsys.readouterr().err
    assert "different scenario" in err and "different code version" in err
    assert "has seed 7, not 1" in err and "does not parse" in err
    assert json.loads(truncated.read_text())["seed"] == 2  # rewritten whole


def test_resume_reruns_runs_of_another_scenario(tmp_path, capsys, monkeypatch):
    _write_runs(tmp_path, (("original", 6.0), ("default", 1.5)), seeds=(1,))
    ran = []

    def fake_run(scenario, name, seed, speed):
        ran.append(name)
        m = _metrics([_fold(0, 2.0), _fold(1, 2.0)])
        m.update(seed=seed, task_events=[],
                 provenance=expected_provenance(scenario, load_preset(name), seed, speed))
        return m, 0.0

    monkeypatch.setattr(compare, "_run_one", fake_run)
    assert main(["compare", "--controllers", "original,default", "--seeds", "1",
                 "--scenario", "paper_pace", "--out", str(tmp_path), "--resume"]) == 0
    assert sorted(ran) == ["default", "original"]
    assert capsys.readouterr().err.count("different scenario") == 2


def test_a_non_empty_out_needs_resume_or_force(tmp_path, capsys):
    _write_runs(tmp_path, (("original", 6.0),), seeds=(1,))
    assert main(["compare", "--seeds", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not empty" in err[0] and "--force" in err[0]
