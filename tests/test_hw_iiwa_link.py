"""The hardware station's arm link (Drake's IiwaCommandSender / IiwaStatusReceiver).

* Against Drake's own simulated iiwa (``ApplyDriverConfig`` of an ``IiwaDriver``: the
  ``IIWA_COMMAND`` / ``IIWA_STATUS`` side that stands in for drake-iiwa-driver, written by
  Drake): the ``iiwa14_cell`` scenario's hardware station reads the simulated arm's joints and
  moves it to its command, with no code of ours on the arm's side.
* Garbled status packets (which Drake's C++ decoder would end the process on) are dropped:
  the station keeps running on the last good status.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from drake import lcmt_iiwa_status
from pydrake.lcm import DrakeLcm, DrakeLcmParams
from pydrake.manipulation import ApplyDriverConfig
from pydrake.multibody.parsing import ModelDirectives, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import ApplyLcmBusConfig
from pydrake.systems.primitives import ConstantVectorSource

from drake_fold.config.hardware import HardwareConfig
from drake_fold.drivers.kuka_driver import status_message
from drake_fold.model_directives import make_parser
from drake_fold.scenario import load_scenario
from drake_fold.station.hardware_station import make_hardware_station
from drake_fold.station.iiwa_link import status_packet_problem

Q = np.linspace(-0.3, 0.3, 7)


def _station_config(status: str, command: str) -> HardwareConfig:
    hw = HardwareConfig(lcm_url="memq://", status_wait=0.0)
    hw.channels.lwr_status, hw.channels.lwr_command = status, command
    hw.expiry.arm_status = 1.0  # the test's simulated arm runs slower than real time
    return hw


def test_status_packets_that_drake_cannot_take_are_named():
    good = status_message(Q, Q * 0, Q, 1000.0).encode()
    assert status_packet_problem(good) is None
    assert "decode" in status_packet_problem(b"\x00garbage")
    assert "decode" in status_packet_problem(good[:-5])
    assert "beyond" in status_packet_problem(good + b"\x01")
    nan = status_message(np.full(7, np.nan), Q * 0, Q, 1000.0).encode()
    assert "non-finite joint_position_measured" in status_packet_problem(nan)
    six = lcmt_iiwa_status()
    six.num_joints = 6
    for name in ("joint_position_measured", "joint_position_commanded", "joint_position_ipo",
                 "joint_velocity_estimated", "joint_torque_measured",
                 "joint_torque_commanded", "joint_torque_external"):
        setattr(six, name, [0.0] * 6)
    assert "6 joints" in status_packet_problem(six.encode())


def test_garbled_status_packets_are_dropped_and_the_last_good_status_kept():
    lcm = DrakeLcm("memq://")
    station = make_hardware_station(load_scenario(), _station_config("LWR_STATUS",
                                                                     "LWR_COMMAND"), lcm)
    b = DiagramBuilder()
    st = b.AddSystem(station)
    src = b.AddSystem(ConstantVectorSource(Q))
    b.Connect(src.get_output_port(), st.GetInputPort("lwr.position"))
    b.Connect(b.AddSystem(ConstantVectorSource(np.zeros(5))).get_output_port(),
              st.GetInputPort("gripper.command"))
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = st.GetMyContextFromRoot(sim.get_context())
    lcm.Publish("LWR_STATUS", status_message(Q, Q * 0, Q, time.time()).encode())
    sim.AdvanceTo(0.02)
    np.testing.assert_allclose(st.GetOutputPort("lwr.position_measured").Eval(ctx), Q)
    good = status_message(Q + 0.1, Q * 0, Q, time.time()).encode()
    for bad in (b"\x00garbage", good[:-3], good + b"\x07"):
        lcm.Publish("LWR_STATUS", bad)
        sim.AdvanceTo(sim.get_context().get_time() + 0.01)  # would end the process unguarded
    np.testing.assert_allclose(st.GetOutputPort("lwr.position_measured").Eval(ctx), Q)
    assert st.GetOutputPort("lwr.status_stale").Eval(ctx)[0] == 0.0
    lcm.Publish("LWR_STATUS", good)
    sim.AdvanceTo(sim.get_context().get_time() + 0.01)
    np.testing.assert_allclose(st.GetOutputPort("lwr.position_measured").Eval(ctx), Q + 0.1)


@pytest.mark.slow
def test_iiwa14_station_drives_drakes_simulated_iiwa_on_the_iiwa_channels():
    scenario = load_scenario("iiwa14_cell")
    scenario.station = "hardware"
    b = DiagramBuilder()
    # Drake's side: the iiwa model (ours, by the scenario's directives) in a plant, driven by
    # ApplyDriverConfig(IiwaDriver): it subscribes IIWA_COMMAND and publishes IIWA_STATUS.
    buses = ApplyLcmBusConfig({"default": DrakeLcmParams(lcm_url="memq://")}, b)
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001), b)
    arm_only = ModelDirectives(directives=scenario.directives[:2])  # add_model iiwa, weld
    models = ProcessModelDirectives(directives=arm_only, parser=make_parser(plant))
    plant.Finalize()
    iiwa = plant.GetModelInstanceByName("iiwa")
    q0 = np.deg2rad(scenario.arm.initial_q_deg)
    plant.SetDefaultPositions(iiwa, q0)
    ApplyDriverConfig(scenario.model_drivers["iiwa"], "iiwa", plant,
                      {m.model_name: m for m in models}, buses, b)
    # Ours: the hardware station on drake-iiwa-driver's channels, the same LCM.
    lcm = buses.Find("test", "default")
    station = b.AddSystem(make_hardware_station(scenario, _station_config("IIWA_STATUS",
                                                                          "IIWA_COMMAND"), lcm))
    goal = q0 + np.deg2rad([5.0, -4.0, 3.0, 6.0, -5.0, 4.0, 8.0])
    b.Connect(b.AddSystem(ConstantVectorSource(goal)).get_output_port(),
              station.GetInputPort("lwr.position"))
    b.Connect(b.AddSystem(ConstantVectorSource(np.zeros(5))).get_output_port(),
              station.GetInputPort("gripper.command"))
    diagram = b.Build()
    sim = Simulator(diagram)
    sim.Initialize()
    sim.AdvanceTo(2.0)
    ctx = sim.get_context()
    q_plant = plant.GetPositions(plant.GetMyContextFromRoot(ctx), iiwa)
    sctx = station.GetMyContextFromRoot(ctx)
    q_seen = station.GetOutputPort("lwr.position_measured").Eval(sctx)
    # The simulated iiwa reached the station's command (Drake's position-only driver: PD with
    # gravity compensation; 2 s is many of its time constants) ...
    np.testing.assert_allclose(q_plant, goal, atol=np.deg2rad(0.5))
    # ... and the station reports the simulated arm's joints from its IIWA_STATUS (≤ one
    # 5 ms status period behind).
    np.testing.assert_allclose(q_seen, q_plant, atol=np.deg2rad(0.2))
    assert station.GetOutputPort("lwr.status_stale").Eval(sctx)[0] == 0.0
