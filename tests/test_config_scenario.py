"""Scenario loading: defaults, shipped scenarios, and errors that name the key."""

from __future__ import annotations

import pytest

from drake_fold.config.validation import ConfigError
from drake_fold.scenario import (
    Scenario,
    load_scenario,
    scenario_from_text,
    shipped_scenarios,
)


def test_shipped_two_folds_loads_with_defaults():
    assert "two_folds" in shipped_scenarios()
    sc = load_scenario("two_folds")
    assert sc.station == "sim"
    assert sc.cell.table_top_height == pytest.approx(0.20)
    assert sc.cell.fabric_center_xy == [0.52, 0.0]
    assert sc.operator.standing_position == [1.22, 0.0, -0.70]


@pytest.mark.parametrize(
    "text, key",
    [
        ("cell: {table_hieght: 0.3}", "cell.table_hieght"),
        ("fabric: {areal_density: -1.0}", "fabric.areal_density"),
        ("fabric: {areal_density: .nan}", "fabric.areal_density"),
        ("plant_config: {time_step: fast}", "plant_config"),
        ("station: robot", "station"),
        ("arm: {initial_q_deg: [0, 0, 0]}", "arm.initial_q_deg"),
        ("kinect: {rate: 1000.0}", "kinect.rate"),
        ("seed: 1.5", "seed"),
        ("operator: {never_grab: 3}", "operator.never_grab"),
        ("cell: [1, 2]", "cell"),
        ("fabric: {size: [0.3, .inf]}", "fabric.size[1]"),
    ],
)
def test_bad_values_name_the_key(text, key):
    with pytest.raises(ConfigError) as e:
        scenario_from_text(text)
    assert str(e.value).startswith(key), str(e.value)


def test_unknown_top_level_key():
    with pytest.raises(ConfigError, match="^controler: unknown key"):
        scenario_from_text("controler: default")


def test_missing_file_and_unknown_name(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="unknown scenario"):
        load_scenario("no_such_scenario")


def test_invalid_yaml(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("cell: {table_top_height: [0.2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scenario(p)


def test_overrides_from_file(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("seed: 7\nfabric: {size: [0.4, 0.4]}\n")
    sc = load_scenario(p)
    assert sc.seed == 7 and sc.fabric.size == [0.4, 0.4]
    assert sc.fabric.areal_density == Scenario().fabric.areal_density


def test_the_scenario_s_drake_plant_config_builds_the_plant():
    from pydrake.multibody.plant import DiscreteContactApproximation

    from drake_fold.station.sim_station import build_sim_station

    sc = scenario_from_text("plant_config: {time_step: 0.002, discrete_contact_approximation: sap}")
    assert sc.plant_config.contact_model == "point"  # the rest keeps the cell's default
    parts = build_sim_station(sc)
    assert parts.plant.time_step() == 0.002
    assert (parts.plant.get_discrete_contact_approximation()
            == DiscreteContactApproximation.kSap)


def test_an_old_top_level_time_step_says_where_it_went():
    with pytest.raises(ConfigError, match=r"time_step: moved to plant_config\.time_step"):
        scenario_from_text("time_step: 0.004")


def test_a_scenario_pickles_for_worker_processes_with_its_drake_configs():
    import pickle

    sc = scenario_from_text("plant_config: {time_step: 0.002}\n"
                            "visualization: {publish_period: 0.05}\nseed: 7")
    back = pickle.loads(pickle.dumps(sc))
    assert back.plant_config.time_step == 0.002
    assert back.plant_config.discrete_contact_approximation == "lagged"
    assert back.visualization.publish_period == 0.05
    assert back.seed == 7 and back.fabric == sc.fabric


def test_the_robot_is_placed_by_model_directives():
    from drake_fold.model_directives import DEFAULT_DIRECTIVES_YAML

    sc = load_scenario("two_folds")
    kinds = [("add_model" if d.add_model else "add_weld") for d in sc.directives]
    assert kinds == ["add_model", "add_weld"] * 3
    # The same directives written out in a scenario file load to the same list.
    text = "directives:" + DEFAULT_DIRECTIVES_YAML.split("directives:", 1)[1]
    assert [d.add_model.name for d in scenario_from_text(text).directives
            if d.add_model] == ["lwr", "ati_gamma", "reflex"]


@pytest.mark.parametrize("text, words", [
    ("directives: [{add_model: {name: lwr, file: 'package://drake_fold_models/lwr/no.sdf'}}]",
     "directives[0]: no such model file"),
    ("directives:\n- add_model: {name: lwr, file: 'package://drake_fold_models/lwr/lwr.sdf'}\n"
     "- add_weld: {parent: world, child: 'lwr::no_such_frame'}", "directives[1]:"),
    ("directives: [{add_modl: {name: x}}]", "directives[0].add_modl: unknown key"),
    ("directives:\n- add_model: {name: lwr, file: 'package://drake_fold_models/lwr/lwr.sdf'}\n"
     "- add_weld: {parent: world, child: 'lwr::lwr_link_0'}",
     "no model instance named 'ati_gamma'"),
    ("directives:\n- add_model: {name: lwr, file: 'package://drake_fold_models/lwr/lwr.sdf'}\n"
     "- add_weld: {parent: world, child: 'lwr::lwr_link_0', X_PC: {translation: [0.1, 0, 0]}}\n"
     "- add_model: {name: ati_gamma, file: "
     "'package://drake_fold_models/ati_gamma/ati_gamma.sdf'}\n"
     "- add_weld: {parent: 'lwr::lwr_flange', child: 'ati_gamma::ft_sensor_body'}",
     "must be welded at the world origin"),
])
def test_a_bad_directive_is_a_config_error_naming_it(text, words):
    with pytest.raises(ConfigError) as e:
        scenario_from_text(text)
    assert words in str(e.value), str(e.value)
