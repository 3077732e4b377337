"""The physical F/T reading: the reaction force of the weld between sensor and gripper."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem


def wrench_from_reaction(F_CJc_Jc: SpatialForce) -> np.ndarray:
    """ATI-convention wrench from a weld's reaction.

    Args:
        F_CJc_Jc: spatial force the parent (sensor) applies on the child (tool) at the joint's
            child frame Jc, expressed in Jc — Drake's reaction-force convention.

    Returns:
        ``[fx, fy, fz, tx, ty, tz]`` [N, N·m]: the wrench the tool exerts on the sensor, about
        Jc's origin, expressed in Jc (so a hanging tool reads its weight).
    """
    return -np.concatenate([F_CJc_Jc.translational(), F_CJc_Jc.rotational()])


class WeldWrenchSensor(LeafSystem):
    """Reads one weld joint's reaction force from the plant as a 6-vector wrench.

    Input ``reaction_forces`` (abstract, the plant's reaction-forces port); output ``wrench``
    (6: [fx, fy, fz, tx, ty, tz] in the weld's child frame [N, N·m]).
    """

    def __init__(self, plant: MultibodyPlant, joint_name: str):
        super().__init__()
        self._joint_index = int(plant.GetJointByName(joint_name).index())
        self._reaction = self.DeclareAbstractInputPort(
            "reaction_forces", plant.get_reaction_forces_output_port().Allocate())
        self.DeclareVectorOutputPort("wrench", BasicVector(6), self._calc)

    def _calc(self, context, output) -> None:
        forces = self._reaction.Eval(context)
        output.SetFromVector(wrench_from_reaction(forces[self._joint_index]))
