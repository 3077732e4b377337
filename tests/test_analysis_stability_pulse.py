"""Pulse-twin probes (stability_pulse): which way the force loop closes in the full cell.

The expected directions come from the followers' design (controllers/README.md, control/
admittance.py): the admittance-only follower moves the gripper along the fold axis only (its
in-plane admittance velocity is projected on it), so a force pulse along the held edge moves it
(almost) nowhere, and one along the fold axis moves it. The probe's held edge lies along W y,
its fold axis along W x.
"""

from __future__ import annotations

import pytest

from drake_fold.analysis.stability.full import PROBE_SPEED
from drake_fold.analysis.stability.pulse import pulse_response, twin_run
from drake_fold.control.presets import load_preset
from drake_fold.scenario import load_scenario

GAIN = 10.0  # the admittance law × 10 (0.7 of the edge model's critical gain scale)


@pytest.mark.slow
def test_the_admittance_only_loop_closes_along_the_fold_axis_not_the_held_edge():
    sc, pr = load_scenario(), load_preset("admittance")
    speed = PROBE_SPEED["admittance"]
    twin = twin_run(sc, pr, GAIN, speed)  # one fault-free run serves both pulses
    along_edge = pulse_response(sc, pr, GAIN, axis=1, speed=speed, twin=twin)
    across = pulse_response(sc, pr, GAIN, axis=0, speed=speed, twin=twin)
    assert along_edge.collaborate and across.collaborate
    moved_across = across.peak_displacement([1.0, 0.0, 0.0])
    moved_along = along_edge.peak_displacement([0.0, 1.0, 0.0])
    print(f"peak displacement: across {moved_across * 1e3:.1f} mm, along {moved_along * 1e3:.2f} mm")
    assert moved_across > 0.01  # [m]: a 0.5 N·s push moves the gripper a centimetre or more
    assert moved_along < 0.1 * moved_across  # the held edge's axis is open


def test_the_cloth_alone_barely_resists_a_carry_offset():
    # Both corners of the held edge at the fold's mid-point, the edge at its rest length: moving
    # the robot's corner ahead along the fold axis (−W x) is resisted (the force on it points
    # back, +x), but the sheet is no spring there: far below the edge's tension stiffness.
    from drake_fold.analysis.stability.cloth import sim_carry_stiffness, sim_edge_tension_stiffness

    sc = load_scenario()
    k = sim_carry_stiffness(sc)
    k_edge = sim_edge_tension_stiffness(sc.fabric, "y")
    assert 0.0 < k[0] < 0.05 * k_edge, (k, k_edge)
