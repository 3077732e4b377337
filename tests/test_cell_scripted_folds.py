"""The whole simulated cell, no controller: the robot on a pre-computed corner path, the scripted
operator doing both folds (issue 3, first Done-when point).

The station is the real sim station (plant with arm/F/T/gripper/table, cloth, operator, Kinect,
F/T model). The robot's grasp point path comes from ``drake_fold.station.scripted_robot`` (the
operator's script replayed offline, the robot's corner from the decision model), solved into
joint positions by IK and fed to ``lwr.position``; the gripper closes/opens by
``gripper.command``. Targets are the fold plans' nominal end points in W (fixed before the run).

The operator stands 8 cm off the table's centre line: with the person exactly centred, the two
corners of the doubled cloth nearest to them are equally far, and which one the person takes
for fold 2 would be decided by sub-millimetre differences of the simulated cloth — a choice a
pre-computed robot cannot follow (the closed-loop controller watches the hand instead).
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_fold.scenario import load_scenario
from drake_fold.sim.operator.core import Phase
from drake_fold.sim.operator.system import TRUTH_FIELDS
from drake_fold.station.scripted_robot import first_entry
from drake_fold.station.scripted_station import build_scripted_station

TOLERANCE = 0.03  # moved corners within this of their targets [m]


@pytest.fixture(scope="module")
def run():
    sc = load_scenario("two_folds")
    sc.operator.standing_position = [1.22, 0.08, -0.70]
    cell = build_scripted_station(sc)
    sim = Simulator(cell.diagram)
    sim.AdvanceTo(cell.folds.end_time)
    ctx = sim.get_context()
    logs = {name: cell.log(ctx, name) for name in cell.loggers}
    return sc, cell, logs


def _at(log, t):
    """The last logged sample at or before ``t``."""
    times, data = log
    i = int(np.searchsorted(times, t + 1e-9)) - 1
    return data[max(i, 0)]


@pytest.mark.slow
def test_both_folds_put_the_moved_corners_on_their_targets(run):
    sc, cell, logs = run
    assert len(cell.folds.checks) == 2
    for k, check in enumerate(cell.folds.checks):
        x = _at(logs["particles"], check.time).reshape(-1, 3)
        err = np.linalg.norm(x[check.particles] - check.targets, axis=1)
        print(f"fold {k + 1} (t = {check.time:.2f} s): particles {check.particles.tolist()} "
              f"end {np.round(1000 * err, 1).tolist()} mm from their targets")
        assert np.all(err < TOLERANCE), (f"fold {k + 1}", check.particles, err, x[check.particles])
    # Fold 2 carried the stacked corners of fold 1 (two layers) and a crease point.
    assert len(cell.folds.checks[1].particles) == 3


@pytest.mark.slow
def test_the_operator_folds_twice_with_the_planned_corners(run):
    sc, cell, logs = run
    times, op = logs["operator"]
    assert op[-1, TRUTH_FIELDS.index("phase")] == Phase.DONE
    assert op[-1, TRUTH_FIELDS.index("fold")] == 2
    a = TRUTH_FIELDS.index("A_x")
    for fold in (0, 1):
        t_lift, planned = first_entry(cell.folds.operator_events, Phase.LIFT, fold)
        # The simulated person started this fold when the replay said (the robot's corner was
        # lifted in time) and from the same corner.
        lifting = (op[:, TRUTH_FIELDS.index("fold")] == fold) & (op[:, 0] == Phase.LIFT)
        assert lifting.any(), f"fold {fold + 1} never started"
        first = int(np.argmax(lifting))
        assert abs(times[first] - t_lift) < 0.06  # log period 50 ms
        np.testing.assert_allclose(op[first, a:a + 3], planned.plan.p_A, atol=0.02)
    # Each grasp held a particle during each fold (mid-way through the carry).
    for fold in (0, 1):
        t_lift, s = first_entry(cell.folds.operator_events, Phase.LIFT, fold)
        held = _at(logs["grasp_held"], t_lift + 0.5 * s.T)
        assert np.all(held >= 0), (fold, held)


@pytest.mark.slow
def test_no_particle_below_the_table_and_no_nan(run):
    sc, cell, logs = run
    table, thickness = sc.cell.table_top_height, sc.fabric.thickness
    _, particles = logs["particles"]
    assert np.all(np.isfinite(particles))
    z = particles.reshape(len(particles), -1, 3)[:, :, 2]
    assert z.min() >= table - thickness
    _, summary = logs["summary"]
    assert summary[:, 0].max() <= thickness  # max_penetration, every 50 ms
    for name in ("corners", "wrench", "q", "ee", "attachment_forces"):
        assert np.all(np.isfinite(logs[name][1])), name
    # The arm followed the path (no blow-up, no lost tracking): grasp point within 1 cm.
    t_ee, ee = logs["ee"]
    ref = np.array([cell.folds.robot.point(t) for t in t_ee])
    assert np.max(np.linalg.norm(ee[5:] - ref[5:], axis=1)) < 0.01
