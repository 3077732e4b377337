"""FaultWiring: injectors between a station and the controller, by the station's port names."""

from __future__ import annotations

import types

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource, PassThrough

from drake_fold.config.faults import FaultConfig
from drake_fold.faults.inject import FaultWiring
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame
from drake_fold.scenario import check_scenario, load_scenario

Q = np.linspace(0.1, 0.7, 7)


def _station():
    """A stand-in station: constant sensor outputs, the command looped to a 'commanded' port."""
    b = DiagramBuilder()
    frame = BodyFrame(timestamp=0.0, bodies=[Body(body_id=1, positions=np.zeros((NUM_JOINTS, 3)),
                                                  tracking=np.full(NUM_JOINTS, 2))])
    outs = {"lwr.position_measured": Q, "lwr.velocity_estimated": np.zeros(7),
            "ft.wrench_measured": np.ones(6), "truth.grasp_held": np.array([-1.0, -1.0]),
            "truth.ee_W": np.array([0.6, 0.0, 0.4])}
    for name, value in outs.items():
        b.ExportOutput(b.AddSystem(ConstantVectorSource(value)).get_output_port(), name)
    k = b.AddSystem(ConstantValueSource(AbstractValue.Make(frame)))
    b.ExportOutput(k.get_output_port(), "kinect.body_frames")
    cmd = b.AddSystem(PassThrough(7))
    b.ExportInput(cmd.get_input_port(), "lwr.position")
    b.ExportOutput(cmd.get_output_port(), "lwr.position_commanded")
    return b.Build()


def _scenario(faults):
    s = load_scenario("two_folds")
    s.faults = faults
    check_scenario(s)
    return s


def test_injectors_sit_on_the_station_ports():
    faults = [FaultConfig(kind="ft_spike", trigger="time", start=0.1, duration=0.1,
                          magnitude=200.0),
              FaultConfig(kind="joint_nan", trigger="time", start=0.1, duration=0.1),
              FaultConfig(kind="robot_link_lost", trigger="time", start=0.3, duration=0.2),
              FaultConfig(kind="kinect_dropout", trigger="grasped", start=0.0, duration=1.0)]
    wiring = FaultWiring(_scenario(faults))
    b = DiagramBuilder()
    station = b.AddNamedSystem("station", _station())
    ports = wiring.interpose(b, station)
    cmd = b.AddSystem(ConstantVectorSource(np.zeros(7)))
    b.Connect(cmd.get_output_port(), ports.GetInputPort("lwr.position"))
    diagram = b.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()

    def read(name):
        port = ports.GetOutputPort(name)
        return np.asarray(port.Eval(port.get_system().GetMyContextFromRoot(root)))

    def commanded():
        return station.GetOutputPort("lwr.position_commanded").Eval(
            station.GetMyContextFromRoot(root))

    sim.AdvanceTo(0.05)
    assert read("ft.wrench_measured")[2] == 1.0 and np.allclose(read("lwr.position_measured"), Q)
    sim.AdvanceTo(0.15)
    assert read("ft.wrench_measured")[2] == pytest.approx(201.0)
    assert np.all(np.isnan(read("lwr.position_measured")))
    # joint_nan and robot_link_lost are chained on the same port: both act in turn
    sim.AdvanceTo(0.35)
    assert np.allclose(read("lwr.position_measured"), Q)  # frozen at the last value
    cmd.get_mutable_source_value(cmd.GetMyContextFromRoot(root)).SetFromVector(np.ones(7))
    sim.AdvanceTo(0.45)
    assert np.allclose(commanded(), 0.0)  # the arm keeps its last command while the link is down
    sim.AdvanceTo(2.0)
    assert np.allclose(commanded(), 1.0)
    windows = wiring.windows()
    assert windows[0] == pytest.approx((0.1, 0.2)) and windows[2] == pytest.approx((0.3, 0.5))
    assert all(np.isnan(windows[3]))  # the robot never held its corner: never triggered


def test_solver_failure_windows_reach_the_follower():
    from drake_fold.control.mpc import CollaborativeMpc
    from drake_fold.control.presets import load_preset

    fault = FaultConfig(kind="solver_failure", trigger="time", start=16.6, duration=0.4)
    wiring = FaultWiring(_scenario([fault]))
    follower = CollaborativeMpc(load_preset("default"))
    wiring.extend(DiagramBuilder(), None, types.SimpleNamespace(follower=follower))
    assert len(follower._solver_faults) == 1
    assert follower._solver_faults[0] == pytest.approx((16.6, 17.0))


def test_the_spike_case_is_judged_against_its_frames_without_a_hand():
    """Reference runs: the spike case's spikes become hand drops of the same frames (same
    window, rate and seed); a case judged against the fault-free run gets no fault."""
    from drake_fold.faults.suite import load_cases, reference_faults

    cases = {c.name: c for c in load_cases()}
    spike = cases["kinect_spike_0.5m"]
    (drop,) = reference_faults(spike)
    (fault,) = spike.scenario.faults
    assert drop.kind == "kinect_hand_drop"
    assert (drop.trigger, drop.start, drop.duration, drop.rate, drop.seed) == (
        fault.trigger, fault.start, fault.duration, fault.rate, fault.seed)
    assert reference_faults(cases["second_person"]) == []
    assert reference_faults(cases["joint_nan_inf"]) == []
