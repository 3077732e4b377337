"""Tool poses by Drake's IK (control.reach), checked against the DH kinematics (a second model)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_fold import kinematics
from drake_fold.control.presets import load_preset
from drake_fold.control.reach import ReachModel
from drake_fold.control.reach_poses import NO_TILT, PlanReach, PoseReach, ToolPose, tilt_angle_deg
from drake_fold.scenario import load_scenario

CLOTH_Z = 0.202  # table top 0.20 m + the cloth
SHOULDER = np.array([0.0, 0.0, 0.31])  # LWR IV+: joint 2 is 0.31 m above the base


@pytest.fixture(scope="module")
def model() -> ReachModel:
    return ReachModel(load_scenario("seed_layout"), load_preset("default").reach)


def _tool_axis(q) -> np.ndarray:
    return kinematics.grasp_point_pose(np.asarray(q))[:3, 2]


def test_the_seed_layouts_far_corner_needs_a_tilt_inside_the_cone(model):
    far = ToolPose("grasp", (0.765, 0.23, CLOTH_Z), math.atan2(-1.0, -1.0))
    assert not model.solve(far, NO_TILT).feasible  # straight down it is out of reach
    r = model.solve(far)
    assert r.feasible
    X = kinematics.grasp_point_pose(np.asarray(r.q))  # the DH chain, not the SDF
    tol = model.preset.position_tolerance
    np.testing.assert_allclose(X[:3, 3], far.p_W, atol=tol * 1.01)
    tilt = math.degrees(math.acos(-X[2, 2]))
    assert 0.5 < tilt <= model.preset.tool_cone_deg + 0.1
    heading = math.atan2(X[1, 0], X[0, 0])
    assert abs((heading - far.yaw + math.pi) % (2 * math.pi) - math.pi) < math.radians(
        model.preset.tool_cone_deg + model.preset.heading_tolerance_deg)
    assert tilt_angle_deg(model.relative_tilt(r)) == pytest.approx(tilt, abs=model.preset
                                                                  .heading_tolerance_deg)


def test_a_near_corner_is_reached_straight_down(model):
    near = ToolPose("grasp", (0.50, -0.23, CLOTH_Z), math.atan2(1.0, -1.0))
    r = model.solve(near, NO_TILT)
    assert r.feasible
    assert _tool_axis(r.q) @ [0.0, 0.0, -1.0] > math.cos(math.radians(1.1))


def test_out_of_reach_reports_at_least_the_geometric_shortfall(model):
    # Fully stretched (q = 0) the grasp point is the farthest it gets from the shoulder.
    reach = float(np.linalg.norm(kinematics.grasp_point_pose(np.zeros(7))[:3, 3] - SHOULDER))
    p = np.array([1.15, 0.0, CLOTH_Z])
    r = model.solve(ToolPose("grasp", tuple(p), math.pi))
    assert not r.feasible
    assert r.shortfall_m >= np.linalg.norm(p - SHOULDER) - reach - 1e-3
    assert r.shortfall_m < 0.5


def test_a_plan_keeps_one_tilt_and_names_the_pose_out_of_reach(model):
    yaw = math.atan2(-1.0, -1.0)
    ok = model.check([ToolPose("grasp", (0.765, 0.23, CLOTH_Z), yaw),
                      ToolPose("pre-grasp", (0.765, 0.23, CLOTH_Z + 0.035), yaw),
                      ToolPose("place", (0.51, 0.23, CLOTH_Z + 0.015), yaw)])
    assert ok.feasible and ok.tilt_wxyz != NO_TILT
    assert ok.describe().startswith("reachable (tool tilt")
    for v in ok.poses:  # every pose at the fold's one tilt (within the IK's tolerance)
        X = kinematics.grasp_point_pose(np.asarray(v.q))
        np.testing.assert_allclose(X[:3, 3], v.pose.p_W, atol=1.01e-3)
    bad = model.check([ToolPose("grasp", (0.765, 0.23, CLOTH_Z), yaw),
                       ToolPose("release", (1.15, 0.23, CLOTH_Z + 0.1), yaw)])
    assert not bad.feasible and bad.worst.pose.name == "release"
    assert bad.describe().startswith("release out of reach by ")


def test_verdict_text_without_drake():
    pose = ToolPose("pre-grasp", (0.9, 0.0, 0.3), 0.0)
    v = PlanReach((PoseReach(pose, False, 0.042), PoseReach(ToolPose("grasp", (0.9, 0, 0.2), 0.0),
                                                            False, 0.011)))
    assert v.describe() == "pre-grasp out of reach by 4.2 cm (also grasp)"
    assert tilt_angle_deg(NO_TILT) == 0.0
    c, s = math.cos(math.radians(10)), math.sin(math.radians(10))
    assert tilt_angle_deg((c, s, 0.0, 0.0)) == pytest.approx(20.0)
