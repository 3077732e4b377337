"""docs/own_cell.md's YAML examples load as they are written (the page stays true)."""

from __future__ import annotations

import re
from pathlib import Path

from drake_fold.config.hardware import hardware_config_from_text
from drake_fold.scenario import scenario_from_text

PAGE = Path(__file__).resolve().parents[1] / "docs" / "own_cell.md"


def test_every_yaml_example_of_the_page_loads():
    blocks = re.findall(r"```yaml\n(.*?)```", PAGE.read_text(), re.S)
    assert len(blocks) == 5
    cell, directives, arm, buses, channels = blocks
    s = scenario_from_text(cell)
    assert s.cell.fabric_center_xy == [0.60, 0.05]
    assert [d.add_model.name for d in scenario_from_text(directives).directives
            if d.add_model] == ["lwr", "ati_gamma", "reflex"]
    assert hardware_config_from_text(channels).channels.ft == "FT_WRENCH"
    iiwa = scenario_from_text(arm)
    assert iiwa.arm.spec.name == "iiwa14" and list(iiwa.model_drivers) == ["iiwa"]
    assert scenario_from_text(buses).model_drivers["lwr"].control_mode == "position_only"
    for example in re.findall(r"\| `((?:plant_config|simulator_config|visualization): \{.*?\})` \|",
                              PAGE.read_text()):
        scenario_from_text(example)
