"""TaskManager LeafSystem: ports, periodic updates, and scripted runs in a Drake Simulator."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from test_decision_kinematic_cell import X_WC, Faults, KinematicCell, rectangle

from drake_fold.config.task import TaskConfig
from drake_fold.decision.phases import ControlMode, Phase
from drake_fold.decision.task_manager import TASK_INPUTS, TaskManager

PERIOD = 0.01


def fix_inputs(tm: TaskManager, context, u) -> None:
    values = {
        "cloth_corners_W": u.cloth_corners_W.reshape(-1), "hand_tip_W": u.hand_tip_W,
        "hand_line_W": u.hand_line_W, "hand_state": [u.hand_state],
        "tracking_lost": [float(u.tracking_lost)], "ee_position_W": u.ee_position_W,
        "force_W": u.force_W, "contact_force_step": [u.contact_force_step],
        "gripper_state": u.gripper_state, "safety_status": [u.safety_status]}
    for name, v in values.items():
        tm.GetInputPort(name).FixValue(context, np.asarray(v, dtype=float))


def run_scripted(cell: KinematicCell, t_end: float, cfg: TaskConfig | None = None):
    """Simulator loop: the scripted cell's readings are fixed on the inputs each tick."""
    tm = TaskManager(PERIOD, X_WC, cfg, initial_ee_position_W=cell.ee)
    sim = Simulator(tm)
    ctx = sim.get_mutable_context()
    log = []
    t = 0.0
    fix_inputs(tm, ctx, cell.inputs(0.0, tm.task_state(ctx)))
    sim.Initialize()
    while t < t_end:
        sim.AdvanceTo(t + 0.5 * PERIOD)  # the update at t has run
        s = tm.task_state(ctx)
        log.append((t, tm.GetOutputPort("control_mode").Eval(ctx)[0],
                    tm.GetOutputPort("ee_target_W").Eval(ctx).copy()))
        if Phase(s.phase) in (Phase.Done, Phase.Abort):
            break
        cell.advance(t, PERIOD, s)
        t += PERIOD
        fix_inputs(tm, ctx, cell.inputs(t, s))
    return tm, ctx, log


def test_ports_and_initial_outputs():
    tm = TaskManager(0.02, X_WC, initial_ee_position_W=[0.4, 0.0, 0.5])
    assert {tm.get_input_port(i).get_name() for i in range(tm.num_input_ports())} == set(
        TASK_INPUTS)
    for name, n in TASK_INPUTS.items():
        assert tm.GetInputPort(name).size() == n
    ctx = tm.CreateDefaultContext()
    assert tm.GetOutputPort("phase").Eval(ctx)[0] == Phase.Setup
    np.testing.assert_allclose(tm.GetOutputPort("ee_target_W").Eval(ctx),
                               [0.4, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0])
    assert tm.GetOutputPort("control_mode").Eval(ctx)[0] == ControlMode.HOLD
    assert tm.GetOutputPort("fold_plan").Eval(ctx) is None
    assert tm.GetOutputPort("events").Eval(ctx) == []
    np.testing.assert_array_equal(tm.GetOutputPort("gripper_command").Eval(ctx), np.zeros(5))
    with pytest.raises(ValueError, match="period"):
        TaskManager(0.0, X_WC)


def test_full_sequence_twice_in_the_simulator():
    cell = KinematicCell(rectangle(yaw=np.deg2rad(-15)), seed=21)
    tm, ctx, log = run_scripted(cell, 200.0)
    events = tm.GetOutputPort("events").Eval(ctx)
    phases = [e.phase_to for e in events]
    fold = [Phase.WaitForOperator, Phase.Decide, Phase.RobotApproach, Phase.Grasp,
            Phase.Collaborate, Phase.Release]
    assert phases == fold + [Phase.Setup] + fold + [Phase.Done]
    assert tm.GetOutputPort("fold_index").Eval(ctx)[0] == 1
    assert tm.GetOutputPort("control_mode").Eval(ctx)[0] == ControlMode.DONE
    plan = tm.GetOutputPort("fold_plan").Eval(ctx)
    assert (plan.human_corner_label, plan.robot_start_label) == ("TR", "BR")
    # The grasp was at the robot's corner: the target passed within the inset of it.
    targets = np.array([row[2][:3] for row in log if row[1] == ControlMode.POSE])
    d = np.linalg.norm(targets[:, :2] - plan.robot_start_W[:2], axis=1)
    assert d.min() == pytest.approx(TaskConfig().grasp.corner_inset, abs=1e-6)
    assert np.all(np.isfinite(targets))


def test_open_hand_mid_fold_in_the_simulator():
    cell = KinematicCell(rectangle(), faults=Faults(open_hand_mid_fold_at=0.5), seed=22)
    tm, ctx, log = run_scripted(cell, 200.0, TaskConfig(hold_timeout=3.0))
    events = tm.GetOutputPort("events").Eval(ctx)
    assert [e.phase_to for e in events][-2:] == [Phase.Hold, Phase.Abort]
    assert events[-2].reason == "operator opened the hand mid-fold"
    assert events[-1].t - events[-2].t == pytest.approx(3.0, abs=2 * PERIOD)
    t_hold = events[-2].t
    held = np.array([row[2] for row in log if row[0] >= t_hold - 1e-9])
    assert np.max(np.abs(held - held[0])) < 1e-12
    assert all(row[1] == ControlMode.HOLD for row in log if row[0] >= t_hold - 1e-9)


def test_never_grabs_with_constant_sources():
    b = DiagramBuilder()
    tm = b.AddSystem(TaskManager(0.05, X_WC, TaskConfig(wait_timeout=2.0)))
    consts = {"cloth_corners_W": rectangle().reshape(-1), "hand_tip_W": [1.2, 0.3, 0.45],
              "hand_line_W": [-1.0, 0.0, 0.0], "hand_state": [2.0], "tracking_lost": [0.0],
              "ee_position_W": [0.45, 0.0, 0.55], "force_W": [0.0, 0.0, 0.0]}
    for name, v in consts.items():
        src = b.AddSystem(ConstantVectorSource(np.asarray(v, dtype=float)))
        b.Connect(src.get_output_port(), tm.GetInputPort(name))
    b.ExportOutput(tm.GetOutputPort("events"), "events")
    b.ExportOutput(tm.GetOutputPort("phase"), "phase")
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(5.0)
    ctx = sim.get_context()
    events = d.GetOutputPort("events").Eval(ctx)
    assert [(e.phase_from, e.phase_to) for e in events] == [
        (Phase.Setup, Phase.WaitForOperator), (Phase.WaitForOperator, Phase.Abort)]
    assert events[1].t == pytest.approx(2.05, abs=1e-9)  # first tick past the 2 s timeout
    assert "did not grab" in events[1].reason
    assert d.GetOutputPort("phase").Eval(ctx)[0] == Phase.Abort
