"""Controller presets: every shipped YAML loads, bad values name the key."""

from __future__ import annotations

import numpy as np
import pytest

from drake_fold.config.validation import ConfigError
from drake_fold.control.presets import (
    ControllerPreset,
    list_presets,
    load_preset,
    preset_from_text,
)


def test_shipped_presets_are_the_three_variants():
    assert {"original", "default", "admittance"} <= set(list_presets())


@pytest.mark.parametrize("name", list_presets())
def test_every_preset_loads(name):
    preset = load_preset(name)
    assert isinstance(preset, ControllerPreset)
    assert preset.name == name
    assert preset.period > 0
    assert preset.diff_ik.nominal_q.shape == (7,)
    assert np.all(preset.diff_ik.acceleration_limit > 0)


def test_original_preset_reproduces_the_seed_numbers():
    p = load_preset("original")
    assert p.follower == "original" and p.tracker == "original"
    assert p.original.command_rate == pytest.approx(1.125)
    assert p.original.dead_zone == pytest.approx(0.0005)
    assert p.original.clamp_horizontal == pytest.approx(0.047)
    assert (p.original.clamp_up, p.original.clamp_down) == pytest.approx((0.007, 0.0035))
    assert p.admittance.law == "off"  # the seed's force correction never reached the robot
    intended = load_preset("original_intended")  # the paper's description of it
    assert intended.follower == "original" and intended.admittance.law == "proportional"
    assert intended.admittance.kp == pytest.approx(1.35e-3)
    assert intended.admittance.dead_zone == pytest.approx(2.0)
    assert intended.original == p.original and intended.tracker == p.tracker


def test_default_preset_is_mpc_with_collaborative_speed():
    p = load_preset("default")
    assert p.follower == "mpc"
    assert p.mpc.max_speed == pytest.approx(0.25)
    # within the ISO 10218-1 reduced speed 0.25 m/s, no override; the diff-IK's Cartesian cap
    # below it so the commanded grasp point never reaches it
    assert p.safety.ee_speed_limit == pytest.approx(0.25) and not p.safety.ee_speed_override
    assert p.diff_ik.cartesian_speed_limit < p.safety.ee_speed_limit
    assert p.safety.tension_limit == pytest.approx(40.0)
    assert (p.safety.force_overload, p.safety.torque_overload) == (65.0, 5.0)
    assert (p.safety.kinect_timeout, p.safety.ft_timeout) == (0.2, 0.02)


def test_bad_values_name_the_key():
    with pytest.raises(ConfigError, match=r"mpc\.max_speed"):
        preset_from_text("mpc: {max_speed: -1.0}")
    with pytest.raises(ConfigError, match=r"diff_ik\.bogus: unknown key"):
        preset_from_text("diff_ik: {bogus: 1}")
    with pytest.raises(ConfigError, match=r"follower"):
        preset_from_text("follower: teleport")
    with pytest.raises(ConfigError, match=r"diff_ik\.nominal_q_deg"):
        preset_from_text("diff_ik: {nominal_q_deg: [0, 0]}")
    with pytest.raises(ConfigError, match=r"mpc\.workspace_min"):
        preset_from_text("mpc: {workspace_min: [1, 0, 0], workspace_max: [0.5, 1, 1]}")


def test_unknown_preset_name_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match="default"):
        load_preset("no_such_preset")
