"""Meshcat markers: the predicted hand path follows the MPC's extrapolation."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.geometry import Meshcat

from drake_fold.decision.phases import Phase
from drake_fold.viz import PredictedHandMarker, predicted_hand_points


def test_predicted_points_extrapolate_then_stop_at_the_cap():
    pts = predicted_hand_points(np.array([0.5, 0.0, 0.3]), np.array([0.1, -0.2, 0.0]),
                                horizon=0.5, latency=0.1, max_extrapolation=0.4, count=5)
    lead = np.minimum(0.1 + 0.5 * np.arange(1, 6) / 5, 0.4)
    np.testing.assert_allclose(pts, np.array([0.5, 0.0, 0.3]) + lead[:, None] * [0.1, -0.2, 0.0])
    assert np.allclose(pts[-1], pts[-2])  # both beyond the 0.4 s cap


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat()


def test_marker_shows_the_path_only_while_collaborating(meshcat):
    from pydrake.systems.analysis import Simulator

    marker = PredictedHandMarker(meshcat, horizon=0.5, latency=0.1, max_extrapolation=0.4, count=4)
    ctx = marker.CreateDefaultContext()
    marker.GetInputPort("hand_W").FixValue(ctx, [0.5, 0.1, 0.3])
    marker.GetInputPort("hand_velocity_W").FixValue(ctx, [0.2, 0.0, 0.0])
    sim = Simulator(marker, ctx)
    packed = {}
    for phase in (Phase.Collaborate, Phase.Grasp):
        marker.GetInputPort("phase").FixValue(ctx, [float(phase)])
        sim.AdvanceTo(ctx.get_time() + 0.1)
        packed[phase] = meshcat._GetPackedProperty("/predicted_hand", "visible")
    assert packed[Phase.Collaborate] and packed[Phase.Grasp]
    assert packed[Phase.Collaborate] != packed[Phase.Grasp]  # shown, then hidden
    assert b"\xc3" in packed[Phase.Collaborate] and b"\xc2" in packed[Phase.Grasp]  # msgpack true/false
    assert meshcat._GetPackedTransform("/predicted_hand/p0")
