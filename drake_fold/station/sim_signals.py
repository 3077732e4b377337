"""Small systems that turn the plant's state into the signals the cell simulation needs."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_fold.kinematics import LWR4, ArmSpec

#: A finger counts as closed (for the cloth attachment) above this motor angle [rad].
GRIPPER_CLOSED_MOTOR_ANGLE = 1.2


def gripper_closed(motor_angles: np.ndarray, threshold: float = GRIPPER_CLOSED_MOTOR_ANGLE) -> bool:
    """True when the fixed finger and at least one rotating finger are flexed past threshold.

    Args:
        motor_angles: [f1, f2, f3, preshape1, preshape2] [rad].
        threshold: flex angle that pinches a cloth corner [rad].
    """
    f = np.asarray(motor_angles, float)
    return bool(f[2] > threshold and max(f[0], f[1]) > threshold)


class FramePositions(LeafSystem):
    """World positions of plant frames (``positions``, 3 per frame [m]).

    Input ``body_poses`` (the plant's body-poses port).
    """

    def __init__(self, plant: MultibodyPlant, frame_names: list[str]):
        super().__init__()
        self._frames = [plant.GetFrameByName(n) for n in frame_names]
        self._bodies = [int(f.body().index()) for f in self._frames]
        self._X_BF = [f.GetFixedPoseInBodyFrame() for f in self._frames]
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareVectorOutputPort("positions", BasicVector(3 * len(frame_names)), self._calc)

    def _calc(self, context, output) -> None:
        poses = self._poses.Eval(context)
        out = np.empty(3 * len(self._frames))
        for i, (b, X_BF) in enumerate(zip(self._bodies, self._X_BF, strict=True)):
            out[3 * i: 3 * i + 3] = (poses[b] @ X_BF).translation()
        output.SetFromVector(out)


class GripperClosedFlag(LeafSystem):
    """``closed`` (1: 1.0 when :func:`gripper_closed`) from ``gripper_state`` (5 motor angles)."""

    def __init__(self):
        super().__init__()
        self._state = self.DeclareVectorInputPort("gripper_state", 5)
        self.DeclareVectorOutputPort("closed", BasicVector(1), self._calc)

    def _calc(self, context, output) -> None:
        output.SetAtIndex(0, 1.0 if gripper_closed(self._state.Eval(context)) else 0.0)


def finger_contact(grasp_held: np.ndarray, grasp: int = 0) -> np.ndarray:
    """The tactile contact flags [f1, f2, f3] of the simulated Reflex One (1.0 = contact).

    The simulated fingers do not touch the cloth as bodies: they pinch it when the grasp
    ``grasp`` holds particles of it, and then every finger touches the cloth; an empty grasp
    (never closed on the cloth, opened, or the corner slipped out) touches nothing.

    Args:
        grasp_held: (K,) index of the nearest held particle per grasp (−1: none).
        grasp: index of the robot's grasp.
    """
    held = np.asarray(grasp_held, float).reshape(-1)
    holding = grasp < held.size and np.isfinite(held[grasp]) and held[grasp] >= 0
    return np.full(3, 1.0 if holding else 0.0)


class FingerContactSensor(LeafSystem):
    """``contact`` (3: [f1, f2, f3], 1.0 = contact; :func:`finger_contact`) from the cloth's
    ``grasp_held`` (K)."""

    def __init__(self, num_grasps: int):
        super().__init__()
        self._held = self.DeclareVectorInputPort("grasp_held", num_grasps)
        self.DeclareVectorOutputPort("contact", BasicVector(3), self._calc)

    def _calc(self, context, output) -> None:
        output.SetFromVector(finger_contact(self._held.Eval(context)))


def robot_occluders(arm: ArmSpec = LWR4) -> list[tuple[str, tuple[float, float, float], float]]:
    """Occluder spheres along the robot for the simulated Kinect: (frame, offset in the frame
    [m], radius [m]): the shoulder, upper arm, forearm and wrist of ``arm`` (its links 1, 3, 5
    and 7), the palm and the fingertips."""
    return [
        (arm.link(1), (0.0, 0.0, 0.2), 0.08),
        (arm.link(3), (0.0, 0.0, 0.1), 0.08),
        (arm.link(3), (0.0, 0.0, 0.3), 0.08),
        (arm.link(5), (0.0, 0.0, 0.1), 0.08),
        (arm.link(5), (0.0, 0.0, 0.3), 0.08),
        (arm.link(7), (0.0, 0.0, 0.05), 0.07),
        ("reflex_palm", (0.0, 0.0, 0.05), 0.07),
        ("gripper_grasp_point", (0.0, 0.0, -0.03), 0.05),
    ]


class OccluderSpheres(LeafSystem):
    """Spheres (x, y, z, r per sphere, world [m]) covering the robot, for camera occlusion.

    Args:
        plant: the cell's plant (finalised).
        spheres: (frame, offset [m], radius [m]) each; default :func:`robot_occluders` of
            ``arm``.
        arm: the arm (default the LWR IV+).
    """

    def __init__(self, plant: MultibodyPlant,
                 spheres: list[tuple[str, tuple[float, float, float], float]] | None = None,
                 arm: ArmSpec = LWR4):
        super().__init__()
        self._spheres = spheres or robot_occluders(arm)
        self._frames = [plant.GetFrameByName(n) for n, _, _ in self._spheres]
        self._bodies = [int(f.body().index()) for f in self._frames]
        self._p_B = [f.GetFixedPoseInBodyFrame() @ np.asarray(o, float)
                     for f, (_, o, _) in zip(self._frames, self._spheres, strict=True)]
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareVectorOutputPort("spheres", BasicVector(4 * len(self._spheres)), self._calc)

    @property
    def num_spheres(self) -> int:
        return len(self._spheres)

    def _calc(self, context, output) -> None:
        poses = self._poses.Eval(context)
        out = np.empty(4 * len(self._spheres))
        for i, (b, p_B, (_, _, r)) in enumerate(zip(self._bodies, self._p_B, self._spheres,
                                                    strict=True)):
            out[4 * i: 4 * i + 3] = poses[b] @ p_B
            out[4 * i + 3] = r
        output.SetFromVector(out)
