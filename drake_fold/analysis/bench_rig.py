"""A light synthetic cell that drives the real controller Diagram mid-fold, for timing it.

``drake-fold bench`` times one control period of the controller Diagram
(:func:`drake_fold.control.diagram.make_controller`, the very Diagram the simulation and the hardware
station run) while it follows an operator through the Collaborate phase. The cell is
kinematic and cheap, so the timing is the controller's alone:

* the arm follows ``lwr.position`` exactly, one tick late (``lwr.velocity_estimated`` is the
  finite difference);
* the operator's right hand carries the cloth corner from the held corner toward its end
  point and back (a 0.6-of-the-way sine, period ``HAND_PERIOD``), lifted 5 cm, hand closed;
  Kinect body frames arrive at 30 Hz in the camera frame C, timestamped at capture;
* the F/T sensor reads the tool's weight at the current pose plus a 1.5 N cloth pull toward the
  operator and ~0.05 N noise (after the filter's tare, which the warm-up covers);
* the task manager starts in Collaborate with the plan :func:`drake_fold.decision.fold_plan.
  plan_fold` makes for the scenario's cloth, the arm already at the robot's corner.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context

from drake_fold import ports
from drake_fold.cell_geometry import kinect_pose
from drake_fold.control.diagram import ControllerParts, make_controller
from drake_fold.control.diff_ik_core import DiffIkCore, grasp_kinematics
from drake_fold.control.grasp_core import down_quaternion_wxyz, pinch_command
from drake_fold.control.mpc_core import FollowerState
from drake_fold.control.signals import layout_corners_W
from drake_fold.decision.fold_plan import plan_fold
from drake_fold.decision.phases import ControlMode, Phase
from drake_fold.decision.task_state import TaskState
from drake_fold.estimation.wrench_filter import gravity_wrench_S, sensor_rotation
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame, Confidence, HandState, JointType
from drake_fold.plant_models import tool_mass_properties
from drake_fold.scenario import Scenario
from drake_fold.sim.operator.body import hand_joints

#: Period of the operator's back-and-forth carry [s].
HAND_PERIOD = 6.0
#: Kinect body-frame rate [Hz].
FRAME_RATE = 30.0
#: Index of the operator's corner (TL) in the layout order [BR, BL, TL, TR].
HUMAN_CORNER = 2
#: Cloth pull on the gripper toward the operator [N] and F/T noise [N].
CLOTH_PULL, FT_NOISE = 1.5, 0.05
#: Untimed start-up before the fold begins [s].
WARM_UP = 1.0


@dataclasses.dataclass
class BenchRig:
    """The controller Diagram with a Simulator on its own Context, driven by the synthetic cell."""

    scenario: Scenario
    parts: ControllerParts
    simulator: Simulator
    period: float
    q: np.ndarray
    v: np.ndarray
    plan: object
    rng: np.random.Generator
    X_CW: np.ndarray
    tool: tuple[float, np.ndarray]
    tick: int = 0
    frame_time: float = math.nan

    @property
    def context(self) -> Context:
        return self.simulator.get_mutable_context()


def hand_W(plan, t: float) -> np.ndarray:
    """The operator's hand [m] at time t: corner → 0.6 of the way to its end and back, lifted."""
    s = 0.3 * (1.0 - math.cos(2.0 * math.pi * t / HAND_PERIOD))
    p = plan.human_corner_W + s * (plan.human_end_W - plan.human_corner_W)
    return p + np.array([0.0, 0.0, 0.05 * math.sin(math.pi * min(1.0, s / 0.3))])


def body_frame(plan, t_capture: float, X_CW: np.ndarray, operator_W: np.ndarray) -> BodyFrame:
    """A Kinect frame of the operator (25 joints in C) pinching the corner at :func:`hand_W`."""
    hand = hand_W(plan, t_capture)
    toward = operator_W[:2] - hand[:2]
    toward = np.r_[toward / max(np.linalg.norm(toward), 1e-9), 0.0]
    p = np.tile(operator_W, (NUM_JOINTS, 1))
    p[:, 2] += np.linspace(-0.5, 0.6, NUM_JOINTS)  # a standing column of joints
    # The corner is pinched at ``hand``; the hand's joints sit around the pinch as the
    # simulated operator's do (the hand line points from the person to the corner).
    for joint, position in hand_joints(hand, -toward).items():
        p[joint] = position
    p[JointType.ElbowRight] = hand + 0.3 * toward + [0.0, 0.0, 0.15]
    p_C = p @ X_CW[:3, :3].T + X_CW[:3, 3]
    body = Body(1, p_C, np.full(NUM_JOINTS, 2), hand_right=int(HandState.Closed),
                hand_right_confidence=int(Confidence.High))
    return BodyFrame(float(t_capture), [body])


def _settle_ik(preset, q0: np.ndarray, target: np.ndarray, steps: int = 2500) -> np.ndarray:
    """Joints [rad] that put the grasp point on ``target`` (the IK run to rest offline)."""
    core = DiffIkCore(preset.diff_ik, preset.period)
    q, v = np.array(q0, float), np.zeros(7)
    for _ in range(steps):
        q, v, _ = core.step(q, v, target, np.zeros(6))
    return q


def make_bench_rig(scenario: Scenario, preset, seed: int = 0) -> BenchRig:
    """Build the controller Diagram, warm it up (:data:`WARM_UP`) and start the fold."""
    scenario = dataclasses.replace(scenario, control_period=preset.period)
    diagram, parts = make_controller(scenario, preset)
    corners = layout_corners_W(scenario).reshape(4, 3)
    H = corners[HUMAN_CORNER]
    plan = plan_fold(corners, HUMAN_CORNER, corners[(HUMAN_CORNER + 1) % 4] - H)
    e = plan.robot_start_W - plan.human_corner_W
    yaw = math.atan2(e[1], e[0]) - 0.5 * math.pi
    grasp = plan.robot_start_W + [0.0, 0.0, scenario.task.grasp.touch_height + 0.03]
    q = _settle_ik(preset, np.deg2rad(scenario.arm.initial_q_deg),
                   np.r_[grasp, down_quaternion_wxyz(yaw)])
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    _, p, _ = grasp_kinematics(q)
    collaborate = TaskState(phase=int(Phase.Collaborate), since=0.0, plan=plan, grabbed=HUMAN_CORNER,
                      corners_W=corners, target_W=tuple(float(x) for x in p),
                      quat_wxyz=tuple(float(x) for x in down_quaternion_wxyz(yaw)),
                      gripper=tuple(float(x) for x in pinch_command(scenario.task.grasp)),
                      mode=int(ControlMode.COLLABORATE), hand_anchor_W=tuple(hand_W(plan, 0.0)))
    set_task_state(parts, ctx, collaborate)
    parts.diff_ik.set_initial_q(parts.diff_ik.GetMyContextFromRoot(ctx), q)
    parts.safety.GetMyContextFromRoot(ctx).get_mutable_abstract_state(0).set_value(
        parts.safety.core.start(q))
    mass, com = tool_mass_properties(scenario)
    cell = BenchRig(scenario, parts, sim, preset.period, q, np.zeros(7), plan,
                     np.random.default_rng(seed), np.linalg.inv(kinect_pose(scenario).GetAsMatrix4()),
                     (float(mass), np.asarray(com, float)))
    fix_inputs(cell)
    sim.Initialize()
    # Warm-up: the tracker locks on and the F/T filter tares; then the fold starts afresh, so
    # the follower latches the plan with a tracked hand (as after a real grasp).
    for _ in range(int(round(WARM_UP / preset.period))):
        step(cell)
    set_task_state(parts, ctx, dataclasses.replace(collaborate, since=ctx.get_time()))
    parts.follower.GetMyContextFromRoot(ctx).get_mutable_abstract_state(0).set_value(
        FollowerState())
    return cell


def set_task_state(parts: ControllerParts, root: Context, state: TaskState) -> None:
    """Overwrite the task manager's state in the root Context."""
    parts.task.GetMyContextFromRoot(root).get_mutable_abstract_state(0).set_value(state)


def step(cell: BenchRig) -> None:
    """One control period and the cell's response."""
    advance(cell)
    follow(cell)
    return cell


def fix_inputs(cell: BenchRig) -> None:
    """Set the controller's inputs to the cell's measurements at the current tick."""
    t = cell.tick * cell.period
    sc, diagram, ctx = cell.scenario, cell.parts.diagram, cell.context
    operator_W = np.r_[1.35, plan_y(cell.plan), 1.0]
    t_frame = math.floor(t * FRAME_RATE + 1e-9) / FRAME_RATE
    if t_frame != cell.frame_time:  # a new frame at 30 Hz; in between the port keeps its value
        frame = body_frame(cell.plan, t_frame, cell.X_CW, operator_W)
        diagram.GetInputPort(ports.KINECT_BODY_FRAMES).FixValue(ctx, AbstractValue.Make(frame))
        cell.frame_time = t_frame
    R_WS = sensor_rotation(cell.q)
    _, p, _ = grasp_kinematics(cell.q)
    pull = hand_W(cell.plan, t) - p
    pull_W = CLOTH_PULL * pull / max(np.linalg.norm(pull), 1e-9) if t > 0.5 else np.zeros(3)
    wrench = gravity_wrench_S(R_WS, [cell.tool], 9.81)
    wrench[:3] += R_WS.T @ pull_W
    wrench += cell.rng.normal(0.0, FT_NOISE, 6)
    diagram.GetInputPort(ports.FT_WRENCH_MEASURED).FixValue(ctx, wrench)
    diagram.GetInputPort(ports.LWR_POSITION_MEASURED).FixValue(ctx, cell.q)
    diagram.GetInputPort(ports.LWR_VELOCITY_ESTIMATED).FixValue(ctx, cell.v)
    grip = np.asarray(pinch_command(sc.task.grasp), float)
    diagram.GetInputPort(ports.GRIPPER_STATE).FixValue(ctx, grip)
    diagram.GetInputPort(ports.GRIPPER_CONTACT).FixValue(ctx, np.ones(3))  # the corner is held


def plan_y(plan) -> float:
    """The operator stands opposite their corner, across the table from the robot (W y [m])."""
    return float(plan.human_corner_W[1])


def advance(cell: BenchRig) -> None:
    """The controller's work of one control period: every event due at this tick."""
    cell.simulator.AdvanceTo((cell.tick + 0.5) * cell.period)


def follow(cell: BenchRig) -> None:
    """The cell after a tick: the arm takes the command; the next tick's measurements."""
    q_cmd = np.array(cell.parts.diagram.GetOutputPort(ports.LWR_POSITION).Eval(cell.context))
    cell.v = (q_cmd - cell.q) / cell.period
    cell.q = q_cmd
    cell.tick += 1
    fix_inputs(cell)


def phase(cell: BenchRig) -> int:
    """The task manager's current phase code."""
    ctx = cell.parts.task.GetMyContextFromRoot(cell.context)
    return int(cell.parts.task.GetOutputPort("phase").Eval(ctx)[0])
