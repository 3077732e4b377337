"""The simulated station: port names, joint servo tracking, F/T weight."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_fold import ports
from drake_fold.plant_models import tool_mass_properties
from drake_fold.scenario import Scenario
from drake_fold.station import make_station

G = 9.81


@pytest.fixture(scope="module")
def station():
    return make_station(Scenario())


def _ports(system, kind):
    n = system.num_input_ports() if kind == "in" else system.num_output_ports()
    get = system.get_input_port if kind == "in" else system.get_output_port
    return {get(i).get_name(): get(i) for i in range(n)}


def test_port_names_are_the_documented_list(station):
    inputs = _ports(station, "in")
    outputs = _ports(station, "out")
    assert set(inputs) == set(ports.STATION_INPUTS)
    for name, size in ports.STATION_INPUTS.items():
        assert inputs[name].size() == size
    documented = set(ports.STATION_OUTPUTS) | set(ports.KINECT_OUTPUTS)
    non_truth = {n for n in outputs if not n.startswith(ports.TRUTH_PREFIX)}
    assert set(ports.STATION_OUTPUTS) <= non_truth
    assert non_truth <= documented, f"undocumented ports: {non_truth - documented}"
    for name, size in ports.STATION_OUTPUTS.items():
        assert outputs[name].size() == size


def _simulator(station, q_cmd, g_cmd=None):
    g_cmd = np.zeros(5) if g_cmd is None else g_cmd
    sim = Simulator(station)
    ctx = sim.get_mutable_context()
    station.GetInputPort("lwr.position").FixValue(ctx, q_cmd)
    station.GetInputPort("gripper.command").FixValue(ctx, g_cmd)
    sim.Initialize()
    return sim, ctx


def test_joint_step_settles_within_one_second(station):
    sc = Scenario()
    q0 = np.deg2rad(sc.arm.initial_q_deg)
    sim, ctx = _simulator(station, q0)
    sim.AdvanceTo(0.5)
    q1 = q0 + np.deg2rad([8.0, -6.0, 10.0, 7.0, -9.0, 10.0, 12.0])
    station.GetInputPort("lwr.position").FixValue(ctx, q1)
    sim.AdvanceTo(1.5)
    q = station.GetOutputPort("lwr.position_measured").Eval(ctx)
    assert np.max(np.abs(q - q1)) < 1e-3
    v = station.GetOutputPort("lwr.velocity_estimated").Eval(ctx)
    assert np.max(np.abs(v)) < 1e-2
    # Not an instantaneous teleport: halfway through the first 20 ms the arm still lags.
    sim2, ctx2 = _simulator(station, q0)
    station.GetInputPort("lwr.position").FixValue(ctx2, q1)
    sim2.AdvanceTo(0.02)
    q_early = station.GetOutputPort("lwr.position_measured").Eval(ctx2)
    assert np.max(np.abs(q_early - q1)) > 1e-3


def test_still_arm_reads_the_tool_weight(station):
    sc = Scenario()
    q0 = np.deg2rad(sc.arm.initial_q_deg)
    sim, ctx = _simulator(station, q0)
    sim.AdvanceTo(1.0)
    w = station.GetOutputPort("ft.wrench_measured").Eval(ctx)
    m_tool, _ = tool_mass_properties(sc)
    assert np.linalg.norm(w[:3]) == pytest.approx(m_tool * G, rel=0.01)
    # At the initial pose the gripper points down, so the weight is along the sensor's +z.
    assert w[2] == pytest.approx(m_tool * G, rel=0.01)


def test_gripper_follows_motor_commands(station):
    sc = Scenario()
    cmd = np.array([1.9, 1.9, 1.9, 0.5, 0.5])
    sim, ctx = _simulator(station, np.deg2rad(sc.arm.initial_q_deg), cmd)
    sim.AdvanceTo(1.0)
    state = station.GetOutputPort("gripper.state").Eval(ctx)
    np.testing.assert_allclose(state, cmd, atol=0.05)


def test_command_latency_delays_the_arm():
    sc = Scenario()
    sc.arm.command_latency = 0.05
    st = make_station(sc)
    q0 = np.deg2rad(sc.arm.initial_q_deg)
    sim, ctx = _simulator(st, q0)
    sim.AdvanceTo(0.2)
    q1 = q0 + np.deg2rad([5, 0, 0, 0, 0, 0, 0])
    st.GetInputPort("lwr.position").FixValue(ctx, q1)
    sim.AdvanceTo(0.24)  # inside the 50 ms latency: the arm has not started moving
    q = st.GetOutputPort("lwr.position_measured").Eval(ctx)
    assert abs(q[0] - q0[0]) < 1e-4
    sim.AdvanceTo(1.2)
    q = st.GetOutputPort("lwr.position_measured").Eval(ctx)
    assert abs(q[0] - q1[0]) < 1e-3


def test_command_latency_starts_at_the_initial_pose():
    """Before the first command has passed the delay line, the KRC is commanded the initial
    pose (a delay line full of zeros would whip the arm toward q = 0)."""
    sc = Scenario()
    sc.arm.command_latency = 0.05
    st = make_station(sc)
    q0 = np.deg2rad(sc.arm.initial_q_deg)
    sim, ctx = _simulator(st, q0)
    np.testing.assert_allclose(st.GetOutputPort("lwr.position_commanded").Eval(ctx), q0,
                               atol=1e-12)
    sim.AdvanceTo(0.04)  # inside the latency, the input held at q0
    np.testing.assert_allclose(st.GetOutputPort("lwr.position_commanded").Eval(ctx), q0,
                               atol=1e-12)
    v = st.GetOutputPort("lwr.velocity_estimated").Eval(ctx)
    assert np.max(np.abs(v)) < 1e-2
