"""Cloth model: geometry, corner labels, statics (hang, friction), grasps, two scripted folds."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_fold.config.fabric import FabricConfig
from drake_fold.config.validation import ConfigError
from drake_fold.scenario import Scenario, scenario_from_text
from drake_fold.sim.cloth.core import Attachments, ClothParams, ClothSolver
from drake_fold.sim.cloth.fabric import TRUTH_SUMMARY_NAMES, fabric_from_scenario
from drake_fold.sim.cloth.geometry import (
    CORNER_NAMES,
    default_kinect_pose,
    label_corners,
    make_cloth_grid,
    rest_positions_world,
)
from drake_fold.sim.cloth.script import GraspPlan, ScriptedGrasps, hold, line, two_fold_plans

G = 9.81


def _params(cfg: FabricConfig, table=0.2, lo=(-5.0, -5.0), hi=(5.0, 5.0)) -> ClothParams:
    return ClothParams(cfg.thickness, cfg.stretch_stiffness, cfg.shear_stiffness,
                       cfg.bend_stiffness, cfg.damping, cfg.air_drag, cfg.friction,
                       cfg.self_friction, cfg.grasp_stiffness, cfg.grasp_damping, table, lo, hi,
                       cfg.iterations)


def _diagram(plans, scenario=None):
    sc = scenario or Scenario()
    builder = DiagramBuilder()
    fabric = builder.AddSystem(fabric_from_scenario(sc))
    grasps = builder.AddSystem(ScriptedGrasps(plans))
    builder.Connect(grasps.points_port, fabric.grasp_points_port)
    builder.Connect(grasps.closed_port, fabric.grasp_closed_port)
    sim = Simulator(builder.Build())
    return sim, fabric, fabric.GetMyContextFromRoot(sim.get_context())


# ----------------------------------------------------------------------------- geometry
def test_grid_mass_and_springs():
    grid = make_cloth_grid((0.3, 0.5), (13, 21), 0.4)
    assert grid.masses.sum() == pytest.approx(0.4 * 0.3 * 0.5)
    assert len(grid.stretch_edges) == 12 * 21 + 13 * 20
    assert len(grid.shear_edges) == 2 * 12 * 20
    assert len(grid.triangles) == 2 * 12 * 20
    x = np.column_stack([grid.rest_xy, np.zeros(grid.num_particles)])
    e = grid.stretch_edges
    np.testing.assert_allclose(np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1), grid.stretch_rest)
    with pytest.raises(ValueError):
        make_cloth_grid((0.3, 0.5), (2, 21), 0.4)


def test_default_overhead_kinect_corner_labels():
    """Default overhead Kinect: BR = (x min, y min), BL = (x min, y max), TL = (x max, y max),
    TR = (x max, y min) in W."""
    grid = make_cloth_grid((0.3, 0.5), (13, 21), 0.4)
    x = rest_positions_world(grid, RigidTransform([0.52, 0.0, 0.2]), 0.001)
    corners = x[grid.grid_corner_indices()]
    perm = label_corners(corners, default_kinect_pose((0.52, 0.0, 1.5)))
    labelled = corners[perm]
    expected = {"BR": (0.37, -0.25), "BL": (0.37, 0.25), "TL": (0.67, 0.25), "TR": (0.67, -0.25)}
    for name, p in zip(CORNER_NAMES, labelled, strict=True):
        np.testing.assert_allclose(p[:2], expected[name], atol=1e-9)
    # A camera turned half about its axis sees the opposite corners as "bottom".
    turned = default_kinect_pose((0.52, 0.0, 1.5), (180.0, 0.0, -90.0))
    relabelled = corners[label_corners(corners, turned)]
    np.testing.assert_allclose(relabelled[0, :2], expected["TL"], atol=1e-9)
    with pytest.raises(ValueError):
        label_corners(corners, default_kinect_pose((0.52, 0.0, 0.0)))


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="fabric.grasp_radius"):
        scenario_from_text("fabric: {grasp_radius: -1.0}")
    with pytest.raises(ConfigError, match="fabric.iterations"):
        scenario_from_text("fabric: {iterations: 0}")


# ----------------------------------------------------------------------------- statics
def test_flat_cloth_rests_without_drift():
    cfg = FabricConfig()
    grid = make_cloth_grid(cfg.size, cfg.resolution, cfg.areal_density)
    solver = ClothSolver(grid, _params(cfg), cfg.update_period)
    x0 = rest_positions_world(grid, RigidTransform([0.52, 0, 0.2]), 0.5 * cfg.thickness)
    x, v = x0.copy(), np.zeros_like(x0)
    for _ in range(200):
        x, v, _ = solver.step(x, v, Attachments.empty())
    assert np.abs(x - x0).max() < 1e-6
    assert np.abs(v).max() < 1e-6


def test_drag_force_is_coulomb_friction():
    """Pulling the cloth slowly across the table takes μ·m·g."""
    cfg = FabricConfig()
    grid = make_cloth_grid(cfg.size, cfg.resolution, cfg.areal_density)
    h = cfg.update_period
    solver = ClothSolver(grid, _params(cfg), h)
    x = rest_positions_world(grid, RigidTransform([0.52, 0, 0.2]), 0.5 * cfg.thickness)
    v = np.zeros_like(x)
    c = grid.index(grid.nx - 1, grid.ny // 2)
    g0, vel = x[c].copy(), np.array([0.05, 0.0, 0.0])
    forces = []
    for s in range(int(2.0 / h)):
        att = Attachments(np.array([c]), (g0 + vel * s * h)[None], vel[None], np.zeros(1, int))
        x, v, f = solver.step(x, v, att)
        forces.append(f[0])
    f_mean = np.mean(forces[-100:], axis=0)
    assert -f_mean[0] == pytest.approx(cfg.friction * grid.masses.sum() * G, rel=0.05)


def test_hanging_corner_force_equals_cloth_weight():
    sc = Scenario()
    hx, hy = 0.5 * sc.fabric.size[0], 0.5 * sc.fabric.size[1]
    cx, cy = sc.cell.fabric_center_xy
    p0 = np.array([cx + hx, cy + hy, sc.cell.table_top_height + 0.5 * sc.fabric.thickness])
    p1 = p0 + [0.0, 0.0, 0.75]
    plan = GraspPlan(segments=[(0.0, 0.2, hold(p0)), (0.3, 1.8, line(p0, p1)),
                               (1.8, 6.0, hold(p1))], closed=[(0.1, 10.0)])
    sim, fabric, ctx = _diagram([plan, GraspPlan([(0.0, 1.0, hold(p0 + [0, 0, 1.0]))], [])])
    sim.AdvanceTo(4.0)
    samples = []
    for k in range(100):
        sim.AdvanceTo(4.0 + 0.01 * (k + 1))
        samples.append(np.array(fabric.attachment_forces_port.Eval(ctx))[:3])
    f = np.mean(samples, axis=0)
    weight = fabric.grid.masses.sum() * G
    assert fabric.grasp_held_port.Eval(ctx)[0] == fabric.corner_indices[CORNER_NAMES.index("TL")]
    assert fabric.grasp_held_port.Eval(ctx)[1] == -1
    assert -f[2] == pytest.approx(weight, rel=0.05)
    assert np.hypot(f[0], f[1]) < 0.05 * weight
    assert fabric.truth_summary_port.Eval(ctx)[0] == 0.0


# ----------------------------------------------------------------------------- grasps
def test_grasp_out_of_reach_holds_nothing_and_nan_opens():
    sc = Scenario()
    far = np.array([0.0, 0.0, 1.0])
    plans = [GraspPlan([(0.0, 1.0, hold(far))], [(0.0, 1.0)]),
             GraspPlan([(0.0, 1.0, hold([np.nan, 0.0, 0.0]))], [(0.0, 1.0)])]
    sim, fabric, ctx = _diagram(plans, sc)
    sim.AdvanceTo(0.1)
    np.testing.assert_array_equal(fabric.grasp_held_port.Eval(ctx), [-1, -1])
    np.testing.assert_array_equal(fabric.attachment_forces_port.Eval(ctx), np.zeros(6))
    assert np.all(np.isfinite(fabric.particles_port.Eval(ctx)))
    assert fabric.gripper_spatial_forces_port.Eval(ctx) == []


def test_release_on_open():
    sc = Scenario()
    cx, cy = sc.cell.fabric_center_xy
    p0 = np.array([cx - 0.15, cy - 0.25, sc.cell.table_top_height + 0.001])
    plan = GraspPlan([(0.0, 0.1, hold(p0)), (0.1, 0.5, line(p0, p0 + [0, 0, 0.1])),
                      (0.5, 2.0, hold(p0 + [0, 0, 0.1]))], closed=[(0.05, 0.6)])
    sim, fabric, ctx = _diagram([plan, GraspPlan([(0.0, 1.0, hold([0, 0, 2.0]))], [])], sc)
    sim.AdvanceTo(0.55)
    br = fabric.corner_indices[CORNER_NAMES.index("BR")]
    assert fabric.grasp_held_port.Eval(ctx)[0] == br
    assert fabric.positions(ctx)[br, 2] > sc.cell.table_top_height + 0.09
    sim.AdvanceTo(2.0)
    assert fabric.grasp_held_port.Eval(ctx)[0] == -1
    assert fabric.positions(ctx)[br, 2] < sc.cell.table_top_height + 0.01  # fell back


def test_truth_summary_names_match_port():
    fabric = fabric_from_scenario(Scenario())
    assert fabric.truth_summary_port.size() == len(TRUTH_SUMMARY_NAMES)


# ----------------------------------------------------------------------------- two folds
def test_two_scripted_folds_land_on_their_targets():
    sc = Scenario()
    plans, checks = two_fold_plans(tuple(sc.cell.fabric_center_xy), tuple(sc.fabric.size),
                                   sc.cell.table_top_height, sc.fabric.thickness)
    sim, fabric, ctx = _diagram(plans, sc)
    t_cloth = sc.fabric.thickness
    max_pen, t = 0.0, 0.0
    corner_xy_at_start = fabric.corners_port.Eval(ctx).reshape(4, 3)[:, :2].copy()
    for t_check, targets in checks:
        while t < t_check - 1e-9:
            t = min(t_check, t + 0.1)
            sim.AdvanceTo(t)
            summary = fabric.truth_summary_port.Eval(ctx)
            assert np.all(np.isfinite(fabric.particles_port.Eval(ctx)))
            max_pen = max(max_pen, summary[0])
        corners = fabric.corners_port.Eval(ctx).reshape(4, 3)
        for name, xy in targets.items():
            p = corners[CORNER_NAMES.index(name)]
            assert np.linalg.norm(p[:2] - np.asarray(xy)) < 0.03, (t_check, name, p)
        assert fabric.truth_summary_port.Eval(ctx)[3] < 0.05  # settled
    # The corners that were not moved by fold 1 stayed (the cloth did not slide away).
    assert np.linalg.norm(corners[CORNER_NAMES.index("BR")][:2] - corner_xy_at_start[0]) < 0.03
    assert max_pen <= t_cloth
    # Four layers are stacked at the end: the top corner sits about 3 thicknesses higher.
    top = corners[CORNER_NAMES.index("TL")][2] - sc.cell.table_top_height
    assert 2.0 * t_cloth < top < 5.0 * t_cloth


# ----------------------------------------------------------------------------- plant coupling
def test_add_fabric_applies_the_grasp_force_to_the_gripper_body():
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.multibody.tree import SpatialInertia, UnitInertia

    from drake_fold.sim.cloth.fabric import add_fabric

    sc = Scenario()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    body = plant.AddRigidBody("gripper", SpatialInertia(1.0, np.zeros(3),
                                                        UnitInertia.SolidSphere(0.05)))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    fabric = add_fabric(builder, plant, scene_graph, sc, "gripper")
    cx, cy = sc.cell.fabric_center_xy
    p0 = np.array([cx + 0.15, cy + 0.25, sc.cell.table_top_height + 0.001])
    p1 = p0 + [0.0, 0.0, 0.3]
    plans = [GraspPlan([(0.0, 0.1, hold(p0)), (0.1, 0.6, line(p0, p1)), (0.6, 5.0, hold(p1))],
                       [(0.05, 5.0)]),
             GraspPlan([(0.0, 1.0, hold([0.0, 0.0, 2.0]))], [])]
    grasps = builder.AddSystem(ScriptedGrasps(plans))
    builder.Connect(grasps.points_port, fabric.grasp_points_port)
    builder.Connect(grasps.closed_port, fabric.grasp_closed_port)
    sim = Simulator(builder.Build())
    root = sim.get_context()
    X_WB = RigidTransform(RollPitchYaw(0.3, -0.2, 1.0), [0.5, 0.1, 0.6])
    plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(root), body, X_WB)
    sim.AdvanceTo(1.0)
    fctx = fabric.GetMyContextFromRoot(root)
    forces = fabric.gripper_spatial_forces_port.Eval(fctx)
    assert len(forces) == 1
    efs = forces[0]
    assert efs.body_index == body.index()
    f = np.array(fabric.attachment_forces_port.Eval(fctx))[:3]
    np.testing.assert_allclose(efs.F_Bq_W.translational(), f)
    assert f[2] < -0.1  # the lifted cloth pulls the gripper down
    X_WB_now = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(root), body)
    np.testing.assert_allclose(X_WB_now @ efs.p_BoBq_B, p1, atol=1e-9)
    # The plant feels it: the free body (no gravity) accelerates along the cloth's pull.
    v = plant.EvalBodySpatialVelocityInWorld(plant.GetMyContextFromRoot(root), body)
    assert v.translational()[2] < 0.0


def test_resting_cloth_sleeps_exactly_and_wakes_on_a_grasp():
    sc = Scenario()
    cx, cy = sc.cell.fabric_center_xy
    p0 = np.array([cx - 0.15, cy - 0.25, sc.cell.table_top_height + 0.001])
    plan = GraspPlan([(0.0, 0.5, hold(p0)), (0.5, 1.0, line(p0, p0 + [0, 0, 0.1])),
                      (1.0, 2.0, hold(p0 + [0, 0, 0.1]))], closed=[(0.45, 2.0)])
    sim, fabric, ctx = _diagram([plan, GraspPlan([(0.0, 1.0, hold([0, 0, 2.0]))], [])], sc)
    x0 = fabric.positions(ctx).copy()
    sim.AdvanceTo(0.4)
    assert ctx.get_discrete_state(fabric._asleep).get_value()[0] == 1.0
    np.testing.assert_array_equal(fabric.positions(ctx), x0)
    sim.AdvanceTo(1.0)
    assert ctx.get_discrete_state(fabric._asleep).get_value()[0] == 0.0
    assert fabric.positions(ctx)[:, 2].max() > sc.cell.table_top_height + 0.09


def test_pinch_slips_above_the_max_force():
    from drake_fold.sim.cloth.grasp import slip_offsets

    held = np.array([[5, -1]])
    offsets = np.zeros((1, 2, 3))
    x = np.zeros((10, 3))
    x[5] = [0.0, 0.0, -0.02]  # 2 cm below the grasp point: 40 N at 2000 N/m
    out = slip_offsets(held, offsets, x, np.zeros((1, 3)), 2000.0, 10.0)
    np.testing.assert_allclose(out[0, 0], [0.0, 0.0, -0.015])  # 5 mm left = 10 N
    np.testing.assert_array_equal(out[0, 1], 0.0)
    same = slip_offsets(held, offsets, x * 0.1, np.zeros((1, 3)), 2000.0, 10.0)
    np.testing.assert_array_equal(same, offsets)  # 4 N: holds


@pytest.mark.parametrize("scales,delays,offsets", [
    ((1.0187, 0.8950), (-0.027, 0.068), ((0.0036, -0.0008, 0.0013), (-0.0049, 0.0010, 0.0021))),
    ((1.08, 0.93), (-0.01, 0.19), ((0.006, 0.004, 0.001), (-0.004, -0.007, 0.002))),
], ids=["operator_faster", "operator_late"])
def test_unsynchronised_grasps_stay_bounded(scales, delays, offsets):
    """Grasps out of step (cases that once tangled and blew up): the cloth stays bounded."""
    from drake_fold.sim.cloth.script import WarpedPlan

    sc = Scenario()
    plans, _ = two_fold_plans(tuple(sc.cell.fabric_center_xy), tuple(sc.fabric.size),
                              sc.cell.table_top_height, sc.fabric.thickness)
    warped = [WarpedPlan(p, s, d + 0.3, o) for p, s, d, o in zip(plans, scales, delays, offsets,
                                                                strict=True)]
    sim, fabric, ctx = _diagram(warped, sc)
    t, max_speed = 0.0, 0.0
    while t < 13.5:
        t += 0.25
        sim.AdvanceTo(t)
        max_speed = max(max_speed, fabric.truth_summary_port.Eval(ctx)[3])
    x = fabric.positions(ctx)
    assert np.all(np.isfinite(x))
    assert max_speed < 4.0
    assert x[:, 2].max() < sc.cell.table_top_height + 0.05  # lying on the table, not flying
    assert fabric.truth_summary_port.Eval(ctx)[0] <= sc.fabric.thickness
