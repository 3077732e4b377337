"""A Meshcat marker of the simulated operator's hand, coloured by the Kinect's hand state.

It draws in publish events and only changes object poses and visibility, so a Meshcat recording
(the saved ``replay.html``) replays it.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_fold.kinect_bodies import HandState, JointType, empty_body_frame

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
