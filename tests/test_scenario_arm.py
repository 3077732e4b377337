"""The Scenario's arm: which one (arm.model), its model and kinematics, its driver config.

Expected values come from the arms' published specifications (link lengths, joint limits) and
from a second method (the MultibodyPlant of the generated model against the DH table)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from pydrake.multibody.plant import MultibodyPlant

from drake_fold import kinematics as kin
from drake_fold.config.validation import ConfigError
from drake_fold.model_directives import _check_arm_kinematics
from drake_fold.paths import scenarios_dir
from drake_fold.plant_models import add_cell_models
from drake_fold.scenario import load_scenario


def _variant(tmp_path, name: str = "iiwa14_cell", **changes) -> str:
    data = yaml.safe_load((scenarios_dir() / f"{name}.yaml").read_text())
    data.update(changes)
    path = tmp_path / "variant.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.fixture(scope="module")
def iiwa_plant():
    plant = MultibodyPlant(0.0)
    models = add_cell_models(plant, load_scenario("iiwa14_cell"), gripper=True, scene=False)
    plant.Finalize()
    return plant, models


def test_iiwa14_model_moves_its_flange_as_its_dh_table(iiwa_plant):
    plant, models = iiwa_plant
    assert models.arm_spec is kin.IIWA14
    ctx = plant.CreateDefaultContext()
    flange = plant.GetFrameByName("iiwa_flange", models.arm)
    rng = np.random.default_rng(7)
    for _ in range(60):
        q = rng.uniform(kin.IIWA14.q_min, kin.IIWA14.q_max)
        plant.SetPositions(ctx, models.arm, q)
        X = flange.CalcPoseInWorld(ctx).GetAsMatrix4()
        np.testing.assert_allclose(X, kin.forward_kinematics(q, kin.IIWA14), atol=1e-9)


def test_iiwa14_dimensions_and_limits_are_the_datasheets(iiwa_plant):
    plant, models = iiwa_plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, models.arm, np.zeros(7))
    p = plant.GetFrameByName("iiwa_flange", models.arm).CalcPoseInWorld(ctx).translation()
    # straight up: base to A2 360 mm + A2 to A4 420 mm + A4 to A6 400 mm + A6 to flange 126 mm
    np.testing.assert_allclose(p, [0.0, 0.0, 0.36 + 0.42 + 0.40 + 0.126], atol=1e-12)
    limits = [170, 120, 170, 120, 170, 120, 175]
    speeds = [85, 85, 100, 75, 130, 135, 135]
    for i, joint in enumerate(models.arm_joints(plant)):
        assert joint.position_upper_limits()[0] == pytest.approx(np.deg2rad(limits[i]))
        assert joint.position_lower_limits()[0] == pytest.approx(-np.deg2rad(limits[i]))
        assert joint.velocity_upper_limits()[0] == pytest.approx(np.deg2rad(speeds[i]))


def test_compiled_chain_of_either_arm_equals_the_plain_dh_product():
    rng = np.random.default_rng(3)
    for arm in kin.ARMS.values():
        for _ in range(20):
            q = rng.uniform(arm.q_min, arm.q_max)
            R, p, J = kin.grasp_kinematics_arrays(q, arm)
            X = kin.grasp_point_pose(q, arm)
            np.testing.assert_allclose(R, X[:3, :3], atol=1e-12)
            np.testing.assert_allclose(p, X[:3, 3], atol=1e-12)
            np.testing.assert_allclose(J, kin.grasp_point_jacobian(q, arm), atol=1e-12)


def test_iiwa14_start_pose_holds_the_tool_where_the_lwr_does():
    lwr, iiwa = load_scenario("two_folds"), load_scenario("iiwa14_cell")
    X_lwr = kin.grasp_point_pose(np.deg2rad(lwr.arm.initial_q_deg), kin.LWR4)
    X_iiwa = kin.grasp_point_pose(np.deg2rad(iiwa.arm.initial_q_deg), kin.IIWA14)
    np.testing.assert_allclose(X_iiwa[:3, 3], X_lwr[:3, 3], atol=2e-3)
    np.testing.assert_allclose(X_iiwa[:3, :3], X_lwr[:3, :3], atol=2e-3)


def test_a_model_that_is_not_the_named_arm_is_refused():
    # the LWR's model under the iiwa's DH table: the flange is elsewhere
    plant = MultibodyPlant(0.0)
    models = add_cell_models(plant, None, gripper=False, scene=False)
    plant.Finalize()
    wrong = kin.ArmSpec(name="x", model="lwr", prefix="lwr", title="x", dh_d=kin.IIWA14.dh_d,
                        dh_alpha=kin.LWR4.dh_alpha, q_max_deg=kin.LWR4.q_max_deg,
                        v_max_deg=kin.LWR4.v_max_deg, effort_max=kin.LWR4.effort_max,
                        source="test")
    flange = plant.GetFrameByName("lwr_flange", models.arm)
    joints = models.arm_joints(plant)
    with pytest.raises(ConfigError, match="does not move its flange"):
        _check_arm_kinematics(plant, plant.CreateDefaultContext(), flange, joints, wrong)


@pytest.mark.parametrize("changes, message", [
    ({"arm": {"model": "lwr4"}}, "no model instance named 'lwr'"),
    ({"arm": {"model": "ur5"}}, "arm.model"),
    ({"arm": {"model": "iiwa14", "initial_q_deg": [0, 0, 0, 0, 0, 0, 174]}}, None),
    ({"arm": {"model": "lwr4", "initial_q_deg": [0, 0, 0, 0, 0, 0, 172]}}, "initial_q_deg"),
    ({"model_drivers": {"lwr": {"control_mode": "position_only"}}}, "model_drivers.lwr"),
    ({"model_drivers": {"reflex": {"control_mode": "position_only"}}},
     "drives the arm, model 'iiwa'"),
    ({"model_drivers": {"iiwa": {"control_mode": "torque_only"}}},
     "model_drivers.iiwa.control_mode"),
    ({"model_drivers": {"iiwa": {"control_mode": "position_only", "lcm_bus": "robot"}}},
     "model_drivers.iiwa.lcm_bus"),
    ({"model_drivers": {"iiwa": {"control_mode": "position_only", "hand_model_name": "wsg"}}},
     "hand_model_name"),
    ({"model_drivers": {"iiwa": {"no_such_key": 1}}}, "no_such_key"),
    ({"lcm_buses": {"default": {"lcm_url": " "}}}, "lcm_buses.default.lcm_url"),
    ({"lcm_url": "memq://"}, "moved to lcm_buses.default.lcm_url"),
])
def test_arm_and_driver_keys_are_checked_at_load(tmp_path, changes, message):
    path = _variant(tmp_path, **changes)
    if changes.get("arm", {}).get("model") == "lwr4" and "initial_q_deg" in changes["arm"]:
        path = _variant(tmp_path, name="two_folds", **changes)
    if message is None:  # within the iiwa's ±175° on joint 7 (the LWR's is ±170°)
        assert load_scenario(path).arm.initial_q_deg[6] == 174
        return
    with pytest.raises(ConfigError, match=message):
        load_scenario(path)


@pytest.mark.slow
def test_iiwa14_cell_folds_twice(tmp_path):
    from drake_fold.cli import main

    out = tmp_path / "run"
    assert main(["simulate", "--scenario", "iiwa14_cell", "--no-replay",
                 "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"] and len(m["folds"]) == 2
    assert all(f["completed"] for f in m["folds"])
    assert m["safety"]["events"] == []
    assert m["safety"]["max_joint_velocity_fraction"] < 1.0  # of the iiwa's own limits
    assert all(f["following_error_cm"]["rms"] < 3.3 for f in m["folds"])  # the seed's figure
