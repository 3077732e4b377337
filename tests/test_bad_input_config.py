"""Malformed and hostile configuration: every error is a ConfigError naming the key, raised
while loading — before a station, a driver or a simulation is built."""

from __future__ import annotations

import pytest

from drake_fold.cli import main
from drake_fold.config.hardware import hardware_config_from_text, load_hardware_config
from drake_fold.config.validation import ConfigError
from drake_fold.control.presets import load_preset, preset_from_text
from drake_fold.faults.suite import SUITE_PATH, load_cases
from drake_fold.paths import scenarios_dir
from drake_fold.scenario import scenario_from_text

HW_DIR = scenarios_dir().parents[1] / "hw"

SCENARIO_CASES = [
    # unknown keys, at every depth
    ("seeed: 3", "seeed"),
    ("task: {grasp: {pinch_tme: 1.0}}", "task.grasp.pinch_tme"),
    ("faults: [{kind: ft_spike, magnitud: 5}]", "faults[0].magnitud"),
    # wrong types
    ("duration_limit: [1, 2]", "duration_limit"),
    ("operator: {height: tall}", "operator.height"),
    ("task: {folds: 1.5}", "task.folds"),
    ("faults: {kind: ft_spike}", "faults"),
    ("kinect: {occlusion: yes please}", "kinect.occlusion"),
    ("operator: {standing_position: 1.2}", "operator.standing_position"),
    # NaN / inf
    ("task: {grasp: {descend_speed: .nan}}", "task.grasp.descend_speed"),
    ("ft_sensor: {bias: [0, 0, .inf, 0, 0, 0]}", "ft_sensor.bias[2]"),
    ("faults: [{kind: ft_spike, magnitude: .nan}]", "faults[0].magnitude"),
    # negative limits
    ("task: {hold_timeout: -1.0}", "task.hold_timeout"),
    ("operator: {fold_speed: 0.0}", "operator.fold_speed"),
    ("faults: [{kind: kinect_dropout, duration: -0.5}]", "faults[0].duration"),
    ("faults: [{kind: kinect_spike, magnitude: -0.5}]", "faults[0].magnitude"),
    # absurd rates and steps
    ("kinect: {rate: 100000.0}", "kinect.rate"),
    ("ft_sensor: {rate: 0.5}", "ft_sensor.rate"),
    ("plant_config: {time_step: 1.0e-9}", "plant_config.time_step"),
    ("time_step: 0.004", "time_step: moved to plant_config.time_step"),
    ("control_period: 100.0", "control_period"),
    ("camera: {rate: 1.0e6}", "camera.rate"),
    # bad choices and fault combinations
    ("faults: [{kind: meteor_strike}]", "faults[0].kind"),
    ("faults: [{kind: solver_failure, trigger: grasped}]", "faults[0].trigger"),
    ("faults: [{kind: joint_nan, magnitude: 7}]", "faults[0].magnitude"),
    ("faults: [{kind: ft_spike, rate: 2.0}]", "faults[0].rate"),
    ("faults: [{kind: second_person, magnitude: 50.0}]", "faults[0].magnitude"),
]


@pytest.mark.parametrize("text, key", SCENARIO_CASES)
def test_hostile_scenario_yaml_names_the_key(text, key):
    with pytest.raises(ConfigError) as e:
        scenario_from_text(text)
    assert str(e.value).startswith(key), str(e.value)


HARDWARE_CASES = [
    ("channels: {ft: LWR_STATUS}", "channels.ft"),  # a clash with the arm's status channel
    ("channels: {kinect: ''}", "channels.kinect"),
    ("kuka: {hots: 10.0.0.1}", "kuka.hots"),
    ("kuka: {link: ethercat}", "kuka.link"),
    ("kuka: {kvp_port: 70000}", "kuka.kvp_port"),
    ("kuka: {kvp_port: seven}", "kuka.kvp_port"),
    ("kuka: {kvp_period: 1.0e-9}", "kuka.kvp_period"),
    ("kuka: {status_period: 0.0}", "kuka.status_period"),
    ("kuka: {velocity_scale: .nan}", "kuka.velocity_scale"),
    ("kuka: {velocity_scale: 3.0}", "kuka.velocity_scale"),
    ("kuka: {max_step: -0.1}", "kuka.max_step"),
    ("kuka: {command_expiry: .inf}", "kuka.command_expiry"),
    ("ati: {counts_per_force: 0.0}", "ati.counts_per_force"),
    ("ati: {counts_per_torque: -333.0}", "ati.counts_per_torque"),
    ("ati: {axis_signs: [1, 1, 1]}", "ati.axis_signs"),
    ("ati: {axis_signs: [1, 1, 1, 1, 1, 0.5]}", "ati.axis_signs"),
    ("ati: {baudrate: 1}", "ati.baudrate"),
    ("ati: {mode: hex}", "ati.mode"),
    ("reflex: {command_period: 1.0e-6}", "reflex.command_period"),
    ("kinect: {rate_scale: 1.0e9}", "kinect.rate_scale"),
    ("channels: {lwr_command: 5}", "channels.lwr_command"),
    ("status_wait: -1", "status_wait"),
    ("kuka: [1, 2]", "kuka"),
]


@pytest.mark.parametrize("text, key", HARDWARE_CASES)
def test_hostile_hardware_yaml_names_the_key(text, key):
    with pytest.raises(ConfigError) as e:
        hardware_config_from_text(text)
    assert str(e.value).startswith(key), str(e.value)


def test_shipped_hardware_yamls_load():
    for path in sorted(HW_DIR.glob("*.yaml")):
        assert load_hardware_config(path).name


PRESET_CASES = [
    ("diff_ik: {position_gain: .nan}", "diff_ik.position_gain"),
    ("mpc: {position_weight: .inf}", "mpc.position_weight"),
    ("admittance: {damping: -60.0}", "admittance.damping"),
    ("safety: {ee_speed_limit: -0.4}", "safety.ee_speed_limit"),
    ("safety: {tension_limit: 0.0}", "safety.tension_limit"),
    ("safety: {tracking_error_deg: 0.0}", "safety.tracking_error_deg"),
    ("safety: {velocity_fraction: 50.0}", "safety.velocity_fraction"),
    ("safety: {workspace_min: [1.0, 0.0, 0.5], workspace_max: [0.5, 0.5, 0.9]}", "safety"),
    ("period: 1.0e-7", "period"),
    ("follower: teleport", "follower"),
    ("safety: {abort_cuases: [ft_overload]}", "safety.abort_cuases"),
]


@pytest.mark.parametrize("text, key", PRESET_CASES)
def test_hostile_controller_preset_names_the_key(text, key):
    with pytest.raises(ConfigError) as e:
        preset_from_text(text)
    assert str(e.value).startswith(key), str(e.value)


def test_shipped_presets_and_fault_suite_load():
    for name in ("default", "original", "admittance"):
        assert load_preset(name).safety.tension_limit > 0
    cases = load_cases(SUITE_PATH)
    assert len(cases) == 20 and len({c.name for c in cases}) == 20
    assert all(len(c.seeds) >= 3 for c in cases)


@pytest.mark.parametrize("text, key", [
    ("cases: [{name: a, expect: {reaction: panic, deadline: 1, outcome: resume}}]",
     "cases[0].expect"),
    ("cases: [{name: a, expect: {reaction: hold, deadline: -1, outcome: resume}}]",
     "cases[0].expect"),
    ("cases: [{name: a, expect: {reaction: hold, deadline: 1, outcome: resume}, "
     "scenario: {faults: [{kind: nope}]}}]", "cases[0].scenario.faults[0].kind"),
    ("cases: [{name: a, expct: {}}]", "cases[0].expct"),
    ("cases: [{name: a, expect: {reaction: hold, deadline: 1, outcome: resume}}, "
     "{name: a, expect: {reaction: hold, deadline: 1, outcome: resume}}]", "cases"),
    ("runs: []", "<top>"),
])
def test_hostile_fault_suite_names_the_key(tmp_path, text, key):
    p = tmp_path / "suite.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_cases(p)
    assert str(e.value).startswith(key), str(e.value)


def _forbid(monkeypatch, module: str, name: str) -> None:
    def boom(*_a, **_k):
        raise AssertionError(f"{module}.{name} was called for a bad config")
    monkeypatch.setattr(f"{module}.{name}", boom)


def test_cli_rejects_a_bad_scenario_before_building_anything(tmp_path, monkeypatch, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("task: {hold_timeout: -1}\n")
    _forbid(monkeypatch, "drake_fold.station.sim_station", "make_sim_station")
    _forbid(monkeypatch, "drake_fold.simulation", "run_simulation")
    assert main(["simulate", "--scenario", str(bad), "--no-replay"]) == 2
    assert "task.hold_timeout" in capsys.readouterr().err


def test_cli_rejects_a_bad_hardware_config_before_connecting(tmp_path, monkeypatch, capsys):
    bad = tmp_path / "hw.yaml"
    bad.write_text("kuka: {velocity_scale: .nan}\n")
    _forbid(monkeypatch, "lcm", "LCM")
    for sub in ("check", "run"):
        assert main(["hardware", sub, "--config", str(bad)]) == 2
        assert "kuka.velocity_scale" in capsys.readouterr().err


def test_cli_rejects_unknown_fault_scenario_names(capsys):
    assert main(["faults", "--only", "kinect_dropout_0.5s,no_such_fault", "--list"]) == 2
    assert "no_such_fault" in capsys.readouterr().err
