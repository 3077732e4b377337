"""TaskConfig / GraspConfig / GrabConfig load from YAML and name the offending key."""

from __future__ import annotations

import pytest

from drake_fold.config.task import TaskConfig
from drake_fold.config.validation import ConfigError, load_typed, validate


def test_defaults_validate_and_yaml_overrides():
    validate(TaskConfig())
    cfg = load_typed(TaskConfig, text="wait_timeout: 5.0\ngrab: {radius: 0.07}\n"
                                      "grasp: {contact_force_step: 0.8, pinch: [2.0, 2.0, 1.9]}\n")
    assert cfg.wait_timeout == 5.0 and cfg.grab.radius == 0.07
    assert cfg.grasp.contact_force_step == 0.8 and cfg.grasp.pinch == [2.0, 2.0, 1.9]
    assert cfg.grab.dwell == 0.5  # untouched default


@pytest.mark.parametrize("text,key", [
    ("grab: {radius: -1.0}", "grab.radius"),
    ("grasp: {pinch: [1.0, 2.0]}", "grasp.pinch"),
    ("grasp: {no_such: 1}", "grasp.no_such"),
    ("folds: 3", "folds"),
    ("hold_timeout: .nan", "hold_timeout"),
])
def test_bad_values_name_the_key(text, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_typed(TaskConfig, text=text)
