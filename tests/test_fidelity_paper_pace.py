"""The paper as the oracle: the ``original`` preset on the ``paper_pace`` scenario reproduces
the seed cell's published figures (Fig. 9/10 of the seed paper).

The paper's two folds: following error along the fold axis against the Kalman estimate
3.28 cm and 3.27 cm; the robot's end effector travelled ≈ 245 of the hand's 250 mm and ≈ 340
of 350 mm (seed-system-facts.md §9, Fold3/Fold6). The band accepted here is 1.5–5.0 cm RMS per
fold, both folds completed, and the robot's travel ≥ 90 % of the hand's along the fold axis.
One seed (a full run takes a few minutes); ``drake-fold compare --scenario paper_pace`` gives
the 10-seed figures in docs/fidelity.md.
"""

from __future__ import annotations

import pytest

from drake_fold.control.presets import load_preset
from drake_fold.report import compute_metrics
from drake_fold.scenario import load_scenario
from drake_fold.simulation import run_simulation

pytestmark = pytest.mark.slow

#: The paper's band for the following error against the estimate [cm] (it measured 3.28/3.27).
PAPER_BAND_CM = (1.5, 5.0)
SEED = 1


@pytest.fixture(scope="module")
def original_run():
    scenario = load_scenario("paper_pace")
    scenario.seed = SEED
    result = run_simulation(scenario, load_preset("original"), record=False, progress=False)
    return compute_metrics(result)


def test_original_lands_in_the_papers_band(original_run):
    m = original_run
    assert m["completed"], [f["completed"] for f in m["folds"]]
    for f in m["folds"]:
        rms = f["following_error_vs_estimate_cm"]["rms"]
        assert PAPER_BAND_CM[0] <= rms <= PAPER_BAND_CM[1], (f["index"], rms)
        # the paper's pace: 1-2 cm/s (Fold3: 250 mm in 24 s, Fold6: 350 mm in 21 s)
        assert 0.5 <= f["operator_speed_cm_s"] <= 2.5, f["operator_speed_cm_s"]
    fold1 = m["folds"][0]
    assert fold1["robot_travel_cm"] >= 0.9 * fold1["hand_travel_cm"], fold1


def test_original_travels_as_far_as_the_hand_on_fold_two(original_run):
    # Near the edge: the 10-seed mean is 0.91 and single seeds span 0.72-0.99 (docs/fidelity.md)
    f = original_run["folds"][1]
    assert f["robot_travel_cm"] >= 0.9 * f["hand_travel_cm"], f


def test_original_stays_within_every_limit(original_run):
    s = original_run["safety"]
    preset = load_preset("original")
    assert s["max_joint_velocity_fraction"] <= 1.0
    assert s["max_ee_speed_mps"] <= preset.safety.ee_speed_limit
    assert s["max_tension_n"] <= preset.safety.tension_limit
