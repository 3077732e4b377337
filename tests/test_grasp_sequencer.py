"""GraspSequencer LeafSystem in a Drake Simulator with scripted inputs."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_fold.config.task import GraspConfig
from drake_fold.control.grasp import STATUS_DONE, STATUS_FAILED, STATUS_IDLE, GraspSequencer
from drake_fold.control.grasp_core import GraspStep

PERIOD = 0.01
CORNER = np.array([0.785, -0.25, 0.2])
INWARD = np.array([-1.0, 1.0, 0.0]) / np.sqrt(2)


def run(contact: bool, t_end: float = 40.0, inward=INWARD):
    gs = GraspSequencer(PERIOD, GraspConfig())
    sim = Simulator(gs)
    ctx = sim.get_mutable_context()
    ee = CORNER + [0.0, 0.0, 0.1]
    fixed = {"corner_W": CORNER, "corner_inward_W": inward, "contact_force_step": [0.0],
             "start": [1.0]}
    for k, v in fixed.items():
        gs.GetInputPort(k).FixValue(ctx, np.asarray(v, float))
    t, status, step = 0.0, STATUS_IDLE, -1
    while t < t_end:
        f = np.zeros(3)
        if contact and ee[2] <= CORNER[2]:
            f[2] = 1.0
        gs.GetInputPort("ee_position_W").FixValue(ctx, ee)
        if step >= GraspStep.RAISE and ee[2] > CORNER[2] + 0.005:
            f[2] -= 0.35  # the lifted corner's weight (closed loop: 0.30–0.5 N)
        gs.GetInputPort("force_W").FixValue(ctx, f)
        sim.AdvanceTo(t + 0.5 * PERIOD)
        target = gs.GetOutputPort("ee_target_W").Eval(ctx)
        status = int(gs.GetOutputPort("status").Eval(ctx)[0])
        step = int(gs.GetOutputPort("step").Eval(ctx)[0])
        if status in (STATUS_DONE, STATUS_FAILED):
            break
        if np.all(np.isfinite(target[:3])):
            ee = target[:3].copy()
        t += PERIOD
    return gs, ctx, status


def test_grasp_completes_and_holds_the_pinch():
    gs, ctx, status = run(contact=True)
    assert status == STATUS_DONE
    np.testing.assert_allclose(gs.GetOutputPort("gripper_command").Eval(ctx),
                               [2.25, 2.25, 2.0, 0.9, 0.9])
    target = gs.GetOutputPort("ee_target_W").Eval(ctx)
    np.testing.assert_allclose(target[3:], [0.0, np.cos(np.pi * 3 / 8), np.sin(np.pi * 3 / 8), 0.0],
                               atol=1e-12)  # yaw 135°: x axis along the inward bisector
    assert gs.GetOutputPort("failure").Eval(ctx) == ""
    gs.GetInputPort("start").FixValue(ctx, [0.0])
    Simulator(gs, ctx).AdvanceTo(ctx.get_time() + 2 * PERIOD)
    assert gs.GetOutputPort("status").Eval(ctx)[0] == STATUS_IDLE
    assert gs.GetOutputPort("step").Eval(ctx)[0] == -1


def test_failure_is_reported():
    gs, ctx, status = run(contact=False)
    assert status == STATUS_FAILED
    assert "no contact within travel" in gs.GetOutputPort("failure").Eval(ctx)
    gs, ctx, status = run(contact=True, inward=np.zeros(3))
    assert status == STATUS_FAILED and "not usable" in gs.GetOutputPort("failure").Eval(ctx)
    with pytest.raises(ValueError):
        GraspSequencer(-1.0)
