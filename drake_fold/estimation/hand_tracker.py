"""``HandTracker``: the Drake LeafSystem around :class:`HandTrackerCore`.

Input ports:
    ``body_frames``: AbstractValue of :class:`drake_fold.kinect_bodies.BodyFrame` (camera frame C).
    ``hand_state_classified`` (2, optional): ``[HandState value, confidence ∈ [0, 1]]`` from the
    image classifier; unconnected → the Kinect's own hand state is fused alone.

Output ports (world frame W unless the name says C; SI units):
    ``hand_position_W`` (3) [m], ``hand_velocity_W`` (3) [m/s],
    ``hand_covariance_W`` (9, row-major 3×3) [m²], ``hand_tip_W`` (3), ``wrist_W`` (3),
    ``hand_line_W`` (3, wrist → hand) [m], ``hand_line_angles_C`` (3, paper eqs 4–6, angles to
    the sensor axes) [rad], ``hand_prediction_W`` (3, at frame time + latency + τ) [m],
    ``tracking_lost`` (1: 0/1), ``hand_state`` (1: HandState value 2 open, 3 closed, 0 unknown),
    ``hand_position_C`` (3) [m] filtered, camera frame.

Before the first measurement the vectors are zero, the covariance is 1 m²·I and
``tracking_lost`` is 1. The filter state lives in the Context (abstract state) and is advanced
by a periodic unrestricted-update event; each new frame (by timestamp) is processed once.

The abstract state is a :class:`~drake_fold.numerics.fast_copy.Snapshot` of the core: Drake
copies the state around every unrestricted update (also on the polls that find no new frame,
half of them at 60 Hz for 30 Hz frames); a snapshot's copy is itself, and the update copies
the core once, only when it processes a frame (copy on write).

A frame's work is split over two polls so that no control period carries all of it: the poll
that finds the frame filters HandRight (what the follower steers by) and the hand state; the
next poll (10 ms later at 100 Hz, always before the next 30 Hz frame) filters the wrist, hand
tip and thumb (:meth:`HandTrackerCore.process` with ``defer=True``). Until then those three
outputs, and the hand line, are one frame (33 ms) old.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, ValueProducer

from drake_fold.config.estimation import HandStateFusionConfig, TrackerConfig
from drake_fold.config.validation import validate
from drake_fold.estimation.hand_geometry import hand_line_angles
from drake_fold.estimation.hand_tracker_core import HandEstimate, HandTrackerCore
from drake_fold.kinect_bodies import BodyFrame, HandState, empty_body_frame
from drake_fold.numerics import vec
from drake_fold.numerics.fast_copy import Snapshot

UNKNOWN_COVARIANCE = 1.0  # [m²] reported per axis before the first measurement


def _finite_or_zero(v: np.ndarray) -> np.ndarray:
    """``v`` (as a new float array) with its non-finite entries set to zero."""
    v = np.asarray(v, dtype=float)
    if vec.all_finite(v):
        return v.copy()
    return np.where(np.isfinite(v), v, 0.0)


class HandTracker(LeafSystem):
    """Kalman tracking of the operator's right hand from Kinect body frames.

    Args:
        config: tracker configuration (``tracker_preset("tuned")`` by default).
        X_WC: pose of the Kinect camera frame C in the world W.
        period: update period [s] (≤ the frame interval, e.g. 1/60 for 30 Hz frames).
        fusion_config: hand-state fusion configuration (defaults when None).
        offset: time of the first poll [s] (then every ``period``).
    """

    def __init__(self, config: TrackerConfig | None = None, X_WC: RigidTransform | None = None,
                 period: float = 1.0 / 60.0,
                 fusion_config: HandStateFusionConfig | None = None,
                 offset: float = 0.0) -> None:
        super().__init__()
        if not period > 0.0:
            raise ValueError(f"period must be > 0, got {period}")
        self._config = config or TrackerConfig()
        validate(self._config)
        self._X_WC = X_WC if X_WC is not None else RigidTransform()
        self._R_WC = self._X_WC.rotation().matrix()
        point_C = self._X_WC.inverse().multiply(np.asarray(self._config.operator_point_W, float))
        core = HandTrackerCore(self._config, fusion_config, operator_point_C=point_C)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(Snapshot(core)))
        self._frames = self.DeclareAbstractInputPort(
            "body_frames", AbstractValue.Make(empty_body_frame()))
        self._classified = self.DeclareVectorInputPort("hand_state_classified", 2)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, float(offset), self._update)
        # One estimate per state, shared by every output (the controller reads five of them,
        # and the estimate is most of an output's cost). Only ``tracking_lost`` and
        # ``hand_state`` also depend on the time (the stream-stopped timeout): the others are
        # recomputed per processed frame, not per tick.
        self._estimate = self.DeclareCacheEntry(
            "estimate", ValueProducer(allocate=lambda: AbstractValue.Make(object()),
                                      calc=self._calc_estimate),
            {self.abstract_state_ticket(self._state_index)})
        self._estimate_now = self.DeclareCacheEntry(
            "estimate_now", ValueProducer(allocate=lambda: AbstractValue.Make(object()),
                                          calc=self._calc_estimate_now),
            {self._estimate.ticket(), self.time_ticket()})
        timed = ("tracking_lost", "hand_state")
        self._ports = {}
        for name, size, fn in (
            ("hand_position_W", 3, lambda e: self._point_W(e.position)),
            ("hand_velocity_W", 3, lambda e: self._vector_W(e.velocity)),
            ("hand_covariance_W", 9, self._covariance_W),
            ("hand_tip_W", 3, lambda e: self._point_W(e.hand_tip)),
            ("wrist_W", 3, lambda e: self._point_W(e.wrist)),
            ("hand_line_W", 3, lambda e: self._vector_W(e.hand_line)),
            ("hand_line_angles_C", 3, lambda e: _finite_or_zero(hand_line_angles(e.hand_line))),
            ("hand_prediction_W", 3, lambda e: self._point_W(e.prediction)),
            ("tracking_lost", 1, lambda e: np.array([1.0 if e.tracking_lost else 0.0])),
            ("hand_state", 1, lambda e: np.array([float(e.hand_state)])),
            ("hand_position_C", 3, lambda e: _finite_or_zero(e.position)),
            ("hand_time", 1, lambda e: np.array([float(e.time)])),
        ):
            source = self._estimate_now if name in timed else self._estimate
            self._ports[name] = self.DeclareVectorOutputPort(
                name, size, self._make_calc(fn, source), prerequisites_of_calc={source.ticket()})

    # -- port accessors ---------------------------------------------------------------------
    def get_body_frames_input_port(self):
        return self._frames

    def get_hand_state_classified_input_port(self):
        return self._classified

    def get_output(self, name: str):
        """Output port by name (see the module docstring)."""
        return self._ports[name]

    # -- internals ----------------------------------------------------------------------------
    def _point_W(self, p_C: np.ndarray) -> np.ndarray:
        if not vec.all_finite(p_C):
            return np.zeros(3)
        return self._X_WC.multiply(np.asarray(p_C, float))

    def _vector_W(self, v_C: np.ndarray) -> np.ndarray:
        return _finite_or_zero(self._R_WC @ _finite_or_zero(v_C))

    def _covariance_W(self, e: HandEstimate) -> np.ndarray:
        if not vec.all_finite(e.covariance):
            return (UNKNOWN_COVARIANCE * np.eye(3)).ravel()
        return (self._R_WC @ e.covariance @ self._R_WC.T).ravel()

    def tracker_core(self, context) -> HandTrackerCore:
        """The current :class:`HandTrackerCore` in this system's context (read only)."""
        return context.get_abstract_state(self._state_index).get_value().value

    def _calc_estimate(self, context, value) -> None:
        value.set_value(self.tracker_core(context).estimate())

    def _calc_estimate_now(self, context, value) -> None:
        e = self._estimate.Eval(context)
        # No new frame for tracking_lost_after (the stream stopped): lost, whatever the frame
        # time of the last estimate says.
        if not e.tracking_lost and context.get_time() - e.time > \
                self._config.tracking_lost_after:
            e = dataclasses.replace(e, tracking_lost=True, hand_state=int(HandState.Unknown))
        value.set_value(e)

    def _make_calc(self, fn, source):
        def calc(context, output: BasicVector) -> None:
            output.SetFromVector(fn(source.Eval(context)))
        return calc

    def _update(self, context, state) -> EventStatus:
        frame = self._frames.Eval(context) if self._frames.HasValue(context) else None
        current = self.tracker_core(context)
        if not isinstance(frame, BodyFrame) or not frame.timestamp > current.time:
            if current.deferred is None:
                return EventStatus.DidNothing()
            # The poll after a frame: the joints it left (see the module docstring).
            core = self.tracker_core(context).copy()
            core.process_deferred()
            state.get_mutable_abstract_state(self._state_index).set_value(Snapshot(core))
            return EventStatus.Succeeded()
        classified = None
        if self._classified.HasValue(context):
            c = self._classified.Eval(context)
            if vec.all_finite(c):
                classified = (int(round(c[0])), float(c[1]))
        core = self.tracker_core(context).copy()
        core.process(frame, classified, defer=True)
        state.get_mutable_abstract_state(self._state_index).set_value(Snapshot(core))
        return EventStatus.Succeeded()
