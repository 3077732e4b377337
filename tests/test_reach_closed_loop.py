"""The seed cell's own layout in closed loop: fold 1's far corner needs a tilted tool (slow)."""

from __future__ import annotations

import re

import pytest

from drake_fold.report import compute_metrics
from drake_fold.scenario import load_scenario
from drake_fold.simulation import run_simulation

pytestmark = pytest.mark.slow


def test_seed_layout_folds_its_far_corner_with_a_tilted_grasp():
    """Fold 1 (the far corner; both folds: docs/decision.md, ``simulate --scenario
    seed_layout``), to keep the suite short."""
    scenario = load_scenario("seed_layout")
    scenario.duration_limit = 27.0  # fold 1 ends (Release → Setup) at about 24.5 s
    result = run_simulation(scenario, record=False, progress=False)
    m = compute_metrics(result)
    fold = m["folds"][0]
    assert fold["completed"] and fold["robot_corner_correct"], result.task_events[-1]
    decided = [e["reason"] for e in result.task_events if e["from"] == "Decide"]
    tilts = [float(re.search(r"tool tilt (\d+)°", r).group(1)) for r in decided]
    assert max(tilts) >= 5.0, decided  # the far corner is out of reach straight down
    assert max(tilts) <= load_preset_cone()
    assert not [e for e in result.task_events if "not reached" in e["reason"]]
    assert m["safety"]["max_ee_speed_mps"] <= 0.25


def load_preset_cone() -> float:
    from drake_fold.control.presets import load_preset

    return load_preset("default").reach.tool_cone_deg
