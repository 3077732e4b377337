"""The simulated station: the cell's physics behind the station port names of ``ports.py``.

Like RussTedrake/manipulation's ``MakeHardwareStation``: one function builds a Diagram whose
ports are the same whether the station is simulated or real, so the controller diagram is
wired by the same code in both cases.

Arm: each joint's actuator is a stiff PD servo (Drake's implicit PD in the discrete plant) with
gravity feed-forward from a model of arm + tool — the way the KRC's joint position control
behaves — on a desired state made from ``lwr.position`` by a discrete derivative, after an
optional command latency. Gripper: PD servos on the finger joints, coupled from the five motor
commands. F/T: the reaction force of the weld between the sensor's tool face and the palm.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
)
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    DiscreteTimeDelay,
    MatrixGain,
    PassThrough,
    StateInterpolatorWithDiscreteDerivative,
)
from pydrake.visualization import ApplyVisualizationConfig

from drake_fold import ports
from drake_fold.plant_models import (
    CellModels,
    add_cell_models,
    filter_robot_self_collisions,
    ft_weld_joint_name,
    tool_mass_properties,
)
from drake_fold.scenario import Scenario, check_scenario
from drake_fold.station.ft_reading import WeldWrenchSensor
from drake_fold.station.plant_setup import (
    gripper_command_matrix,
    gripper_state_matrix,
    set_pd_gains,
)
from drake_fold.station.rate_limiter import RateLimiter


@dataclasses.dataclass
class SimStationParts:
    """Handles inside the sim station builder (for the cell simulation to extend it)."""

    builder: DiagramBuilder
    plant: MultibodyPlant
    scene_graph: object
    models: CellModels


def _gravity_model(scenario: Scenario) -> MultibodyPlant:
    """Arm + lumped tool (sensor and gripper as one rigid body) for gravity feed-forward."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.tree import SpatialInertia

    plant = MultibodyPlant(0.0)
    ft = add_cell_models(plant, scenario, gripper=False, scene=False).ft_sensor
    m, p_SCom = tool_mass_properties(scenario)
    # Inertia of a 5 cm sphere at the tool's COM, shifted to the body origin (the tool face).
    M_Tcm = SpatialInertia.SolidSphereWithMass(m, 0.05)
    tool = plant.AddRigidBody("lumped_tool", ft, M_Tcm.Shift(-np.asarray(p_SCom)))
    plant.WeldFrames(plant.GetFrameByName("ft_sensor", ft), tool.body_frame(), RigidTransform())
    plant.Finalize()
    return plant


@functools.cache
def _viz_lcm() -> DrakeLcm:
    """The in-process LCM bus of the visualizers' LCM copy (one per process: the publishers
    keep a pointer to it, so it must outlive every Diagram that uses it)."""
    return DrakeLcm("memq://")


def build_sim_station(scenario: Scenario, meshcat: Meshcat | None = None) -> SimStationParts:
    """Add the plant, servos and sensors to a new builder and export the station ports.

    Returns the parts so a caller may add more (cloth, operator, cameras) before ``Build()``.
    """
    check_scenario(scenario)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    plant.set_name("plant")
    models = add_cell_models(plant, scenario)
    set_pd_gains(plant, scenario, models)
    plant.Finalize()
    filter_robot_self_collisions(plant, scene_graph, models)

    q0 = np.deg2rad(scenario.arm.initial_q_deg)
    plant.SetDefaultPositions(models.arm, q0)
    D = gripper_command_matrix(plant, models.gripper)
    g0 = np.asarray(scenario.gripper.initial_command, float)
    plant.SetDefaultPositions(models.gripper, D[: D.shape[0] // 2] @ g0)

    # ---- arm command path: lwr.position → [latency] → desired state, plus gravity ff.
    cmd_in = builder.AddNamedSystem("lwr.position_input", PassThrough(7))
    cmd = cmd_in.get_output_port()
    steps = int(round(scenario.arm.command_latency / scenario.plant_config.time_step))
    if steps > 0:
        # The delay line carries the command relative to the initial pose, so its zero
        # initial state means "hold q0" (not "go to q = 0") for the first latency's worth.
        rel = builder.AddNamedSystem("lwr.command_minus_q0", Adder(2, 7))
        minus_q0 = builder.AddNamedSystem("lwr.minus_q0", ConstantVectorSource(-q0))
        builder.Connect(cmd, rel.get_input_port(0))
        builder.Connect(minus_q0.get_output_port(), rel.get_input_port(1))
        delay = builder.AddNamedSystem(
            "lwr.command_latency", DiscreteTimeDelay(scenario.plant_config.time_step, steps, 7))
        builder.Connect(rel.get_output_port(), delay.get_input_port())
        back = builder.AddNamedSystem("lwr.command_plus_q0", Adder(2, 7))
        plus_q0 = builder.AddNamedSystem("lwr.plus_q0", ConstantVectorSource(q0))
        builder.Connect(delay.get_output_port(), back.get_input_port(0))
        builder.Connect(plus_q0.get_output_port(), back.get_input_port(1))
        cmd = back.get_output_port()
    # The desired velocity is the command's difference over the controller tick (the KRC's
    # interpolation period): differencing a staircase at the plant step would make the servo
    # chatter at 1/time_step.
    interp_period = max(scenario.plant_config.time_step, scenario.control_period)
    interp = builder.AddNamedSystem(
        "lwr.desired_state", StateInterpolatorWithDiscreteDerivative(
            7, interp_period, suppress_initial_transient=True))
    builder.Connect(cmd, interp.get_input_port())
    builder.Connect(interp.get_output_port(), plant.get_desired_state_input_port(models.arm))
    if scenario.arm.gravity_compensation:
        gplant = _gravity_model(scenario)
        # tau = -tau_g(q) of the arm + lumped tool, evaluated by Drake at every plant step.
        gcomp = InverseDynamics(gplant, InverseDynamics.InverseDynamicsMode.kGravityCompensation)
        gcomp._model = gplant  # InverseDynamics keeps only a C++ pointer to its plant
        builder.AddNamedSystem("lwr.gravity_compensation", gcomp)
        builder.Connect(plant.get_state_output_port(models.arm), gcomp.get_input_port(0))
        builder.Connect(gcomp.get_output_port(0), plant.get_actuation_input_port(models.arm))
    else:
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
        builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(models.arm))
    builder.ExportInput(cmd_in.get_input_port(), ports.LWR_POSITION)
    builder.ExportOutput(cmd, ports.LWR_POSITION_COMMANDED)
    # The simulated arm's status is never stale (the hardware station's port, ports.py).
    fresh = builder.AddNamedSystem("lwr.status_fresh", ConstantVectorSource(np.zeros(1)))
    builder.ExportOutput(fresh.get_output_port(), ports.LWR_STATUS_STALE)

    # ---- arm measurements.
    qsel = builder.AddNamedSystem("lwr.q_select", MatrixGain(np.hstack([np.eye(7), np.zeros((7, 7))])))
    vsel = builder.AddNamedSystem("lwr.v_select", MatrixGain(np.hstack([np.zeros((7, 7)), np.eye(7)])))
    builder.Connect(plant.get_state_output_port(models.arm), qsel.get_input_port())
    builder.Connect(plant.get_state_output_port(models.arm), vsel.get_input_port())
    builder.ExportOutput(qsel.get_output_port(), ports.LWR_POSITION_MEASURED)
    builder.ExportOutput(vsel.get_output_port(), ports.LWR_VELOCITY_ESTIMATED)

    # ---- gripper.
    gcmd = builder.AddNamedSystem("gripper.command_map", MatrixGain(D))
    builder.Connect(gcmd.get_output_port(), plant.get_desired_state_input_port(models.gripper))
    # The motors' slew is stepped at the controller tick (the rate the command changes at).
    slew = builder.AddNamedSystem("gripper.motor_speed", RateLimiter(
        5, scenario.gripper.motor_speed, interp_period, g0))
    builder.Connect(slew.get_output_port(), gcmd.get_input_port())
    builder.ExportInput(slew.get_input_port(), ports.GRIPPER_COMMAND)
    nq_g = plant.num_positions(models.gripper)
    S = gripper_state_matrix(plant, models.gripper)
    gstate = builder.AddNamedSystem(
        "gripper.state_map", MatrixGain(np.hstack([S, np.zeros((5, plant.num_velocities(models.gripper)))])))
    assert S.shape[1] == nq_g
    builder.Connect(plant.get_state_output_port(models.gripper), gstate.get_input_port())
    builder.ExportOutput(gstate.get_output_port(), ports.GRIPPER_STATE)

    # ---- F/T sensor (physical reading; the sensor noise model is applied by the cell sim).
    ft = builder.AddNamedSystem("ft.physical", WeldWrenchSensor(plant, ft_weld_joint_name(plant, models)))
    builder.Connect(plant.get_reaction_forces_output_port(), ft.get_input_port())
    builder.ExportOutput(ft.get_output_port(), ports.TRUTH_FT_WRENCH)

    if meshcat is not None:
        # Drake's visualizers as the Scenario's VisualizationConfig says; their LCM copy goes
        # to an in-process bus (no network traffic).
        ApplyVisualizationConfig(scenario.visualization, builder, plant=plant,
                                 scene_graph=scene_graph, meshcat=meshcat, lcm=_viz_lcm())
    return SimStationParts(builder=builder, plant=plant, scene_graph=scene_graph, models=models)


def make_sim_station(scenario: Scenario, meshcat: Meshcat | None = None, *,
                     meshcat_recording: bool = True) -> Diagram:
    """The simulated station Diagram with the port names of :mod:`drake_fold.ports`.

    ``meshcat_recording``: the cloth is drawn so that a Meshcat recording replays it (moving
    patches); False draws the live view's cheaper triangle mesh (see
    :mod:`drake_fold.sim.cloth.meshcat`).
    """
    parts = build_sim_station(scenario, meshcat)
    from drake_fold.station.sim_scene import add_cell_simulation

    add_cell_simulation(parts, scenario, meshcat, meshcat_recording=meshcat_recording)
    diagram = parts.builder.Build()
    diagram.set_name("sim_station")
    return diagram

