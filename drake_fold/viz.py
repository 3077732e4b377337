"""Meshcat markers a person looks at: the operator's hand by hand state, the fold plan.

Both draw in publish events and only change object poses and visibility, so a Meshcat
recording (the saved ``replay.html``) replays them.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_fold.body import HandState, JointType, empty_body_frame

#: Marker colours by Kinect hand state.
HAND_COLOURS = {"open": Rgba(0.1, 0.8, 0.2, 1.0), "closed": Rgba(0.9, 0.1, 0.1, 1.0),
                "unknown": Rgba(0.55, 0.55, 0.55, 1.0)}


def hand_state_name(state: int) -> str:
    """'open', 'closed' or 'unknown' for a Kinect HandState value."""
    if state == HandState.Open:
        return "open"
    if state == HandState.Closed:
        return "closed"
    return "unknown"


class HandStateMarker(LeafSystem):
    """A sphere at the operator's hand coloured by the Kinect's hand state.

    Inputs: ``hand_W`` (3 [m]) and ``body_frames`` (the Kinect stream; its first body's right
    hand state sets the colour).
    """

    def __init__(self, meshcat: Meshcat, publish_period: float = 1.0 / 30.0,
                 path: str = "/operator_hand", radius: float = 0.03):
        super().__init__()
        self._meshcat, self._path = meshcat, path
        for name, rgba in HAND_COLOURS.items():
            meshcat.SetObject(f"{path}/{name}", Sphere(radius), rgba)
            meshcat.SetProperty(f"{path}/{name}", "visible", name == "unknown")
        self._hand = self.DeclareVectorInputPort("hand_W", 3)
        self._frames = self.DeclareAbstractInputPort("body_frames",
                                                     AbstractValue.Make(empty_body_frame()))
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _publish(self, context) -> EventStatus:
        p = np.asarray(self._hand.Eval(context))
        frame = self._frames.Eval(context)
        state = frame.bodies[0].hand_right if frame.bodies else HandState.Unknown
        if frame.bodies and frame.bodies[0].tracking[int(JointType.HandRight)] == 0:
            state = HandState.Unknown
        shown = hand_state_name(int(state))
        t = context.get_time()
        for name in HAND_COLOURS:
            self._meshcat.SetProperty(f"{self._path}/{name}", "visible", name == shown, t)
        if np.all(np.isfinite(p)):
            self._meshcat.SetTransform(self._path, RigidTransform(p), t)
        return EventStatus.Succeeded()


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
