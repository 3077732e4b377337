"""Every shipped controller preset runs the two-fold scenario in the simulated cell.

The ``default`` preset's full run is checked in ``test_simulate_report.py``; here the others run
the same scenario (seed 0) and must stay within every safety limit and finish fold 1.
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_fold.control.presets import list_presets, load_preset
from drake_fold.report import compute_metrics
from drake_fold.scenario import load_scenario
from drake_fold.simulation import run_simulation

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", [n for n in list_presets() if n != "default"])
def test_preset_runs_the_two_fold_scenario_within_the_limits(name):
    preset = load_preset(name)
    scenario = load_scenario("two_folds")
    result = run_simulation(scenario, preset, record=False, progress=False)
    m = compute_metrics(result)
    assert m["controller"] == name
    assert m["folds"][0]["grasp_success"] and m["folds"][0]["completed"]
    assert m["folds"][0]["robot_corner_correct"]
    assert m["safety"]["max_joint_velocity_fraction"] <= 1.0
    assert m["safety"]["max_ee_speed_mps"] <= preset.safety.ee_speed_limit
    assert m["safety"]["max_tension_n"] <= preset.safety.tension_limit
    assert np.all(np.isfinite(result.logs["q_cmd"]))
    assert result.task_events[0]["from"] == "Setup"
