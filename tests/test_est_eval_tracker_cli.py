"""drake-fold eval-tracker: the simulated table, the spike figure and argument errors."""

from __future__ import annotations

import json

import pytest

from drake_fold.cli import main


@pytest.mark.slow
def test_eval_tracker_prints_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "eval.json"
    assert main(["eval-tracker", "--seeds", "1", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "tuned/original" in text and "50 cm spike" in text
    result = json.loads(out.read_text())
    row = result["simulated"]["rows"][0]
    assert row["tuned"] <= 0.5 * row["raw"]
    assert row["tuned"] <= 0.5 * row["original"]
    assert result["simulated"]["spike"]["influence_max"] < 0.01
    assert "keraal" not in result


def test_eval_tracker_rejects_bad_arguments(tmp_path, capsys):
    assert main(["eval-tracker", "--seeds", "0"]) == 2
    assert main(["eval-tracker", "--keraal", str(tmp_path / "missing")]) == 2
    assert main(["eval-tracker", "--seeds", "1", "--fit"]) == 2
    assert "not a folder" in capsys.readouterr().err
