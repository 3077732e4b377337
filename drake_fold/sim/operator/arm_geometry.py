"""Render geometry of the simulated operator's right forearm and hand, posed from the body.

The operator (:mod:`drake_fold.sim.operator.system`) is a skeleton of 25 joint positions; the camera
needs something to draw. Two rigid shapes stand for the right arm below the elbow:

- the **forearm**: a capsule of radius ``forearm_radius`` whose axis runs from ``ElbowRight``
  to ``WristRight`` (cylinder length = the operator's forearm length, so the caps spill a
  radius past both joints, into the upper arm and the hand);
- the **hand**: an ellipsoid centred between ``WristRight`` and ``HandTipRight``, its long
  axis (x) along wrist → tip, its width axis (y) toward ``ThumbRight``'s side (level, made orthogonal to x),
  its thin axis (z) = x × y (the palm normal).

:func:`arm_poses` is pure numpy (tested on its own); :class:`OperatorArmPoses` is the thin
LeafSystem that turns the operator's ``body_W`` into the ``FramePoseVector`` SceneGraph asks
for, and :func:`add_operator_arm_geometry` registers the source, frames and geometry. The
geometry has the perception role (cameras) and, optionally, the illustration role (Meshcat);
never proximity, so nothing collides with it and the Kinect body model's occlusion test (its
own spheres over the robot and the cloth particles, :mod:`drake_fold.sim.kinect_core`) is
unaffected.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Capsule,
    Ellipsoid,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    IllustrationProperties,
    PerceptionProperties,
    RenderLabel,
    Rgba,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_fold.kinect_bodies import Body, JointType
from drake_fold.sim.operator.body import FOREARM

J = JointType
#: Diffuse colour of the operator's skin (RGBA): light and warm, unlike the brown table
#: (0.55, 0.42, 0.30), the orange arm links and the denim cloth.
SKIN_RGBA = (0.94, 0.62, 0.60, 1.0)
#: Render label of the operator's forearm and hand in label images (the cloth is 77; the
#: plant's geometries carry their body indices).
OPERATOR_ARM_RENDER_LABEL = 78
#: Name of the SceneGraph geometry source.
SOURCE_NAME = "drake_fold_operator_arm"


@dataclasses.dataclass(frozen=True)
class ArmShape:
    """Sizes of the rendered forearm and hand.

    Attributes:
        forearm_radius: capsule radius [m].
        forearm_length: capsule cylinder length (elbow to wrist) [m].
        hand_semi_axes: ellipsoid semi-axes (length, width, thickness) [m].
    """

    forearm_radius: float = 0.032
    forearm_length: float = FOREARM * 1.75
    hand_semi_axes: tuple[float, float, float] = (0.08, 0.045, 0.018)

    @staticmethod
    def for_height(height: float) -> ArmShape:
        """The default shape with the forearm length of a person ``height`` tall [m]."""
        return ArmShape(forearm_length=FOREARM * float(height))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.asarray(fallback, float)


def frame_from_axes(origin: np.ndarray, x_axis: np.ndarray,
                    y_hint: np.ndarray) -> RigidTransform:
    """The pose whose x axis is ``x_axis`` and whose y axis is ``y_hint`` made orthogonal
    to x (right-handed; any y ⟂ x when ``y_hint`` is parallel to x)."""
    x = _unit(np.asarray(x_axis, float), [1.0, 0.0, 0.0])
    y = np.asarray(y_hint, float) - (np.asarray(y_hint, float) @ x) * x
    if np.linalg.norm(y) < 1e-9:
        y = _cross(np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0]),
                   x)
    y = _unit(y, [0.0, 1.0, 0.0])
    R = np.column_stack([x, y, _cross(x, y)])
    return RigidTransform(RotationMatrix(R), np.asarray(origin, float))


def forearm_pose(elbow: np.ndarray, wrist: np.ndarray) -> RigidTransform:
    """X_WF of the forearm capsule: origin halfway from ``elbow`` to ``wrist`` [m], z along
    elbow → wrist (Drake's Capsule axis)."""
    elbow, wrist = np.asarray(elbow, float), np.asarray(wrist, float)
    z = _unit(wrist - elbow, [0.0, 0.0, -1.0])
    X = frame_from_axes(0.5 * (elbow + wrist), z, [0.0, 0.0, 1.0])
    # X's columns are (z, a, z × a); (a, z × a, z) is right-handed with the arm axis as z.
    R = X.rotation().matrix()
    return RigidTransform(RotationMatrix(np.column_stack([R[:, 1], R[:, 2], R[:, 0]])),
                          X.translation())


def hand_pose(wrist: np.ndarray, hand_tip: np.ndarray, thumb: np.ndarray) -> RigidTransform:
    """X_WH of the hand ellipsoid: origin halfway from ``wrist`` to ``hand_tip`` [m], x toward
    the tip, y toward the ``thumb``'s side (its horizontal offset, made orthogonal to x), z the
    palm normal. (The skeleton's thumb sits at pinch height, below the hand's centre; using it
    as is would roll the palm ≈ 34° and sink the hand's edge into the table.)"""
    wrist, tip = np.asarray(wrist, float), np.asarray(hand_tip, float)
    centre = 0.5 * (wrist + tip)
    x = tip - wrist
    side = np.asarray(thumb, float) - centre
    side[2] = 0.0  # the thumb side, level: the palm faces down, not rolled
    x_level = np.array([x[0], x[1], 0.0])
    if x_level @ x_level > 1e-12:
        side = side - (side @ x_level) / (x_level @ x_level) * x_level
    return frame_from_axes(centre, x, side)


def arm_poses(positions: np.ndarray) -> tuple[RigidTransform, RigidTransform]:
    """(X_WF forearm, X_WH hand) from the (25, 3) joint positions of a body in W [m]."""
    P = np.asarray(positions, float)
    return (forearm_pose(P[J.ElbowRight], P[J.WristRight]),
            hand_pose(P[J.WristRight], P[J.HandTipRight], P[J.ThumbRight]))


def poses_to_vector(poses: tuple[RigidTransform, ...]) -> np.ndarray:
    """Flatten poses to [p (3), R row-major (9)] per pose."""
    return np.concatenate([np.concatenate([X.translation(), X.rotation().matrix().ravel()])
                           for X in poses])


def vector_to_poses(v: np.ndarray) -> list[RigidTransform]:
    """Inverse of :func:`poses_to_vector`."""
    v = np.asarray(v, float).reshape(-1, 12)
    return [RigidTransform(RotationMatrix(row[3:].reshape(3, 3)), row[:3]) for row in v]


#: Default period at which the arm's pose is taken from the body [s] (the operator script's
#: own update period).
ARM_UPDATE_PERIOD = 0.01


class OperatorArmPoses(LeafSystem):
    """``geometry_pose`` (FramePoseVector of the forearm and hand frames) from ``body_W``
    (AbstractValue of :class:`drake_fold.kinect_bodies.Body`, joints in W).

    SceneGraph pulls its pose inputs at every geometry query (each plant step, 4 ms), and
    synthesising the body costs ≈ 0.25 ms; so the poses are taken from the body every
    ``update_period`` into discrete state (24 numbers, :func:`poses_to_vector`), and the
    output only reads that state (no direct feedthrough). The rendered arm is then up to one
    period old (≤ 5 mm at a hand speed of 0.5 m/s, 10 ms).

    Args:
        forearm_frame, hand_frame: the registered SceneGraph FrameIds.
        initial_body: the body at t = 0 (the default state's poses).
        update_period: sampling period [s].
    """

    def __init__(self, forearm_frame, hand_frame, initial_body: Body,
                 update_period: float = ARM_UPDATE_PERIOD):
        super().__init__()
        self._frames = (forearm_frame, hand_frame)
        self._body = self.DeclareAbstractInputPort("body_W", AbstractValue.Make(initial_body))
        self._state = self.DeclareDiscreteState(poses_to_vector(arm_poses(
            initial_body.positions)))
        self.DeclarePeriodicDiscreteUpdateEvent(update_period, 0.0, self._update)
        self.DeclareAbstractOutputPort(
            "geometry_pose", lambda: AbstractValue.Make(FramePoseVector()), self._calc,
            prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state) -> None:
        body = self._body.Eval(context)
        discrete_state.set_value(self._state, poses_to_vector(arm_poses(body.positions)))

    def _calc(self, context, output) -> None:
        poses = output.get_mutable_value()
        poses.clear()
        for fid, X in zip(self._frames,
                          vector_to_poses(context.get_discrete_state(self._state).value()),
                          strict=True):
            poses.set_value(fid, X)


def _properties(props, rgba):
    props.AddProperty("phong", "diffuse", Rgba(*rgba))
    return props


@dataclasses.dataclass
class ArmGeometry:
    """What :func:`add_operator_arm_geometry` registered and added."""

    source_id: object
    forearm_frame: object
    hand_frame: object
    poses: OperatorArmPoses


def add_operator_arm_geometry(builder, scene_graph, body_port, height: float,
                              illustration: bool = False,
                              rgba: tuple[float, float, float, float] = SKIN_RGBA,
                              update_period: float = ARM_UPDATE_PERIOD) -> ArmGeometry:
    """Register the operator's forearm and hand in SceneGraph and pose them from the body.

    Args:
        builder: DiagramBuilder; scene_graph: the diagram's SceneGraph.
        body_port: output port of the operator's body in W (``Operator.body_W``).
        height: the operator's body height [m] (sets the forearm length).
        illustration: also give the shapes the illustration role (Meshcat).
        rgba: skin colour.
        update_period: how often the shapes' poses are taken from the body [s].
    """
    shape = ArmShape.for_height(height)
    source_id = scene_graph.RegisterSource(SOURCE_NAME)
    frames = []
    for name, geometry in (
            ("operator_forearm", Capsule(shape.forearm_radius, shape.forearm_length)),
            ("operator_hand", Ellipsoid(*shape.hand_semi_axes))):
        fid = scene_graph.RegisterFrame(source_id, GeometryFrame(name))
        instance = GeometryInstance(RigidTransform(), geometry, name)
        perception = _properties(PerceptionProperties(), rgba)
        perception.AddProperty("label", "id", RenderLabel(OPERATOR_ARM_RENDER_LABEL))
        instance.set_perception_properties(perception)
        if illustration:
            instance.set_illustration_properties(_properties(IllustrationProperties(), rgba))
        scene_graph.RegisterGeometry(source_id, fid, instance)
        frames.append(fid)
    initial_body = body_port.Allocate().get_value()  # the Operator allocates its t = 0 body
    poses = builder.AddNamedSystem("operator.arm_geometry_poses",
                                   OperatorArmPoses(*frames, initial_body, update_period))
    builder.Connect(body_port, poses.get_input_port())
    builder.Connect(poses.get_output_port(), scene_graph.get_source_pose_port(source_id))
    return ArmGeometry(source_id, frames[0], frames[1], poses)
