"""Kinect v2 body-frame types shared by the simulated Kinect, the drivers and the estimators.

Values follow the Kinect for Windows SDK 2.0 (see hardware-protocols.md §4). Positions are in
metres in the camera frame ``C`` (SDK camera space: X to the sensor's left, Y up, Z out).
"""

from __future__ import annotations

import dataclasses
from enum import IntEnum

import numpy as np

NUM_JOINTS = 25
MAX_BODIES = 6


class JointType(IntEnum):
    """Kinect v2 joint indices."""

    SpineBase = 0
    SpineMid = 1
    Neck = 2
    Head = 3
    ShoulderLeft = 4
    ElbowLeft = 5
    WristLeft = 6
    HandLeft = 7
    ShoulderRight = 8
    ElbowRight = 9
    WristRight = 10
    HandRight = 11
    HipLeft = 12
    KneeLeft = 13
    AnkleLeft = 14
    FootLeft = 15
    HipRight = 16
    KneeRight = 17
    AnkleRight = 18
    FootRight = 19
    SpineShoulder = 20
    HandTipLeft = 21
    ThumbLeft = 22
    HandTipRight = 23
    ThumbRight = 24


class TrackingState(IntEnum):
    """Per-joint tracking state."""

    NotTracked = 0
    Inferred = 1
    Tracked = 2


class HandState(IntEnum):
    """Hand state reported by the SDK."""

    Unknown = 0
    NotTracked = 1
    Open = 2
    Closed = 3
    Lasso = 4


class Confidence(IntEnum):
    """Hand-state confidence reported by the SDK."""

    Low = 0
    High = 1


@dataclasses.dataclass
class Body:
    """One tracked person.

    Attributes:
        body_id: tracking id (stable while the person stays in view).
        positions: (25, 3) joint positions [m], camera frame C.
        tracking: (25,) TrackingState values.
        hand_left, hand_right: HandState values.
        hand_left_confidence, hand_right_confidence: Confidence values.
    """

    body_id: int
    positions: np.ndarray
    tracking: np.ndarray
    hand_left: int = HandState.Unknown
    hand_right: int = HandState.Unknown
    hand_left_confidence: int = Confidence.Low
    hand_right_confidence: int = Confidence.Low

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=float).reshape(NUM_JOINTS, 3)
        self.tracking = np.asarray(self.tracking, dtype=int).reshape(NUM_JOINTS)

    def joint(self, joint: JointType) -> np.ndarray:
        """Position [m] of one joint in the camera frame."""
        return self.positions[int(joint)]


@dataclasses.dataclass
class BodyFrame:
    """One Kinect body frame: a timestamp and up to six bodies.

    Attributes:
        timestamp: time the frame was captured [s] (sim time, or the sensor's clock).
        bodies: the tracked bodies (possibly empty).
    """

    timestamp: float
    bodies: list[Body] = dataclasses.field(default_factory=list)

    def copy(self) -> BodyFrame:
        return BodyFrame(
            self.timestamp,
            [
                dataclasses.replace(b, positions=b.positions.copy(), tracking=b.tracking.copy())
                for b in self.bodies
            ],
        )


def empty_body_frame() -> BodyFrame:
    """A frame with no bodies at time 0 (the model value of abstract ports)."""
    return BodyFrame(timestamp=0.0, bodies=[])
