"""The full simulated cell driven by the pre-computed robot of :mod:`drake_fold.station.scripted_robot`.

:func:`build_scripted_station` builds the sim station (plant, cloth, operator, Kinect, F/T and,
with ``camera.enabled``, the RGB-D camera), plans both folds offline, solves the IK of the
robot's grasp point path and feeds the joint trajectory to ``lwr.position`` and the gripper
schedule to ``gripper.command`` — no controller. Loggers record what the tests and the
benchmark look at.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_fold import ports
from drake_fold.cell_geometry import kinect_pose
from drake_fold.scenario import Scenario
from drake_fold.sim.cloth.fabric import fabric_from_scenario
from drake_fold.sim.operator.system import script_params
from drake_fold.station.scripted_robot import ScriptedFolds, joint_path, plan_scripted_folds
from drake_fold.station.sim_scene import sub_seed

#: Sample period of the robot's grasp-point path for the IK [s].
IK_PERIOD = 0.01


@dataclasses.dataclass
class ScriptedCell:
    """A built scripted cell: the diagram, the station inside it, the plan and the loggers."""

    diagram: Diagram
    station: Diagram
    folds: ScriptedFolds
    times: np.ndarray
    q_path: np.ndarray
    loggers: dict

    def log(self, root_context, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(times (M,), data (M, n)) of logger ``name``."""
        lg = self.loggers[name].FindLog(root_context)
        return lg.sample_times(), lg.data().T


def plan_for_scenario(scenario: Scenario) -> ScriptedFolds:
    """Plan both folds for a Scenario, with the operator seeded as the station seeds it."""
    params = script_params(scenario.operator, sub_seed(scenario.seed, "operator"),
                           scenario.cell.table_top_height)
    fabric = fabric_from_scenario(scenario)
    return plan_scripted_folds(
        params, fabric.x0, fabric.corner_indices, kinect_pose(scenario),
        scenario.cell.table_top_height, scenario.fabric.thickness,
        np.deg2rad(scenario.arm.initial_q_deg), scenario.gripper.motor_speed)


def build_scripted_station(scenario: Scenario, log_period: float = 0.05,
                        particle_log_period: float = 0.1,
                        extend: Callable | None = None) -> ScriptedCell:
    """Build the station with the pre-computed robot and loggers.

    ``extend(builder, station)``, if given, is called before ``Build()`` (extra consumers).

    Loggers: ``particles`` (3N), ``corners`` (12), ``grasp_held`` (2), ``attachment_forces``
    (6), ``operator`` (truth), ``summary`` (fabric truth summary), ``wrench`` (F/T, 6),
    ``ee`` (grasp point, 3), ``q`` (7). Particles every ``particle_log_period``, the rest every
    ``log_period`` [s].
    """
    from drake_fold.station.sim_station import make_sim_station

    folds = plan_for_scenario(scenario)
    q0 = np.deg2rad(scenario.arm.initial_q_deg)
    times, points = folds.robot.sample(IK_PERIOD)
    q_path = joint_path(times, points, folds.yaw, q0)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_sim_station(scenario))
    arm = builder.AddNamedSystem("robot.joint_path", TrajectorySource(
        PiecewisePolynomial.FirstOrderHold(times, q_path.T)))
    builder.Connect(arm.get_output_port(), station.GetInputPort(ports.LWR_POSITION))
    switch_t = [t for t, _ in folds.robot.gripper] + [max(times[-1], folds.end_time) + 1.0]
    cmds = np.array([c for _, c in folds.robot.gripper] + [folds.robot.gripper[-1][1]]).T
    grip = builder.AddNamedSystem("robot.gripper_schedule", TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(switch_t, cmds)))
    builder.Connect(grip.get_output_port(), station.GetInputPort(ports.GRIPPER_COMMAND))
    sources = {"particles": (ports.TRUTH_CLOTH_PARTICLES, particle_log_period),
               "corners": (ports.TRUTH_CLOTH_CORNERS, log_period),
               "grasp_held": (ports.TRUTH_GRASP_HELD, log_period),
               "attachment_forces": (ports.TRUTH_ATTACHMENT_FORCES, log_period),
               "operator": (ports.TRUTH_OPERATOR, log_period),
               "summary": (ports.TRUTH_FABRIC_SUMMARY, log_period),
               "wrench": (ports.FT_WRENCH_MEASURED, log_period),
               "ee": (ports.TRUTH_EE_W, log_period),
               "q": (ports.LWR_POSITION_MEASURED, log_period)}
    loggers = {name: LogVectorOutput(station.GetOutputPort(port), builder, period)
               for name, (port, period) in sources.items()}
    if extend is not None:
        extend(builder, station)
    diagram = builder.Build()
    diagram.set_name("scripted_cell")
    return ScriptedCell(diagram, station, folds, times, q_path, loggers)
