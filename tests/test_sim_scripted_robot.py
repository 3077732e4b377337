"""The pre-computed robot's pure parts: IK, gripper timing, operator replay, fold planning."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_fold.kinematics import grasp_point_pose
from drake_fold.scenario import load_scenario
from drake_fold.sim.cloth.fabric import fabric_from_scenario
from drake_fold.sim.operator.core import Phase, neighbours
from drake_fold.sim.operator.script import pinch
from drake_fold.sim.operator.system import Operator, script_params
from drake_fold.station.scripted_robot import (
    PINCH_COMMAND,
    RobotScript,
    down_rotation,
    first_entry,
    joint_path,
    mirror_in_fold_line,
    replay_operator,
    solve_ik,
)
from drake_fold.station.scripted_station import plan_for_scenario

Q0 = np.deg2rad([0.0, -16.1, 0.0, 70.0, 0.0, -93.9, 0.0])


def _scenario(**operator):
    sc = load_scenario("two_folds")
    sc.operator.standing_position = [1.22, 0.08, -0.70]
    for k, v in operator.items():
        setattr(sc.operator, k, v)
    return sc


def test_down_rotation_points_z_down_with_x_at_yaw():
    R = down_rotation(0.7)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [np.cos(0.7), np.sin(0.7), 0], atol=1e-12)


def test_ik_reaches_cloth_corners_and_rejects_out_of_reach():
    R = down_rotation(np.pi)
    for p in ([0.67, -0.25, 0.223], [0.37, 0.25, 0.32], [0.52, 0.0, 0.4]):
        q, err = solve_ik(np.array(p), R, Q0, Q0)
        X = grasp_point_pose(q)
        assert err < 1e-6
        np.testing.assert_allclose(X[:3, 3], p, atol=1e-6)
        np.testing.assert_allclose(X[:3, :3], R, atol=1e-5)
    with pytest.raises(ValueError, match="IK failed"):
        joint_path(np.array([0.0]), np.array([[1.5, 0.0, 0.3]]), np.pi, Q0)


def test_gripper_closed_flag_follows_the_slewed_motors():
    script = RobotScript([], [(0.0, np.zeros(5)), (1.0, PINCH_COMMAND), (3.0, np.zeros(5))],
                         motor_speed=2.0, table=0.2)
    np.testing.assert_allclose(script.motor_angles(1.5), [1.0, 1.0, 1.0, 0, 0])
    np.testing.assert_allclose(script.motor_angles(2.5), PINCH_COMMAND)
    # 1.2 rad at 2 rad/s: closed 0.6 s after the command, open again 0.4 s after "open".
    assert not script.closed(1.59) and script.closed(1.61)
    assert script.closed(3.39) and not script.closed(3.41)


def test_replay_matches_the_operator_system():
    """The offline replay enters each phase at the same update as the Operator LeafSystem."""
    sc = _scenario()
    params = script_params(sc.operator, 5, sc.cell.table_top_height)
    corners = fabric_from_scenario(sc).x0[fabric_from_scenario(sc).corner_indices].ravel()
    events = replay_operator(params, 6.0, lambda t, s: corners, lambda t: True)
    builder = DiagramBuilder()
    op = builder.AddSystem(Operator(sc.operator, 5, sc.cell.table_top_height))
    src = builder.AddSystem(ConstantVectorSource(corners))
    hold = builder.AddSystem(ConstantVectorSource([1.0]))
    builder.Connect(src.get_output_port(), op.GetInputPort("cloth_corners"))
    builder.Connect(hold.get_output_port(), op.GetInputPort("robot_holding"))
    sim = Simulator(builder.Build())
    ctx = op.GetMyContextFromRoot(sim.get_context())
    for phase in (Phase.REACH, Phase.CLOSE, Phase.WAIT_ROBOT, Phase.LIFT):
        t, s = first_entry(events, phase, 0)
        sim.AdvanceTo(t - 0.005)
        assert op.GetOutputPort("truth").Eval(ctx)[0] != phase
        sim.AdvanceTo(t + 0.005)
        assert op.GetOutputPort("truth").Eval(ctx)[0] == phase
        np.testing.assert_allclose(op.GetOutputPort("hand_grasp_point_W").Eval(ctx),
                                   pinch(params, s, t + 0.005), atol=1e-9)


@pytest.fixture(scope="module")
def folds():
    return plan_for_scenario(_scenario())


def test_robot_takes_the_held_edge_neighbour_and_mirrors_it(folds):
    plan1, plan2 = folds.plans
    op1 = first_entry(folds.operator_events, Phase.REACH, 0)[1].plan
    assert op1.robot in neighbours(op1.human)
    np.testing.assert_allclose(plan1.robot_start_W, op1.outline[op1.robot], atol=1e-9)
    np.testing.assert_allclose(plan1.robot_end_W, op1.outline[op1.robot_target], atol=1e-9)
    # Mirroring in the fold line maps each partner's start onto its end; the far side stays.
    np.testing.assert_allclose(mirror_in_fold_line(plan1, plan1.robot_start_W),
                               plan1.robot_end_W, atol=1e-9)
    np.testing.assert_allclose(mirror_in_fold_line(plan1, plan1.robot_end_W),
                               plan1.robot_end_W, atol=1e-9)
    # Fold 2's held edge is perpendicular to fold 1's.
    assert abs(plan1.fold_axis_W @ plan2.fold_axis_W) < 1e-9


def test_robot_is_ready_before_the_person_waits_and_follows_their_clock(folds):
    robot = folds.robot
    for fold in (0, 1):
        t_wait = first_entry(folds.operator_events, Phase.WAIT_ROBOT, fold)[0]
        t_lift, s = first_entry(folds.operator_events, Phase.LIFT, fold)
        t_open = first_entry(folds.operator_events, Phase.OPEN, fold)[0]
        assert robot.holding(t_wait - 0.1)
        assert t_lift - t_wait <= 0.011  # the person starts at their next update
        # The robot lays its corner at the target (grasp point above it) as the person opens,
        # and opens then too.
        end = folds.plans[fold].robot_end_W
        np.testing.assert_allclose(robot.point(t_open)[:2], end[:2], atol=1e-9)
        assert robot.closed(t_open) and not robot.closed(t_open + 0.5)
        assert not robot.holding(t_open)  # down near the table: the person sees it release
    # The path is continuous: no jump between 10 ms samples.
    _, pts = robot.sample(0.01)
    assert np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1)) < 0.01
    assert first_entry(folds.operator_events, Phase.DONE, 2) is not None


def test_a_late_robot_joins_the_person_without_a_jump():
    """A quick person (short reach, no dwell) waits for the robot; the fold starts when the
    robot's corner is seen lifted, and the path has no jump."""
    sc = _scenario(reach_duration=0.4, dwell=0.0, start_delay=0.2)
    folds = plan_for_scenario(sc)
    t_wait = first_entry(folds.operator_events, Phase.WAIT_ROBOT, 0)[0]
    t_lift = first_entry(folds.operator_events, Phase.LIFT, 0)[0]
    assert t_lift > t_wait + 0.5
    assert folds.robot.holding(t_lift) and not folds.robot.holding(t_lift - 0.02)
    _, pts = folds.robot.sample(0.01)
    assert np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1)) < 0.01


def test_checks_name_the_carried_particles(folds):
    c1, c2 = folds.checks
    fabric = fabric_from_scenario(_scenario())
    op1 = first_entry(folds.operator_events, Phase.REACH, 0)[1].plan
    np.testing.assert_array_equal(c1.particles, fabric.corner_indices[[op1.human, op1.robot]])
    assert c1.time < c2.time == folds.end_time
    # Fold 2 moves a doubled corner (two particles) and a crease point (one).
    assert len(c2.particles) == 3
    assert len(set(map(tuple, np.round(c2.targets[:, :2], 6)))) == 2
