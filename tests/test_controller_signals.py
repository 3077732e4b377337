"""The controller's signal systems: the target selector."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.framework import InputPortIndex

from drake_fold.control.signals import (
    FOLLOWER_SOURCE,
    MODE_COLLABORATE,
    MODE_DONE,
    MODE_HOLD,
    MODE_POSE,
    TASK_SOURCE,
    TargetSelector,
    select_target,
    selected_source,
)


def test_selected_source_follows_the_selection_rule():
    assert selected_source(MODE_COLLABORATE) == FOLLOWER_SOURCE
    for mode in (MODE_HOLD, MODE_POSE, MODE_DONE, math.nan, math.inf, -math.inf, -1.0, 7.0):
        assert selected_source(mode) == TASK_SOURCE
    assert selected_source(MODE_COLLABORATE + 0.4) == FOLLOWER_SOURCE  # int() as before
    assert isinstance(TASK_SOURCE, InputPortIndex)


@pytest.mark.parametrize("mode", [MODE_HOLD, MODE_POSE, MODE_COLLABORATE, MODE_DONE, math.nan,
                                  math.inf, -math.inf])
def test_target_selector_diagram_passes_the_chosen_inputs(mode):
    rng = np.random.default_rng(1)
    task_t, follower_t, follower_v = rng.normal(size=7), rng.normal(size=7), rng.normal(size=6)
    selector = TargetSelector()
    ctx = selector.CreateDefaultContext()
    selector.GetInputPort("control_mode").FixValue(ctx, [mode])
    selector.GetInputPort("task_target_W").FixValue(ctx, task_t)
    selector.GetInputPort("follower_target_W").FixValue(ctx, follower_t)
    selector.GetInputPort("follower_velocity_W").FixValue(ctx, follower_v)
    rule_mode = int(mode) if np.isfinite(mode) else MODE_HOLD
    want_t, want_v = select_target(rule_mode, task_t, follower_t, follower_v)
    np.testing.assert_array_equal(selector.GetOutputPort("ee_target_W").Eval(ctx), want_t)
    np.testing.assert_array_equal(selector.GetOutputPort("ee_velocity_W").Eval(ctx), want_v)


def test_target_selector_recomputes_when_the_mode_changes():
    selector = TargetSelector()
    ctx = selector.CreateDefaultContext()
    selector.GetInputPort("task_target_W").FixValue(ctx, np.full(7, 1.0))
    selector.GetInputPort("follower_target_W").FixValue(ctx, np.full(7, 2.0))
    selector.GetInputPort("follower_velocity_W").FixValue(ctx, np.full(6, 3.0))
    port = selector.GetInputPort("control_mode")
    port.FixValue(ctx, [MODE_COLLABORATE])
    assert selector.GetOutputPort("ee_target_W").Eval(ctx)[0] == 2.0
    port.FixValue(ctx, [MODE_HOLD])
    assert selector.GetOutputPort("ee_target_W").Eval(ctx)[0] == 1.0
    np.testing.assert_array_equal(selector.GetOutputPort("ee_velocity_W").Eval(ctx), np.zeros(6))
