"""The models in models/ against the DH table and the datasheet limits."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from drake_fold import kinematics as kin
from drake_fold import model_gen
from drake_fold.kinematics import LWR4
from drake_fold.paths import models_dir
from drake_fold.plant_models import add_cell_models
from drake_fold.scenario import Scenario


@pytest.fixture(scope="module")
def arm_plant():
    plant = MultibodyPlant(0.0)
    models = add_cell_models(plant, Scenario(), gripper=True, scene=True)
    plant.Finalize()
    return plant, models


def test_flange_pose_matches_dh_table(arm_plant):
    plant, models = arm_plant
    ctx = plant.CreateDefaultContext()
    flange = plant.GetFrameByName("lwr_flange", models.arm)
    rng = np.random.default_rng(42)
    for _ in range(120):
        q = rng.uniform(kin.Q_MIN, kin.Q_MAX)
        plant.SetPositions(ctx, models.arm, q)
        X = flange.CalcPoseInWorld(ctx)
        X_dh = kin.forward_kinematics(q)
        assert np.linalg.norm(X.translation() - X_dh[:3, 3]) < 1e-6
        R_err = X.rotation().matrix().T @ X_dh[:3, :3]
        angle = np.arccos(np.clip((np.trace(R_err) - 1) / 2, -1, 1))
        assert angle < 1e-6


def test_zero_configuration_points_straight_up(arm_plant):
    plant, models = arm_plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, models.arm, np.zeros(7))
    p = plant.GetFrameByName("lwr_flange", models.arm).CalcPoseInWorld(ctx).translation()
    np.testing.assert_allclose(p, [0, 0, 1.1785], atol=1e-9)


def test_joint_limits_equal_datasheet(arm_plant):
    plant, models = arm_plant
    lo = np.deg2rad([-170, -120, -170, -120, -170, -120, -170])
    vmax = np.deg2rad([110, 110, 128, 128, 204, 184, 184])
    for i, name in enumerate(LWR4.joint_names):
        j = plant.GetJointByName(name, models.arm)
        assert j.position_lower_limits()[0] == pytest.approx(lo[i], abs=1e-9)
        assert j.position_upper_limits()[0] == pytest.approx(-lo[i], abs=1e-9)
        assert j.velocity_upper_limits()[0] == pytest.approx(vmax[i], abs=1e-9)
        assert j.velocity_lower_limits()[0] == pytest.approx(-vmax[i], abs=1e-9)


def test_masses_are_plausible(arm_plant):
    plant, models = arm_plant
    ctx = plant.CreateDefaultContext()
    assert plant.CalcTotalMass(ctx, [models.arm]) == pytest.approx(16.0, rel=1e-6)
    assert plant.CalcTotalMass(ctx, [models.ft_sensor]) == pytest.approx(0.255, rel=1e-6)
    assert plant.CalcTotalMass(ctx, [models.gripper]) == pytest.approx(0.81, rel=0.05)


def test_grasp_frame_matches_kinematics_constant(arm_plant):
    plant, models = arm_plant
    ctx = plant.CreateDefaultContext()
    q = np.deg2rad([10, -20, 30, 40, -50, 60, -70])
    plant.SetPositions(ctx, models.arm, q)
    X = plant.GetFrameByName("gripper_grasp_point").CalcPoseInWorld(ctx)
    np.testing.assert_allclose(X.GetAsMatrix4(), kin.grasp_point_pose(q), atol=1e-7)


def test_committed_models_equal_generator_output():
    for rel, fn in model_gen.GENERATED.items():
        assert (models_dir() / rel).read_text() == fn(), f"models/{rel} is stale: run " \
            "python -m drake_fold.model_gen"
