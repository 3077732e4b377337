"""Every shipped controller preset runs the two-fold scenario in the simulated cell.

The ``default`` preset's full run is checked in ``test_simulate_report.py``; here the others run
the same scenario (seed 0) and must grasp the right corner, stay within every safety limit and
end fold 1 in order. The ``admittance`` preset must finish it. The ``original`` presets (the
seed's follower: a 1.125 Hz tick, at most 47 mm per tick, so at most 5.3 cm/s) cannot keep up
with this scenario's 15 cm/s operator, who does not wait for the robot: for them fold 1 must
end either completed or in a hold the task logged with its cause. Their fidelity to the paper
is tested at the paper's pace in ``test_fidelity_paper_pace.py``.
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
    # Only fold 1 is judged: the run ends 1 s after it.
    result = run_simulation(scenario, preset, record=False, progress=False, stop_after_folds=1)
    m = compute_metrics(result)
    assert m["controller"] == name
    assert result.sim_time < scenario.duration_limit
    assert m["folds"][0]["grasp_success"]
    assert m["folds"][0]["robot_corner_correct"]
    if name.startswith("original"):
        collaborate_ends = [e for e in result.task_events if e["from"] == "Collaborate"]
        assert collaborate_ends, "fold 1 never left Collaborate"
        end = collaborate_ends[0]
        assert end["to"] in ("Release", "Hold"), end
        assert m["folds"][0]["completed"] or (end["to"] == "Hold" and end["reason"])
    else:
        assert m["folds"][0]["completed"]
    assert m["safety"]["max_joint_velocity_fraction"] <= 1.0
    assert m["safety"]["max_ee_speed_mps"] <= preset.safety.ee_speed_limit
    assert m["safety"]["max_tension_n"] <= preset.safety.tension_limit
    assert np.all(np.isfinite(result.logs["q_cmd"]))
    assert result.task_events[0]["from"] == "Setup"
