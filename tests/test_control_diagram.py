"""The controller Diagram: its port names, and that it follows the operator mid-fold.

The second test drives the very Diagram the simulation runs with the benchmark's synthetic cell
(:mod:`drake_fold.analysis.bench_rig`), so ``drake-fold bench`` times a controller that works.
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_fold.analysis import bench_rig
from drake_fold.control.diagram import (
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUTS,
    DIAGNOSTIC_OUTPUTS,
    make_controller,
)
from drake_fold.control.presets import load_preset
from drake_fold.decision.phases import Phase
from drake_fold.scenario import load_scenario


def test_controller_ports_keep_station_names_and_order():
    diagram, _ = make_controller(load_scenario("two_folds"), load_preset("default"))
    inputs = [diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports())]
    outputs = [diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())]
    assert inputs == list(CONTROLLER_INPUTS)
    assert outputs == list(CONTROLLER_OUTPUTS) + list(DIAGNOSTIC_OUTPUTS)


def _eval(system, port, cell):
    return np.array(system.GetOutputPort(port).Eval(system.GetMyContextFromRoot(cell.context)))


@pytest.mark.parametrize("preset_name", ["default"])
def test_bench_cell_diagram_follows_the_hand_mid_fold(preset_name):
    cell = bench_rig.make_bench_rig(load_scenario("two_folds"), load_preset(preset_name))
    parts = cell.parts
    x0 = _eval(parts.ee, "ee_position_W", cell)
    for _ in range(400):  # 1.6 s: the hand reaches its far point (0.18 m along −x) at 1.5 s
        bench_rig.step(cell)
        assert bench_rig.phase(cell) == int(Phase.Collaborate)
    ee = _eval(parts.ee, "ee_position_W", cell)
    assert _eval(parts.follower, "mpc_status", cell)[0] == 0
    assert _eval(parts.safety, "safety_status", cell)[0] == 0
    # The robot's corner followed the person's along the fold (−x) and kept the held edge.
    assert ee[0] < x0[0] - 0.08
    assert abs(ee[1] - x0[1]) < 0.02
    assert ee[2] > cell.scenario.cell.table_top_height
