"""Meshcat markers of the controller a person looks at: the fold plan, the predicted hand
(the operator's hand by hand state: :mod:`drake_fold.station.hand_marker`).

They draw in publish events and only change object poses and visibility, so a Meshcat
recording (the saved ``replay.html``) replays them.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem


class FoldPlanMarker(LeafSystem):
    """Spheres at the fold plan's start and end corners (robot blue, operator orange).

    Input ``plan`` (17): [fold axis 3, human corner 3, robot start 3, robot end 3, human end 3,
    edge length, valid] as made by :func:`drake_fold.simulation.fold_plan_vector`.
    """

    def __init__(self, meshcat: Meshcat, publish_period: float = 0.1, path: str = "/fold_plan"):
        super().__init__()
        self._meshcat, self._path = meshcat, path
        colours = {"robot_start": Rgba(0.1, 0.3, 0.9, 0.9), "robot_end": Rgba(0.1, 0.3, 0.9, 0.4),
                   "human_start": Rgba(1.0, 0.55, 0.0, 0.9), "human_end": Rgba(1.0, 0.55, 0.0, 0.4)}
        for name, rgba in colours.items():
            meshcat.SetObject(f"{path}/{name}", Sphere(0.015), rgba)
        meshcat.SetProperty(path, "visible", False)
        self._plan = self.DeclareVectorInputPort("plan", 17)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._publish)

    def _publish(self, context) -> EventStatus:
        v = np.asarray(self._plan.Eval(context))
        t = context.get_time()
        valid = bool(v[16] > 0.5) and np.all(np.isfinite(v[:16]))
        self._meshcat.SetProperty(self._path, "visible", valid, t)
        if valid:
            for name, sl in (("human_start", slice(3, 6)), ("robot_start", slice(6, 9)),
                             ("robot_end", slice(9, 12)), ("human_end", slice(12, 15))):
                self._meshcat.SetTransform(f"{self._path}/{name}", RigidTransform(v[sl]), t)
        return EventStatus.Succeeded()


def predicted_hand_points(p_W: np.ndarray, v_W: np.ndarray, horizon: float, latency: float,
                          max_extrapolation: float, count: int) -> np.ndarray:
    """Points [m] (count, 3) of the hand path the follower plans on, ``latency`` + (0, horizon] s
    ahead, extrapolated at constant velocity and capped at ``max_extrapolation`` [s] as the
    MPC does (:func:`drake_fold.control.mpc_core.predict_hand`)."""
    from drake_fold.control.mpc_core import predict_hand

    times = horizon * np.arange(1, count + 1) / count
    pos, _ = predict_hand(np.asarray(p_W, float), np.asarray(v_W, float), times, latency,
                          max_extrapolation)
    return pos


class PredictedHandMarker(LeafSystem):
    """Small spheres along the predicted hand path while the robot collaborates.

    Inputs: ``hand_W`` and ``hand_velocity_W`` (the tracker's estimate, [m], [m/s]) and ``phase``
    (the task phase code; the path shows during Collaborate only).

    Args:
        meshcat: where to draw.
        horizon: prediction horizon [s] (the MPC's ``horizon × step``).
        latency: the MPC's latency compensation [s].
        max_extrapolation: the MPC's extrapolation cap [s].
        count: number of spheres.
    """

    def __init__(self, meshcat: Meshcat, horizon: float, latency: float, max_extrapolation: float,
                 count: int = 6, publish_period: float = 1.0 / 15.0, path: str = "/predicted_hand"):
        super().__init__()
        from drake_fold.decision.phases import Phase

        self._meshcat, self._path, self._count = meshcat, path, count
        self._args = (horizon, latency, max_extrapolation, count)
        self._collaborate = int(Phase.Collaborate)
        for k in range(count):
            alpha = 0.85 - 0.6 * k / max(count - 1, 1)
            meshcat.SetObject(f"{path}/p{k}", Sphere(0.008), Rgba(1.0, 0.55, 0.0, alpha))
        meshcat.SetProperty(path, "visible", False)
        self._hand = self.DeclareVectorInputPort("hand_W", 3)
        self._velocity = self.DeclareVectorInputPort("hand_velocity_W", 3)
        self._phase = self.DeclareVectorInputPort("phase", 1)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._publish)

    def _publish(self, context) -> EventStatus:
        t = context.get_time()
        p = np.asarray(self._hand.Eval(context))
        v = np.asarray(self._velocity.Eval(context))
        show = (int(round(self._phase.Eval(context)[0])) == self._collaborate
                and np.all(np.isfinite(p)) and np.all(np.isfinite(v)))
        self._meshcat.SetProperty(self._path, "visible", bool(show), t)
        if show:
            for k, q in enumerate(predicted_hand_points(p, v, *self._args)):
                self._meshcat.SetTransform(f"{self._path}/p{k}", RigidTransform(q), t)
        return EventStatus.Succeeded()
