"""Tactile slip test (the fingers' contact flags) and where the flags come from."""

from __future__ import annotations

import math

import numpy as np

from drake_fold.config.task import GraspConfig
from drake_fold.control.grasp_core import ContactWatch, GraspStep, watch_contact
from drake_fold.drivers.lcmtypes import lcmt_df_gripper_status
from drake_fold.station.hardware_station import gripper_contact_vector
from drake_fold.station.sim_signals import finger_contact

CFG = GraspConfig()
ON, OFF, NONE = np.ones(3), np.zeros(3), np.full(3, np.nan)


def _run(samples, dt=0.01, cfg=CFG):
    w, fired = ContactWatch(), []
    for i, c in enumerate(samples):
        w, slipped = watch_contact(w, i * dt, c, cfg)
        fired.append(slipped)
    return w, fired


def test_contact_lost_for_the_slip_time_is_a_slip():
    _, fired = _run([ON] * 20 + [OFF] * 20, dt=1 / 64)
    # Lost at sample 20 (t = 0.3125 s); 0.1 s later (from sample 27) it is a slip, not before.
    assert not any(fired[:27]) and all(fired[27:])


def test_a_short_dropout_of_the_flags_is_not_a_slip():
    w, fired = _run([ON] * 10 + [OFF] * 5 + [ON] * 10 + [OFF] * 9)
    assert not any(fired)
    assert w.seen and math.isfinite(w.lost_since)


def test_one_finger_in_contact_is_enough():
    _, fired = _run([ON] * 5 + [np.array([0.0, 0.0, 1.0])] * 50)
    assert not any(fired)


def test_never_armed_without_contact_and_never_with_nan_flags():
    assert not any(_run([OFF] * 100)[1])  # a grasp that never reported contact
    assert not any(_run([ON] * 5 + [NONE] * 100)[1])  # a gripper without tactile flags
    w, fired = _run([ON] * 5 + [np.array([0.0, np.nan, 0.0])] * 100)
    assert not any(fired) and math.isnan(w.lost_since)


def test_the_test_can_be_switched_off():
    cfg = GraspConfig(contact_slip_test=False)
    assert not any(_run([ON] * 5 + [OFF] * 100, cfg=cfg)[1])


def test_simulated_fingers_touch_the_cloth_while_the_grasp_holds_it():
    np.testing.assert_array_equal(finger_contact(np.array([12.0, -1.0])), ON)
    np.testing.assert_array_equal(finger_contact(np.array([-1.0, 40.0])), OFF)
    np.testing.assert_array_equal(finger_contact(np.array([np.nan, 3.0])), OFF)
    np.testing.assert_array_equal(finger_contact(np.array([])), OFF)


def test_hardware_flags_are_any_sensor_of_each_finger():
    msg = lcmt_df_gripper_status()
    # before the first message: not reported
    assert np.all(np.isnan(gripper_contact_vector(msg, tactile=True)))
    msg.utime = 5
    msg.contact = [[False] * 9, [False] * 8 + [True], [True] * 9]
    msg.tactile_reported = True
    np.testing.assert_array_equal(gripper_contact_vector(msg, tactile=True), [0.0, 1.0, 1.0])
    # a hand without tactile sensing, or a message without the flags: not reported (NaN), so
    # the grasp check uses the finger load (the upstream driver does not fill contact)
    assert np.all(np.isnan(gripper_contact_vector(msg, tactile=False)))
    msg.tactile_reported = False
    assert np.all(np.isnan(gripper_contact_vector(msg, tactile=True)))


def test_the_fingers_decide_the_load_check_when_they_report():
    from test_grasp_core import run_grasp

    # A light held corner (0.1 N < min_lift_force 0.2 N) with the fingers touching it: held.
    assert run_grasp(GraspConfig(), load=0.1, finger_contact=ON)[0].step == GraspStep.DONE
    # A full load but no finger in contact: the pinch holds nothing.
    s, _ = run_grasp(GraspConfig(), load=1.0, finger_contact=OFF)
    assert s.step == GraspStep.FAILED and "no finger contact" in s.failure
    # Without flags, or with the check off, the load decides as before.
    s, _ = run_grasp(GraspConfig(), load=0.1, finger_contact=NONE)
    assert s.step == GraspStep.FAILED and "corner not lifted" in s.failure
    s, _ = run_grasp(GraspConfig(contact_grasp_check=False), load=0.1, finger_contact=ON)
    assert s.step == GraspStep.FAILED and "corner not lifted" in s.failure
