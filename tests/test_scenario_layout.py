"""Cloth layouts the cell cannot use are configuration errors at load, naming the key."""

from __future__ import annotations

import pytest

from drake_fold.config.validation import ConfigError
from drake_fold.scenario import (
    cloth_corners_xy,
    load_scenario,
    scenario_from_text,
    shipped_scenarios,
)


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_layout_is_valid(name):
    load_scenario(name)


@pytest.mark.parametrize("text, key, words", [
    # table x 0.22..1.02: a 0.3 m cloth centred at 0.9 reaches 1.05
    ("cell: {fabric_center_xy: [0.9, 0.0]}", "cell.fabric_center_xy", "does not fit on the table"),
    ("fabric: {size: [0.5, 1.3]}", "cell.fabric_center_xy", "does not fit on the table"),
    # the table moved under the base, the cloth's near edge 0.05 m from the base's axis
    ("cell: {table_center_xy: [0.3, 0.0], fabric_center_xy: [0.2, 0.0]}\nfabric: {size: [0.3, 0.3]}",
     "cell.fabric_center_xy", "robot base"),
    # Kinect 3 m out at 1.3 m over the table: the cloth at 0.52 m is 2.5 m off its axis
    ("cell: {kinect_position: [3.0, 0.0, 1.5]}", "cell.kinect_position", "outside the Kinect"),
    ("cell: {kinect_position: [0.52, 0.0, 0.25]}", "cell.kinect_position", "outside the Kinect"),
    # table top at 0.20 m: a park point 0.10 m above it puts the fingers in the cloth
    ("task: {park_position: [0.3, 0.0, 0.30]}", "task.park_position", "above the table top"),
    ("task: {park_position: [0.3, 0.0]}", "task.park_position", "3 numbers"),
])
def test_an_unusable_layout_names_the_key(text, key, words):
    with pytest.raises(ConfigError, match=key) as e:
        scenario_from_text(text)
    assert words in str(e.value)


def test_a_rotated_cloth_has_its_corners_where_the_rotation_puts_them():
    s = scenario_from_text("cell: {fabric_center_xy: [0.6, 0.1], fabric_yaw_deg: 90.0}")
    xy = cloth_corners_xy(s)
    # 0.3 (x) x 0.5 (y) turned by 90°: 0.5 along x, 0.3 along y about (0.6, 0.1)
    assert xy[:, 0].min() == pytest.approx(0.35) and xy[:, 0].max() == pytest.approx(0.85)
    assert xy[:, 1].min() == pytest.approx(-0.05) and xy[:, 1].max() == pytest.approx(0.25)
