"""The hardware station: port names/sizes as drake_fold.ports and the sim station; LCM in/out."""

from __future__ import annotations

import time

import numpy as np
import pytest
from drake import lcmt_force_torque, lcmt_iiwa_command
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import PortDataType

from drake_fold import ports
from drake_fold.config.hardware import HardwareConfig
from drake_fold.drivers import kinect_protocol as kp
from drake_fold.drivers.kuka_driver import status_message
from drake_fold.drivers.lcmtypes import lcmt_df_gripper_command, lcmt_df_gripper_status
from drake_fold.kinect_bodies import Body, BodyFrame
from drake_fold.scenario import load_scenario
from drake_fold.station.hardware_station import make_hardware_station


def _ports(system):
    def size(p):
        return None if p.get_data_type() == PortDataType.kAbstractValued else p.size()

    ins = {system.get_input_port(i).get_name(): size(system.get_input_port(i))
           for i in range(system.num_input_ports())}
    outs = {system.get_output_port(i).get_name(): size(system.get_output_port(i))
            for i in range(system.num_output_ports())}
    return ins, outs


@pytest.fixture(scope="module")
def hw_station():
    return make_hardware_station(load_scenario(), HardwareConfig(lcm_url="memq://",
                                                                 status_wait=0.0),
                                 DrakeLcm("memq://"))


def test_hardware_station_exports_exactly_the_station_ports(hw_station):
    ins, outs = _ports(hw_station)
    assert ins == ports.STATION_INPUTS
    assert outs == {**ports.STATION_OUTPUTS, **ports.KINECT_OUTPUTS}
    assert not any(name.startswith(ports.TRUTH_PREFIX) for name in outs)


def test_hardware_and_sim_stations_export_the_same_ports(hw_station):
    from drake_fold.station.sim_station import make_sim_station

    sim_ins, sim_outs = _ports(make_sim_station(load_scenario()))
    hw_ins, hw_outs = _ports(hw_station)
    sim_outs = {k: v for k, v in sim_outs.items() if not k.startswith(ports.TRUTH_PREFIX)}
    assert sim_ins == hw_ins
    assert sim_outs == hw_outs


def test_station_round_trip_over_memq():
    lcm = DrakeLcm("memq://")
    scenario = load_scenario()
    hw = HardwareConfig(lcm_url="memq://", status_wait=0.0)
    hw.reflex.tactile = True  # a hand whose driver fills the contact flags
    station = make_hardware_station(scenario, hw, lcm)
    commands, grips = [], []
    lcm.Subscribe("LWR_COMMAND", lambda d: commands.append(lcmt_iiwa_command.decode(d)))
    lcm.Subscribe("REFLEX_COMMAND", lambda d: grips.append(lcmt_df_gripper_command.decode(d)))
    q = np.linspace(-0.3, 0.3, 7)
    lcm.Publish("LWR_STATUS", status_message(q, q * 0.1, q + 0.01, time.time()).encode())
    ft = lcmt_force_torque()
    ft.fx, ft.fy, ft.fz, ft.tx, ft.ty, ft.tz = 1.0, 2.0, -5.0, 0.1, 0.2, 0.3
    ft.timestamp = int(time.time() * 1e6)
    lcm.Publish("FT_WRENCH", ft.encode())
    g = lcmt_df_gripper_status()
    g.utime, g.position = int(time.time() * 1e6), [0.5, 0.6, 0.7, 0.1, 0.2]
    g.contact = [[True] + [False] * 8, [False] * 9, [False] * 4 + [True] * 5]
    g.tactile_reported = True
    lcm.Publish("REFLEX_STATUS", g.encode())
    body = Body(7, np.full((25, 3), 0.4), np.full(25, 2), hand_right=3)
    lcm.Publish("KINECT_BODIES", kp.body_frame_to_lcm(BodyFrame(2.5, [body])).encode())

    sim = Simulator(station)
    ctx = station.GetMyContextFromRoot(sim.get_mutable_context())
    station.GetInputPort("lwr.position").FixValue(ctx, np.full(7, 0.25))
    station.GetInputPort("gripper.command").FixValue(ctx, np.array([3.4, 3.4, 3.4, 0.0, 0.0]))
    t0 = time.time()
    sim.Initialize()
    sim.AdvanceTo(0.1)
    np.testing.assert_allclose(station.GetOutputPort("lwr.position_measured").Eval(ctx), q)
    np.testing.assert_allclose(station.GetOutputPort("lwr.velocity_estimated").Eval(ctx),
                               q * 0.1)
    np.testing.assert_allclose(station.GetOutputPort("lwr.position_commanded").Eval(ctx),
                               q + 0.01)
    np.testing.assert_allclose(station.GetOutputPort("ft.wrench_measured").Eval(ctx),
                               [1, 2, -5, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(station.GetOutputPort("gripper.state").Eval(ctx),
                               [0.5, 0.6, 0.7, 0.1, 0.2])
    np.testing.assert_array_equal(station.GetOutputPort("gripper.contact").Eval(ctx), [1, 0, 1])
    assert station.GetOutputPort("lwr.status_stale").Eval(ctx)[0] == 0.0
    frame = station.GetOutputPort("kinect.body_frames").Eval(ctx)
    assert frame.timestamp == 2.5 and frame.bodies[0].hand_right == 3
    # Commands go out at the control period, stamped with the wall clock [µs].
    assert len(commands) >= int(0.1 / scenario.control_period) - 1
    assert commands[-1].joint_position == pytest.approx([0.25] * 7)
    assert t0 - 1 < commands[-1].utime * 1e-6 < time.time() + 1
    assert grips and grips[-1].position == pytest.approx([3.4, 3.4, 3.4, 0, 0])


def test_make_station_builds_the_hardware_kind():
    from drake_fold.station import make_station

    scenario = load_scenario()
    scenario.station = "hardware"
    scenario.lcm_buses["default"].lcm_url = "memq://"
    station = make_station(scenario)
    assert _ports(station)[1] == {**ports.STATION_OUTPUTS, **ports.KINECT_OUTPUTS}


def test_kinect_playback_of_a_jsonl_recording_keeps_its_rate(tmp_path):
    import threading

    import lcm as lcm_py

    from drake_fold.config.hardware import hardware_config_from_text
    from drake_fold.datasets.recording import RecordingWriter
    from drake_fold.drivers.kinect_driver import KinectDriver
    from drake_fold.drivers.lcmtypes import lcmt_df_kinect_bodies

    path = tmp_path / "session.jsonl"
    writer = RecordingWriter(path)
    for k in range(12):
        writer.body_frame(BodyFrame(k / 30.0, [Body(3, np.full((25, 3), 0.01 * k),
                                                    np.full(25, 2))]))
    writer.close()
    cfg = hardware_config_from_text(f"kinect: {{source: playback, recording: {path}, "
                                    "loop: false}")
    lc = lcm_py.LCM("memq://")
    got = []
    lc.subscribe("KINECT_BODIES", lambda _c, d: got.append(
        (time.monotonic(), kp.lcm_to_body_frame(lcmt_df_kinect_bodies.decode(d)))))
    driver = KinectDriver(cfg, lc, log=lambda line: None)
    stop = threading.Event()
    thread = threading.Thread(target=driver.run, args=(stop,))
    thread.start()
    deadline = time.monotonic() + 3.0
    while len(got) < 12 and time.monotonic() < deadline:
        lc.handle_timeout(20)
    thread.join(2.0)
    assert len(got) == 12
    span = got[-1][0] - got[0][0]
    assert span == pytest.approx(11 / 30.0, abs=0.05)
    assert got[5][1].bodies[0].positions[0, 0] == pytest.approx(0.05)
