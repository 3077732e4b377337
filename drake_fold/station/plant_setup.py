"""The sim station's servos: the simulated KRC's and the gripper's joint PD gains and the
gripper's motor ↔ joint maps (the plant itself: :mod:`drake_fold.plant_models`)."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, PdControllerGains

from drake_fold.plant_models import (
    GRIPPER_COUPLING,
    CellModels,
    approximate_arm_inertia_diagonal,
)
from drake_fold.scenario import Scenario


def set_pd_gains(plant: MultibodyPlant, scenario: Scenario, models: CellModels) -> None:
    """Joint PD gains of the simulated KRC and gripper servos (before Finalize)."""
    arm_kp = np.asarray(scenario.arm.position_gain, float)
    # Damping from the diagonal of the arm's inertia at its initial pose: kd = 2ζ√(kp·M_ii).
    m_diag = approximate_arm_inertia_diagonal(scenario)
    arm_kd = 2.0 * scenario.arm.damping_ratio * np.sqrt(arm_kp * m_diag)
    for i, joint in enumerate(models.arm_joints(plant)):
        act = _actuator_for_joint(plant, joint)
        act.set_controller_gains(PdControllerGains(p=float(arm_kp[i]), d=float(arm_kd[i])))
    if models.gripper is not None:
        for name in GRIPPER_COUPLING:
            act = _actuator_for_joint(plant, plant.GetJointByName(name, models.gripper))
            act.set_controller_gains(PdControllerGains(p=scenario.gripper.position_gain,
                                                       d=scenario.gripper.damping))


def _actuator_for_joint(plant: MultibodyPlant, joint):
    for idx in plant.GetJointActuatorIndices():
        act = plant.get_joint_actuator(idx)
        if act.joint().index() == joint.index():
            return act
    raise KeyError(f"no actuator on joint {joint.name()}")


def gripper_command_matrix(plant: MultibodyPlant, gripper: ModelInstanceIndex) -> np.ndarray:
    """Matrix (2n × 5) from motor commands to the gripper's desired state [qd; vd=0]."""
    acts = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(gripper)]
    acts.sort(key=lambda a: int(a.index()))
    n = len(acts)
    D = np.zeros((2 * n, 5))
    for row, act in enumerate(acts):
        motor, ratio = GRIPPER_COUPLING[act.joint().name()]
        D[row, motor] = ratio
    return D


def gripper_state_matrix(plant: MultibodyPlant, gripper: ModelInstanceIndex) -> np.ndarray:
    """Matrix (5 × nq_gripper) from the gripper's positions to measured motor angles."""
    nq = plant.num_positions(gripper)
    S = np.zeros((5, nq))
    first = {}
    for name, (motor, ratio) in GRIPPER_COUPLING.items():
        if name.startswith("reflex_distal"):
            continue  # the motor angle is read from the proximal joint
        j = plant.GetJointByName(name, gripper)
        start = j.position_start() - _instance_position_offset(plant, gripper)
        first[motor] = (start, ratio)
    for motor, (start, ratio) in first.items():
        S[motor, start] = 1.0 / ratio
    return S


def _instance_position_offset(plant: MultibodyPlant, instance: ModelInstanceIndex) -> int:
    starts = [plant.get_joint(j).position_start() for j in plant.GetJointIndices(instance)
              if plant.get_joint(j).num_positions() > 0]
    return min(starts)
