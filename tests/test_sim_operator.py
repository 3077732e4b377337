"""The operator script (pure, with a kinematic stand-in cloth) and its Drake LeafSystem."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_fold.config.operator import OperatorConfig
from drake_fold.kinect_bodies import Body, HandState
from drake_fold.kinect_bodies import JointType as J
from drake_fold.sim.operator.core import Phase, held_edge_neighbour
from drake_fold.sim.operator.script import fold_progress, initial_state, pinch, step
from drake_fold.sim.operator.system import TRUTH_FIELDS, TRUTH_SIZE, Operator, script_params

CORNERS = np.array([[0.485, 0.25, 0.2], [0.485, -0.25, 0.2], [0.785, -0.25, 0.2],
                    [0.785, 0.25, 0.2]])


def run_script(cfg: OperatorConfig, seed: int, T: float = 45.0, dt: float = 0.01,
               robot_delay: float = 1.5):
    """Run the script against a kinematic cloth: the corner nearest the closed hand follows the
    pinch point; the robot (after ``robot_delay`` in WAIT_ROBOT) carries its corner B → C in
    step with the fold and lets go when the human opens."""
    p = script_params(cfg, seed, 0.2)
    c = CORNERS.copy()
    s = initial_state(p)
    held = robot_idx = hold_t = None
    robot_from = None
    log, targets = [], []
    for k in range(int(T / dt)):
        t = k * dt
        ph = Phase(s.phase)
        if ph == Phase.WAIT_ROBOT and hold_t is None:
            hold_t = t + robot_delay
            B = s.plan.outline[s.plan.robot]
            robot_idx = int(np.argmin(np.linalg.norm(c - B, axis=1)))
            robot_from = (c[robot_idx].copy(), s.plan.outline[s.plan.robot_target].copy())
        if ph in (Phase.OPEN, Phase.WITHDRAW, Phase.DONE):
            hold_t = None
        holding = hold_t is not None and t >= hold_t
        prev = s
        s = step(p, s, t, c.reshape(-1), holding)
        if Phase(prev.phase) == Phase.LAY and Phase(s.phase) == Phase.OPEN:
            targets.append((prev.plan, robot_idx, c.copy()))
        g = pinch(p, s, t)
        if s.closed:
            if held is None:
                held = int(np.argmin(np.linalg.norm(c - g, axis=1)))
            c[held] = g
            if robot_idx is not None and Phase(s.phase) in (Phase.LIFT, Phase.CARRY, Phase.LAY):
                a, b = robot_from
                c[robot_idx] = a + fold_progress(s, t) * (b - a)
        else:
            held = None
        log.append((t, s.phase, s.fold, s.closed, *g))
    return np.array(log), c, s, targets


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_two_folds_reach_their_targets(seed):
    log, c, s, targets = run_script(OperatorConfig(standing_position=[1.35, 0.0, -0.7]), seed)
    assert Phase(s.phase) == Phase.DONE and s.fold == 2
    assert len(targets) == 2
    phases = [int(x) for x in log[:, 1]]
    order = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert order[:9] == [Phase.WAIT_START, Phase.REACH, Phase.CLOSE, Phase.WAIT_ROBOT,
                         Phase.LIFT, Phase.CARRY, Phase.LAY, Phase.OPEN, Phase.WITHDRAW]
    # The hand never closes before the start delay, and closes exactly twice.
    closed = log[:, 3].astype(bool)
    assert not closed[log[:, 0] < 1.0].any()
    assert np.sum(np.diff(closed.astype(int)) == 1) == 2
    # Each lay-down puts the pinched corner within 1 cm (horizontally) of its target corner.
    plan1, _, c1 = targets[0]
    held1 = int(np.argmin(np.linalg.norm(CORNERS - plan1.p_A, axis=1)))
    assert np.linalg.norm(c1[held1, :2] - plan1.p_D[:2]) < 0.01
    assert c1[held1, 2] == pytest.approx(plan1.p_D[2] + 0.01, abs=1e-6)
    # Fold 2 perpendicular to fold 1, half the size.
    plan2, _, _ = targets[1]
    assert abs(plan1.hand_line @ plan2.hand_line) < 0.05
    assert np.all(np.isfinite(log[:, 4:]))
    # Peak hand speed is human-like (< 2 m/s) and the motion is continuous (no jumps > 3 cm/tick).
    v = np.linalg.norm(np.diff(log[:, 4:], axis=0), axis=1) / 0.01
    assert v.max() < 2.0


def test_seed_determinism_and_variability():
    cfg = OperatorConfig()
    a, _, _, _ = run_script(cfg, 7, T=20.0)
    b, _, _, _ = run_script(cfg, 7, T=20.0)
    c, _, _, _ = run_script(cfg, 8, T=20.0)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_first_corner_and_direction_from_config():
    cfg = OperatorConfig(first_corner="TR", fold_direction="along_x", hesitation_probability=0.0)
    _, _, _, targets = run_script(cfg, 0, T=20.0)
    plan = targets[0][0]
    assert plan.human == 3 and plan.robot == 0 and plan.human_target == 2


def test_fault_never_grab():
    log, _, s, _ = run_script(OperatorConfig(never_grab=True), 0, T=10.0)
    assert Phase(s.phase) == Phase.HOVER
    assert not log[:, 3].any()
    np.testing.assert_allclose(log[-1, 6], 0.2 + 0.10, atol=1e-9)  # hovering over the corner


def test_fault_release_early():
    cfg = OperatorConfig(release_early_at=0.5, hesitation_probability=0.0)
    log, _, s, targets = run_script(cfg, 3, T=30.0)
    assert s.early and Phase(s.phase) == Phase.DONE and s.fold == 0
    assert targets == []  # never reached LAY → OPEN normally
    assert np.sum(np.diff(log[:, 3].astype(int)) == -1) == 1


def test_operator_system_outputs():
    cfg = OperatorConfig(first_corner="TR", fold_direction="along_x", start_delay=0.2,
                         reach_duration=0.6, dwell=0.2, speed_variability=0.0)
    builder = DiagramBuilder()
    op = builder.AddSystem(Operator(cfg, seed=0, table_height=0.2))
    corners = builder.AddSystem(ConstantVectorSource(CORNERS.reshape(-1)))
    holding = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(corners.get_output_port(), op.GetInputPort("cloth_corners"))
    builder.Connect(holding.get_output_port(), op.GetInputPort("robot_holding"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = op.GetMyContextFromRoot(sim.get_mutable_context())
    assert len(TRUTH_FIELDS) == TRUTH_SIZE == op.GetOutputPort("truth").size()
    sim.AdvanceTo(1.5)  # reached, closed, dwelt: waiting for the robot, who never holds
    truth = op.GetOutputPort("truth").Eval(ctx)
    assert Phase(int(truth[0])) == Phase.WAIT_ROBOT and truth[2] == 1.0
    assert op.GetOutputPort("hand_closed").Eval(ctx)[0] == 1.0
    g = op.GetOutputPort("hand_grasp_point_W").Eval(ctx)
    assert np.linalg.norm(g[:2] - CORNERS[3, :2]) < 0.015
    body = op.GetOutputPort("body_W").Eval(ctx)
    assert isinstance(body, Body) and body.hand_right == HandState.Closed
    # The body's hand line gives the robot's corner by the documented rule.
    h = body.joint(J.HandRight) - body.joint(J.WristRight)
    assert held_edge_neighbour(CORNERS, 3, h) == 0
    np.testing.assert_allclose(truth[10:13], CORNERS[0])


def test_operator_config_rejects_bad_standing():
    with pytest.raises(ValueError, match="shoulders"):
        Operator(dataclasses.replace(OperatorConfig(), standing_position=[1.35, 0.0, -2.0]),
                 seed=0, table_height=0.2)


def test_person_folds_with_the_corner_the_robot_took():
    """A robot holding the person's other neighbour (a re-planned fold): the person carries
    toward the corner the robot did not take, i.e. plan_fold with that neighbour."""
    from drake_fold.sim.operator.core import neighbours, plan_fold
    from drake_fold.sim.operator.script import lay_goal, plan_for_robot_corner

    plan = plan_fold(CORNERS, 2, 3)  # person at TL (2), robot planned at TR (3)
    other = next(n for n in neighbours(2) if n != 3)  # BL (1)
    # the robot holds near its planned corner: the plan stands (the same object)
    assert plan_for_robot_corner(plan, CORNERS[3] + [0.01, -0.02, 0.05]) is plan
    assert plan_for_robot_corner(plan, None) is plan
    assert plan_for_robot_corner(plan, [np.nan, 0.0, 0.0]) is plan
    # the robot took the other neighbour: the person's target is the planned robot corner
    new = plan_for_robot_corner(plan, CORNERS[other] + [0.0, 0.01, 0.08])
    assert (new.robot, new.human_target, new.robot_target) == (other, 3, 0)
    # the lay goal moves across the other axis: from TL toward TR (y), not toward BL (x)
    g_old, g_new = lay_goal(plan), lay_goal(new)
    assert abs(g_old[0] - CORNERS[1, 0]) < 0.02 and abs(g_new[1] - CORNERS[3, 1]) < 0.02


def test_waiting_person_reads_the_robot_corner_when_it_takes_hold():
    cfg = OperatorConfig(first_corner="TL", fold_direction="along_x")
    p = script_params(cfg, 0, 0.2)
    s, t = initial_state(p), 0.0
    while Phase(s.phase) != Phase.WAIT_ROBOT:
        s = step(p, s, t, CORNERS.reshape(-1), False)
        t += 0.01
    planned = s.plan
    assert planned.human == 2  # TL; its neighbours are BL (1) and TR (3)
    other = next(i for i in (1, 3) if i != planned.robot)
    s = step(p, s, t + 0.01, CORNERS.reshape(-1), True, CORNERS[other] + [0, 0, 0.05])
    assert Phase(s.phase) == Phase.LIFT and s.plan.robot == other
    assert s.plan.human_target == planned.robot


def test_grab_never_puts_the_hand_inside_the_table():
    """A corner computed from corners that hang over the table edge (z below the top) is
    grabbed at the table top, not inside the table; a corner on the table keeps its height."""
    from drake_fold.sim.operator.core import plan_fold
    from drake_fold.sim.operator.script import grasp_goal

    low = CORNERS.copy()
    low[2, 2] = 0.17  # TL 3 cm below the 0.20 m table top
    g = grasp_goal(plan_fold(low, 2, 3), table_top=0.20)
    assert g[2] == 0.20 and np.linalg.norm(g[:2] - low[2, :2]) < 0.01
    assert grasp_goal(plan_fold(CORNERS, 2, 3), table_top=0.20)[2] == CORNERS[2, 2]
