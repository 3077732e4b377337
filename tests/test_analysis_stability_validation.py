"""Time-domain validation of the linear predictions and the ``analyze stability`` CLI."""

from __future__ import annotations

import json

import numpy as np

from drake_fold.analysis.stability.cloth import cloth_stiffness_range
from drake_fold.analysis.stability.presets import parameters_from_preset
from drake_fold.analysis.stability.report import mpc_limits
from drake_fold.analysis.stability.validation import simulate_points, validate_grid
from drake_fold.cli import main
from drake_fold.control.presets import load_preset


def test_default_preset_agreement_on_100_points():
    pr = load_preset("default")
    p = parameters_from_preset(pr, cloth_stiffness_range().nominal)
    v = validate_grid(p, np.geomspace(0.3, 10.0, 10), np.linspace(0.0, 0.4, 10),
                      mpc_limits(pr), 16.0)
    assert v.points >= 100
    assert v.agreement >= 0.95
    assert 0 < v.predicted_stable.sum() < v.points  # both outcomes occur on the grid


def test_simulation_diverges_beyond_and_converges_within_the_limit():
    pr = load_preset("admittance")
    p = parameters_from_preset(pr, cloth_stiffness_range().nominal)
    conv, hist = simulate_points(p, np.array([0.5, 10.0]), np.array([0.0, 0.3]), None, 16.0)
    assert conv[0] and not conv[1]
    assert np.ptp(hist[-100:, 1]) > 1.0  # a sustained oscillation of the tension [N]


def test_cli_prints_table_and_writes_json(tmp_path, capsys):
    rc = main(["analyze", "stability", "--controller", "original", "--grid", "4",
               "--no-plots", "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "preset" in out and "GM [dB]" in out and "PM [deg]" in out and "DM [ms]" in out
    assert "original" in out and "validation:" in out
    data = json.loads((tmp_path / "stability.json").read_text())
    (entry,) = data["presets"]
    assert set(entry) >= {"name", "stable", "gain_margin_db", "phase_margin_deg",
                          "delay_margin_ms", "spectral_radius"}
    assert entry["name"] == "original" and entry["stable"] is True
    assert data["validation"]["points"] == 8 * 2
    assert 0.0 <= data["validation"]["agreement"] <= 1.0


def test_cli_rejects_bad_values(tmp_path, capsys):
    assert main(["analyze", "stability", "--cloth-stiffness", "-5", "--out",
                 str(tmp_path)]) == 2
    assert "cloth-stiffness" in capsys.readouterr().err
