"""The cell's models in a MultibodyPlant: the robot by the Scenario's directives, the table and
the Kinect body from its ``cell:`` keys (model assembly below the station: the sim station,
the controller's tool and gravity models and the analysis build their plants with it).
Names used across the project are constants here.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drake_fold.cell_geometry import kinect_pose, table_pose
from drake_fold.kinematics import LWR4, ArmSpec
from drake_fold.model_directives import add_model, make_parser
from drake_fold.model_gen import K_DIST, K_PROX, table_sdf
from drake_fold.scenario import Scenario

FT_MODEL = "ati_gamma"
GRIPPER_MODEL = "reflex"
GRIPPER_BODY = "reflex_palm"
GRASP_FRAME = "gripper_grasp_point"

#: Gripper joints driven by each motor [f1, f2, f3, preshape1, preshape2] and the coupling
#: (joint angle = ratio · motor angle).
GRIPPER_COUPLING: dict[str, tuple[int, float]] = {
    "reflex_proximal_joint_1": (0, K_PROX),
    "reflex_distal_joint_1": (0, K_DIST),
    "reflex_proximal_joint_2": (1, K_PROX),
    "reflex_distal_joint_2": (1, K_DIST),
    "reflex_proximal_joint_3": (2, K_PROX),
    "reflex_distal_joint_3": (2, K_DIST),
    "reflex_preshape_1": (3, 1.0),
    "reflex_preshape_2": (4, 1.0),
}


@dataclasses.dataclass
class CellModels:
    """Handles to what :func:`add_cell_models` put in the plant."""

    arm: ModelInstanceIndex
    ft_sensor: ModelInstanceIndex
    gripper: ModelInstanceIndex | None
    table: ModelInstanceIndex | None
    kinect: ModelInstanceIndex | None
    #: which arm it is (its model and joint names, kinematics and limits)
    arm_spec: ArmSpec = LWR4

    def arm_joints(self, plant: MultibodyPlant) -> list:
        """The arm's 7 joints, base to flange."""
        return [plant.GetJointByName(n, self.arm) for n in self.arm_spec.joint_names]


def add_cell_models(plant: MultibodyPlant, scenario: Scenario | None, *, gripper: bool = True,
                    scene: bool = True) -> CellModels:
    """Add the robot by the Scenario's ``directives`` (the arm welded to the world, the F/T
    sensor to its flange, the gripper to the sensor; the shipped ones without a scenario) and
    the table and the Kinect from ``cell``.

    Args:
        plant: an un-finalised plant.
        scenario: the directives and the cell geometry (None: the shipped robot, no scene).
        gripper: add the gripper (else only up to the sensor).
        scene: add the table and the Kinect body.
    """
    from drake_fold.model_directives import (
        apply_directives,
        default_directives,
        without_gripper,
    )

    parser = make_parser(plant)
    directives = default_directives() if scenario is None else list(scenario.directives)
    if not gripper:
        directives = without_gripper(directives)
    apply_directives(plant, parser, directives)
    spec = LWR4 if scenario is None else scenario.arm.spec
    arm = plant.GetModelInstanceByName(spec.model)
    ft = plant.GetModelInstanceByName(FT_MODEL)
    grip = plant.GetModelInstanceByName(GRIPPER_MODEL) if gripper else None
    table = kinect = None
    if scene:
        c = scenario.cell
        table = parser.AddModelsFromString(
            table_sdf(c.table_size[0], c.table_size[1], c.table_thickness), "sdf")[0]
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table_top", table),
                         table_pose(scenario))
        kinect = add_model(parser, "cell/kinect.sdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("kinect_body", kinect),
                         kinect_pose(scenario))
    return CellModels(arm=arm, ft_sensor=ft, gripper=grip, table=table, kinect=kinect,
                      arm_spec=spec)


def ft_weld_joint_name(plant: MultibodyPlant, models: CellModels) -> str:
    """Name of the weld from the F/T sensor's ``ft_sensor`` frame to what it carries (its
    reaction is the sensor's reading)."""
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        parent = joint.frame_on_parent()
        if (joint.type_name() == "weld" and parent.name() == "ft_sensor"
                and parent.model_instance() == models.ft_sensor):
            return joint.name()
    raise KeyError("no weld on the F/T sensor's ft_sensor frame (is a gripper welded to it?)")


def filter_robot_self_collisions(plant: MultibodyPlant, scene_graph, models: CellModels) -> None:
    """Exclude contact among the arm, sensor and gripper (kinematically adjacent parts)."""
    bodies = []
    for inst in (models.arm, models.ft_sensor, models.gripper):
        if inst is not None:
            bodies += [plant.get_body(b) for b in plant.GetBodyIndices(inst)]
    ids = []
    for b in bodies:
        ids += list(plant.GetCollisionGeometriesForBody(b))
    if not ids:
        return
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids)))


def _directives_key(scenario: Scenario | None) -> tuple[str, str]:
    """The robot's directives as YAML text and the arm's name (a hashable cache key;
    ('', 'lwr4') = the shipped robot)."""
    if scenario is None:
        return "", LWR4.name
    from pydrake.common.yaml import yaml_dump_typed
    from pydrake.multibody.parsing import ModelDirectives

    return (yaml_dump_typed(ModelDirectives(directives=list(scenario.directives))),
            scenario.arm.model)


@functools.cache
def _arm_and_tool(key: tuple[str, str] = ("", "lwr4")) -> tuple[MultibodyPlant, CellModels]:
    """The robot alone (no scene) by ``key`` = (directives YAML, '' = the shipped ones; the
    arm's name), finalised: built once per process and key (callers use their own contexts)."""
    from pydrake.common.yaml import yaml_load_typed
    from pydrake.multibody.parsing import ModelDirectives

    directives_yaml, arm_model = key
    plant = MultibodyPlant(0.0)
    scenario = None
    if directives_yaml:
        scenario = Scenario()
        scenario.arm.model = arm_model
        scenario.directives = list(yaml_load_typed(schema=ModelDirectives,
                                                   data=directives_yaml).directives)
    models = add_cell_models(plant, scenario, gripper=True, scene=False)
    plant.Finalize()
    return plant, models


def approximate_arm_inertia_diagonal(scenario: Scenario) -> np.ndarray:
    """Diagonal of the arm+tool mass matrix at the initial pose [kg·m²] (for damping gains)."""
    plant, models = _arm_and_tool(_directives_key(scenario))
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, models.arm, np.deg2rad(scenario.arm.initial_q_deg))
    M = plant.CalcMassMatrix(ctx)
    idx = [j.velocity_start() for j in models.arm_joints(plant)]
    # Reflected motor inertia keeps the distal joints from being unrealistically light.
    return np.diag(M)[idx] + 0.05


def tool_mass_properties(scenario: Scenario) -> tuple[float, np.ndarray]:
    """Mass [kg] and COM [m] (in the ``ft_sensor`` frame) of everything beyond the sensor,
    with the fingers open (the gripper of the scenario's directives)."""
    plant, models = _arm_and_tool(_directives_key(scenario))
    ctx = plant.CreateDefaultContext()
    m = plant.CalcTotalMass(ctx, [models.gripper])
    p_WCom = plant.CalcCenterOfMassPositionInWorld(ctx, [models.gripper])
    X_WS = plant.GetFrameByName("ft_sensor", models.ft_sensor).CalcPoseInWorld(ctx)
    return float(m), X_WS.inverse() @ p_WCom

