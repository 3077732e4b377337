"""Per-fold travel and operator-speed figures of metrics.json (analysis.metrics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_fold.analysis.metrics import mean_speed_cm_s, travel_along_axis_cm


def test_travel_along_the_fold_axis_is_the_net_displacement_projected():
    t = np.linspace(0.0, 10.0, 101)
    # 25 cm along −y with a 5 cm lift and a 3 cm sideways bow that returns
    p = np.stack([0.03 * np.sin(np.pi * t / 10), -0.025 * t, 0.05 * np.sin(np.pi * t / 10)], 1)
    axis = np.tile([0.0, -1.0, 0.0], (t.size, 1))
    assert travel_along_axis_cm(p, axis) == pytest.approx(25.0)
    assert travel_along_axis_cm(p, [0.0, -2.0, 0.0]) == pytest.approx(25.0)  # any length
    assert math.isnan(travel_along_axis_cm(p[:1], axis[:1]))


def test_mean_speed_is_path_length_over_time():
    t = np.linspace(0.0, 4.0, 401)
    p = np.stack([0.1 * np.cos(t), 0.1 * np.sin(t), np.zeros_like(t)], 1)  # 0.1 m/s circle
    assert mean_speed_cm_s(p, t) == pytest.approx(10.0, rel=1e-4)
    assert math.isnan(mean_speed_cm_s(p[:1], t[:1]))


def _corner_logs(start, end):
    """One Collaborate sample: the operator's A, D, B, C and a plan from (start → end)."""
    a, d, b, c = [0.37, -0.25, 0.2], [0.67, -0.25, 0.2], [0.37, 0.25, 0.2], [0.67, 0.25, 0.2]
    operator = np.full((1, 20), np.nan)
    operator[0, 4:16] = np.concatenate([a, d, b, c])
    plan = np.full((1, 15), np.nan)
    plan[0, 6:9], plan[0, 9:12] = start, end
    return {"plan": plan, "operator": operator}, np.array([True])


@pytest.mark.parametrize("start, end, correct", [
    ([0.37, 0.25, 0.2], [0.67, 0.25, 0.2], True),  # exactly B → C
    ([0.32, 0.28, 0.2], [0.70, 0.22, 0.2], True),  # 5-6 cm off, still B → C
    ([0.37, -0.25, 0.2], [0.67, -0.25, 0.2], False),  # the person's own corner A → D
    ([0.37, 0.25, 0.2], [0.37, -0.25, 0.2], False),  # right corner, folded the other way
    ([np.nan, 0.25, 0.2], [0.67, 0.25, 0.2], False),  # no plan
])
def test_robot_corner_correct_names_the_operators_corners(start, end, correct):
    from drake_fold.report import robot_corner_correct

    logs, collab = _corner_logs(start, end)
    assert robot_corner_correct(logs, collab) is correct


def test_the_estimate_is_rebased_by_its_median_offset_not_one_spiky_sample():
    from drake_fold.report import estimate_rebased

    t = np.arange(0.0, 5.0, 0.02)
    true = np.stack([0.4 + 0.01 * t, np.zeros_like(t), 0.2 + 0.0 * t], 1)
    bias = np.array([0.03, -0.02, 0.04])  # HandRight joint vs the pinch point [m]
    est = true + bias
    est[:3] += [0.10, 0.0, 0.0]  # a 10 cm Kinect spike on the fold's first three samples
    est[100] = np.nan
    logs = {"t": t, "hand_est_W": est, "hand_true_W": true}
    out = estimate_rebased(logs, np.ones(t.size, bool))
    np.testing.assert_allclose(out[3:100], true[3:100], atol=1e-12)
    assert np.all(np.isnan(out[100]))
    np.testing.assert_allclose(out[0] - true[0], [0.10, 0.0, 0.0], atol=1e-12)
