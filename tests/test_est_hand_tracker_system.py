"""HandTracker LeafSystem: ports, world-frame outputs, state in the Context."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_fold.config.estimation import TrackerConfig
from drake_fold.estimation.hand_tracker import HandTracker
from drake_fold.kinect_bodies import Body, BodyFrame, HandState, JointType


class FrameSource(LeafSystem):
    """Emits a 30 Hz body frame with the hand moving along camera x at 0.2 m/s."""

    def __init__(self, rate=30.0):
        super().__init__()
        self._rate = rate
        self.DeclareAbstractOutputPort("frames", lambda: AbstractValue.Make(BodyFrame(0.0)),
                                       self._calc)

    def _calc(self, context, output):
        t = np.floor(context.get_time() * self._rate) / self._rate
        pos = np.tile([0.2 * t, 0.1, 1.4], (25, 1))
        pos[int(JointType.WristRight)] = [0.2 * t, 0.1 + 0.08, 1.4]
        output.set_value(BodyFrame(float(t), [Body(3, pos, np.full(25, 2),
                                                    hand_right=HandState.Open,
                                                    hand_right_confidence=1)]))


def _tracker_sim():
    """A HandTracker fed by FrameSource: (simulator, tracker, config, X_WC)."""
    X_WC = RigidTransform(RollPitchYaw(np.deg2rad([180.0, 0.0, 90.0])), [0.635, 0.0, 1.5])
    builder = DiagramBuilder()
    src = builder.AddSystem(FrameSource())
    cfg = TrackerConfig(operator_point_W=[0.635, 0.0, 0.1], operator_max_distance=2.0)
    tracker = builder.AddSystem(HandTracker(cfg, X_WC, period=1.0 / 60.0))
    builder.Connect(src.get_output_port(), tracker.get_body_frames_input_port())
    return Simulator(builder.Build()), tracker, cfg, X_WC


def test_world_outputs_and_context_state():
    sim, tracker, cfg, X_WC = _tracker_sim()
    ctx = tracker.GetMyContextFromRoot(sim.get_context())
    assert tracker.get_output("tracking_lost").Eval(ctx)[0] == 1.0
    np.testing.assert_allclose(tracker.get_output("hand_covariance_W").Eval(ctx),
                               np.eye(3).ravel())
    sim.AdvanceTo(2.0)
    p_C = tracker.get_output("hand_position_C").Eval(ctx)
    p_W = tracker.get_output("hand_position_W").Eval(ctx)
    np.testing.assert_allclose(p_W, X_WC.multiply(p_C), atol=1e-12)
    assert p_C[0] == pytest.approx(0.2 * 2.0, abs=0.02)
    v_W = tracker.get_output("hand_velocity_W").Eval(ctx)
    np.testing.assert_allclose(v_W, X_WC.rotation().matrix() @ [0.2, 0, 0], atol=0.03)
    line = tracker.get_output("hand_line_W").Eval(ctx)
    np.testing.assert_allclose(line, X_WC.rotation().matrix() @ [0, -0.08, 0], atol=0.01)
    assert tracker.get_output("tracking_lost").Eval(ctx)[0] == 0.0
    assert tracker.get_output("hand_state").Eval(ctx)[0] == HandState.Open
    cov = tracker.get_output("hand_covariance_W").Eval(ctx).reshape(3, 3)
    np.testing.assert_allclose(cov, cov.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    pred = tracker.get_output("hand_prediction_W").Eval(ctx)
    lead = cfg.sensor_latency + cfg.prediction_horizon
    np.testing.assert_allclose(pred, p_W + lead * v_W, atol=1e-9)
    # State is in the Context: a fresh context starts over.
    fresh = tracker.CreateDefaultContext()
    assert tracker.get_output("tracking_lost").Eval(fresh)[0] == 1.0


def test_a_cloned_context_keeps_its_tracker_state_while_the_original_runs_on():
    """The snapshot state is shared between copies of a Context but never changed in place."""
    sim, tracker, _, _ = _tracker_sim()
    sim.AdvanceTo(1.0)
    saved = sim.get_context().Clone()
    saved_ctx = tracker.GetMyContextFromRoot(saved)
    p_saved = tracker.get_output("hand_position_C").Eval(saved_ctx).copy()
    t_saved = tracker.tracker_core(saved_ctx).time
    sim.AdvanceTo(2.0)
    ctx = tracker.GetMyContextFromRoot(sim.get_context())
    assert tracker.tracker_core(ctx).time > t_saved + 0.9
    assert tracker.tracker_core(saved_ctx).time == t_saved
    np.testing.assert_array_equal(tracker.get_output("hand_position_C").Eval(saved_ctx), p_saved)
    # Advancing the copy from its own state gives the original's result.
    replay = Simulator(sim.get_system(), saved)
    replay.AdvanceTo(2.0)
    np.testing.assert_allclose(tracker.get_output("hand_position_C").Eval(saved_ctx),
                               tracker.get_output("hand_position_C").Eval(ctx), atol=1e-12)


def test_bad_period_is_rejected():
    with pytest.raises(ValueError, match="period"):
        HandTracker(TrackerConfig(), RigidTransform(), period=0.0)


def test_the_plain_cv_baseline_runs_in_a_tracker_system_and_nan_dof_is_refused():
    """cv_baseline (student_dof = +inf: a Gaussian update) is a valid closed-loop tracker; a
    NaN or −inf degrees of freedom is still a configuration error naming the key."""
    import dataclasses
    import math

    from drake_fold.config.estimation import tracker_preset
    from drake_fold.config.validation import ConfigError

    HandTracker(tracker_preset("cv_baseline"), RigidTransform(), 0.01)
    for bad in (math.nan, -math.inf):
        with pytest.raises(ConfigError, match="student_dof"):
            HandTracker(dataclasses.replace(tracker_preset("tuned"), student_dof=bad),
                        RigidTransform(), 0.01)
