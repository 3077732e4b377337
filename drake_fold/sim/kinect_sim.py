"""The simulated Kinect v2 body stream as a Drake LeafSystem (thin shell over ``kinect_core``).

Ports:
    inputs:  ``body_W`` (AbstractValue of :class:`drake_fold.kinect_bodies.Body`, joint positions in W;
             unconnected = nobody in view), ``occluders_W`` (4M: sphere centres and radii
             ``[cx, cy, cz, r]`` of the robot links in W [m]), ``cloth_particles_W`` (3N [m]).
    output:  ``body_frames`` (AbstractValue of :class:`drake_fold.kinect_bodies.BodyFrame`, camera
             frame C): the newest frame whose capture time + ``latency`` ≤ now.

A periodic event at ``rate`` captures a frame (timestamp = capture time) into a queue held in
the abstract state together with each person's error-model memory. The random draws of frame
``k`` come from ``numpy.random.default_rng([seed, k])``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from drake_fold.config.sensors import KinectConfig
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame, HandState, empty_body_frame
from drake_fold.sim.kinect_core import (
    ErrorModel,
    PersonTrack,
    in_view,
    measure_person,
    release,
    segments_blocked,
    table_blocked,
)
from drake_fold.sim.operator.body import rest_pinch_point, synthesize_body

SECOND_PERSON_ID = 2


@dataclasses.dataclass(frozen=True)
class KinectSimState:
    """Abstract state: frame counter, per-person memory, and the latency queue."""

    def __deepcopy__(self, memo):  # immutable (replaced, never mutated): share
        return self


    frame: int = 0
    tracks: tuple = (PersonTrack(), PersonTrack())
    queue: tuple = ()


def error_model(config: KinectConfig) -> ErrorModel:
    """The core's error model from the configuration."""
    return ErrorModel(
        jitter_std=config.jitter_std, trunk_jitter_std=config.trunk_jitter_std,
        spike_rate=config.spike_rate, spike_magnitude=tuple(config.spike_magnitude),
        spike_frames=tuple(int(v) for v in config.spike_frames),
        inferred_jitter_std=config.inferred_jitter_std,
        not_tracked_after=int(config.not_tracked_after),
        hand_state_flip_rate=config.hand_state_flip_rate,
        fov_half_rad=tuple(np.radians(v) / 2.0 for v in config.field_of_view_deg),
        depth_range=tuple(config.depth_range), swap_rate=config.swap_rate,
        swap_frames=tuple(int(v) for v in config.swap_frames),
        spike_mean_frames=config.spike_mean_frames)


def second_person_body(config: KinectConfig, t: float) -> Body:
    """A bystander (world frame) who stands and sways slightly (0.2 Hz, 2 cm)."""
    feet = np.asarray(config.second_person_position, float)
    sway = 0.02 * np.array([np.sin(2 * np.pi * 0.2 * t), np.cos(2 * np.pi * 0.13 * t), 0.0])
    g = rest_pinch_point(feet, 1.70) + sway
    P = synthesize_body(g, np.array([-1.0, 0.0, 0.0]), feet + sway, 1.70)
    return Body(body_id=SECOND_PERSON_ID, positions=P, tracking=np.full(NUM_JOINTS, 2),
                hand_left=HandState.Open, hand_right=HandState.Open)


class SimulatedKinect(LeafSystem):
    """Kinect v2 body frames at ``config.rate`` with latency, jitter, spikes and occlusion.

    Args:
        config: the Kinect model.
        X_WC: pose of the camera frame C in W.
        seed: random seed.
        num_occluders: M, number of occluder spheres on ``occluders_W``.
        num_cloth_particles: N, number of particles on ``cloth_particles_W`` (may be 0).
        table_box: optional ``(x_min, x_max, y_min, y_max, z_top)`` of the table top in W [m];
            joints below it whose camera ray crosses it are occluded.
    """

    def __init__(self, config: KinectConfig, X_WC: RigidTransform, seed: int,
                 num_occluders: int = 0, num_cloth_particles: int = 0,
                 table_box: tuple[float, float, float, float, float] | None = None) -> None:
        super().__init__()
        self._table_box = None if table_box is None else tuple(float(v) for v in table_box)
        self._config = config
        self._model = error_model(config)
        self._X_CW = X_WC.inverse()
        self._p_WC = X_WC.translation().copy()
        self._seed = int(seed)
        self._body_port = self.DeclareAbstractInputPort(
            "body_W", AbstractValue.Make(Body(0, np.zeros((NUM_JOINTS, 3)),
                                              np.zeros(NUM_JOINTS))))
        self._occluder_port = self.DeclareVectorInputPort("occluders_W", 4 * int(num_occluders))
        self._cloth_port = self.DeclareVectorInputPort("cloth_particles_W",
                                                       3 * int(num_cloth_particles))
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(KinectSimState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / config.rate, 0.0, self._capture)
        self.DeclareAbstractOutputPort("body_frames", lambda: AbstractValue.Make(
            empty_body_frame()), self._calc_frames)

    def _vector(self, port, context, width: int) -> np.ndarray:
        if port.size() == 0 or not port.HasValue(context):
            return np.zeros((0, width))
        v = np.asarray(port.Eval(context), float).reshape(-1, width)
        return v[np.all(np.isfinite(v), axis=1)]

    def _occlusion(self, p_W: np.ndarray, context) -> np.ndarray:
        if not self._config.occlusion:
            return np.zeros(len(p_W), bool)
        spheres = self._vector(self._occluder_port, context, 4)
        blocked = segments_blocked(self._p_WC, p_W, spheres[:, :3], spheres[:, 3],
                                   self._config.occlusion_margin)
        if self._table_box is not None:
            blocked |= table_blocked(self._p_WC, p_W, self._table_box)
        cloth = self._vector(self._cloth_port, context, 3)
        if len(cloth) and self._config.cloth_occlusion_radius > 0:
            blocked |= segments_blocked(self._p_WC, p_W, cloth,
                                        np.full(len(cloth), self._config.cloth_occlusion_radius),
                                        self._config.occlusion_margin)
        return blocked

    def _capture(self, context, state) -> None:
        s: KinectSimState = context.get_abstract_state(self._state_index).get_value()
        t = context.get_time()
        rng = np.random.default_rng([self._seed, s.frame])
        people = []
        if self._body_port.HasValue(context):
            people.append((0, self._body_port.Eval(context)))
        if self._config.second_person:
            people.append((1, second_person_body(self._config, t)))
        tracks = list(s.tracks)
        bodies = []
        for slot, truth in people:
            p_W = np.asarray(truth.positions, float)
            if not np.all(np.isfinite(p_W)):
                continue  # a broken body input is not seen rather than crashing the loop
            p_C = self._X_CW.multiply(p_W.T).T
            visible = in_view(p_C, self._model.fov_half_rad, self._model.depth_range)
            if not visible.any():
                tracks[slot] = PersonTrack()
                continue
            body, tracks[slot] = measure_person(
                p_C, self._occlusion(p_W, context), visible, truth.hand_right, truth.hand_left,
                tracks[slot], self._model, rng, truth.body_id)
            bodies.append(body)
        frame = BodyFrame(timestamp=t, bodies=bodies)
        _, queue = release(s.queue, t)
        new = KinectSimState(frame=s.frame + 1, tracks=tuple(tracks),
                             queue=(*queue, (t + self._config.latency, frame)))
        state.get_mutable_abstract_state(self._state_index).set_value(new)

    def _calc_frames(self, context, output) -> None:
        s: KinectSimState = context.get_abstract_state(self._state_index).get_value()
        frame, _ = release(s.queue, context.get_time())
        output.set_value(frame.copy() if frame is not None else empty_body_frame())
