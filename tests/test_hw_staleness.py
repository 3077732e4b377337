"""Feedback staleness in the hardware station and the supervisor's ``arm_stale`` cause.

Expected values come from the message ages set here (the wall clock against ``utime``) and the
rule in HardwareConfig.expiry, not from the station's code.
"""

from __future__ import annotations

import time

import numpy as np
from drake import lcmt_force_torque

from drake_fold.config.hardware import HardwareConfig
from drake_fold.control.presets import load_preset
from drake_fold.control.safety_core import STATUS_HOLD, STATUS_OK, SafetyCore, SafetyInputs
from drake_fold.drivers.kuka_driver import status_message
from drake_fold.drivers.lcmtypes import lcmt_df_driver_status, lcmt_df_gripper_status
from drake_fold.station.hardware_station import (
    DriverStatusSerializer,
    gripper_contact_vector,
    wrench_vector,
)
from drake_fold.station.iiwa_link import driver_faulted, gated_arm_status

Q = np.linspace(-0.3, 0.3, 7)


def _driver(name: str, state: int, utime: int) -> lcmt_df_driver_status:
    m = lcmt_df_driver_status()
    m.utime, m.driver, m.link, m.state, m.message = utime, name, "kvp", state, "x"
    return m


def test_arm_status_older_than_its_expiry_is_nan_and_stale():
    now = 1000.0
    z = np.zeros(7)
    q, _, _, stale = gated_arm_status(Q, z, Q, now - 0.05, now, z, 0.1)
    np.testing.assert_allclose(q, Q)
    assert not stale
    q, v, qc, stale = gated_arm_status(Q, z, Q, now - 0.15, now, z, 0.1)
    assert np.all(np.isnan(q)) and np.all(np.isnan(v)) and np.all(np.isnan(qc)) and stale
    # none yet: the start pose, stale
    q, v, qc, stale = gated_arm_status(z, z, z, None, now, Q, 0.1)
    np.testing.assert_array_equal(q, Q)
    np.testing.assert_array_equal(v, z)
    assert stale


def test_a_kuka_driver_fault_marks_the_arm_stale_until_it_is_old():
    now = 1000.0
    assert driver_faulted(_driver("kuka", 3, int((now - 0.5) * 1e6)), now, 2.0)
    assert not driver_faulted(_driver("kuka", 3, int((now - 3.0) * 1e6)), now, 2.0)
    assert not driver_faulted(_driver("ati", 3, int((now - 0.1) * 1e6)), now, 2.0)
    assert not driver_faulted(_driver("kuka", 1, int((now - 0.1) * 1e6)), now, 2.0)


def test_driver_status_serializer_keeps_only_its_driver():
    ser = DriverStatusSerializer("kuka")
    value = ser.CreateDefaultValue()
    ser.Deserialize(_driver("kuka", 3, 5).encode(), value)
    ser.Deserialize(_driver("ati", 1, 6).encode(), value)
    ser.Deserialize(b"garbage", value)
    kept = value.get_value().msg
    assert (kept.driver, kept.state, kept.utime) == ("kuka", 3, 5)


def test_wrench_is_nan_before_the_first_sample_and_past_its_expiry():
    now = 50.0
    m = lcmt_force_torque()
    m.fx, m.fz = 1.0, -5.0
    assert np.all(np.isnan(wrench_vector(m, now, 0.1)))  # timestamp 0: never received
    m.timestamp = int((now - 0.02) * 1e6)
    np.testing.assert_allclose(wrench_vector(m, now, 0.1), [1, 0, -5, 0, 0, 0])
    m.timestamp = int((now - 0.3) * 1e6)
    assert np.all(np.isnan(wrench_vector(m, now, 0.1)))


def test_contact_is_nan_unless_the_hand_has_tactile_sensing_and_reported_it():
    now = 10.0
    g = lcmt_df_gripper_status()
    g.utime = int((now - 0.01) * 1e6)
    g.contact = [[False] * 9, [False] * 9, [True] + [False] * 8]
    # The Reflex One's driver leaves the flags unset: zeros are "not reported", not "no contact".
    assert np.all(np.isnan(gripper_contact_vector(g, tactile=False, now=now, expiry=0.5)))
    assert np.all(np.isnan(gripper_contact_vector(g, tactile=True, now=now, expiry=0.5)))
    g.tactile_reported = True
    np.testing.assert_array_equal(gripper_contact_vector(g, True, now, 0.5), [0, 0, 1])
    assert np.all(np.isnan(gripper_contact_vector(g, True, now + 1.0, 0.5)))


def test_the_supervisor_holds_on_a_stale_arm_status_and_resumes():
    preset = load_preset("default")
    core = SafetyCore(preset.safety, preset.period)
    q = np.deg2rad([0.0, 35.0, 0.0, -85.0, 0.0, 60.0, 0.0])
    state = core.start(q)
    t = 1.0
    for stale in (0.0, 1.0, 1.0, 0.0):
        state = core.step(state, t, SafetyInputs(q, q, np.zeros(7), arm_status_stale=stale))
        t += preset.period
        if stale:
            assert state.status == STATUS_HOLD and "arm_stale" in state.active
    assert "arm_stale" not in core.violations(t, SafetyInputs(q, q, arm_status_stale=0.0), state)
    deadline = t + preset.safety.resume_delay + 1.0
    while t < deadline and state.status != STATUS_OK:
        state = core.step(state, t, SafetyInputs(q, q, np.zeros(7), arm_status_stale=0.0))
        t += preset.period
    assert state.status == STATUS_OK


def test_the_hardware_config_expiry_defaults_are_within_the_link_periods():
    hw = HardwareConfig()
    # A status every kvp_period (20 ms) or FRI status_period (5 ms) is fresh; one missed
    # KukaVarProxy io_timeout (0.2 s) is not.
    assert hw.kuka.kvp_period < hw.expiry.arm_status < hw.kuka.io_timeout
    assert hw.expiry.wrench >= 5 * 13 * 10 / hw.ati.baudrate  # five binary records at 38400


def test_station_port_is_stale_without_a_status():
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator

    from drake_fold.scenario import load_scenario
    from drake_fold.station.hardware_station import make_hardware_station

    lcm = DrakeLcm("memq://")
    station = make_hardware_station(load_scenario(), HardwareConfig(lcm_url="memq://",
                                                                    status_wait=0.0), lcm)
    sim = Simulator(station)
    ctx = station.GetMyContextFromRoot(sim.get_mutable_context())
    station.GetInputPort("lwr.position").FixValue(ctx, np.zeros(7))
    station.GetInputPort("gripper.command").FixValue(ctx, np.zeros(5))
    sim.Initialize()
    sim.AdvanceTo(0.02)
    assert station.GetOutputPort("lwr.status_stale").Eval(ctx)[0] == 1.0
    lcm.Publish("LWR_STATUS", status_message(Q, Q * 0, Q, time.time()).encode())
    sim.AdvanceTo(0.04)
    assert station.GetOutputPort("lwr.status_stale").Eval(ctx)[0] == 0.0
    np.testing.assert_allclose(station.GetOutputPort("lwr.position_measured").Eval(ctx), Q)
    time.sleep(0.15)
    sim.AdvanceTo(0.06)
    assert station.GetOutputPort("lwr.status_stale").Eval(ctx)[0] == 1.0
    assert np.all(np.isnan(station.GetOutputPort("lwr.position_measured").Eval(ctx)))
