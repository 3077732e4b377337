"""The controller Diagram: estimation → decision → follower → differential IK → safety.

:func:`add_controller` adds every controller system to a builder that already holds a station
(sim or hardware: the same port names) and wires them to it. The same function serves the
simulated cell, the hardware station and the benchmarks.

Signal flow (ARCHITECTURE.md): ``kinect.body_frames`` → :class:`HandTracker`;
``ft.wrench_measured`` → :class:`WrenchFilter`; both with the cloth corners →
:class:`TaskManager` (phases, fold plan, grasp targets, gripper command); the preset's follower
(:class:`CollaborativeMpc`, :class:`OriginalFollower` or :class:`AdmittanceFollower`) follows the
hand in the Collaborate phase; :class:`TargetSelector` picks the task's or the follower's target;
:class:`DifferentialIK` turns it into joint positions; :class:`SafetySupervisor` — the only
place limits are enforced — sends ``lwr.position``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import ConstantVectorSource

from drake_fold import ports
from drake_fold.cell_geometry import kinect_pose
from drake_fold.config.estimation import tracker_preset, wrench_preset
from drake_fold.config.validation import ConfigError
from drake_fold.control.diff_ik import DifferentialIK
from drake_fold.control.mpc import AdmittanceFollower, CollaborativeMpc
from drake_fold.control.original import OriginalFollower, command_period
from drake_fold.control.presets import ControllerPreset
from drake_fold.control.safety import SafetySupervisor
from drake_fold.control.signals import (
    EePose,
    FrameTimestamp,
    SampleClock,
    TargetSelector,
    layout_corners_W,
)
from drake_fold.decision.task_manager import TaskManager
from drake_fold.estimation.hand_tracker import HandTracker
from drake_fold.estimation.wrench_filter import WrenchFilter
from drake_fold.scenario import Scenario

#: Polling period of the hand tracker [s] (frames arrive at 30 Hz) and its offset [s]. With
#: the 4 ms control period and the task manager's 10 ms tick at offset 0, polls at 6 + 10k ms
#: never fall in the same control period as a task tick (control periods 2, 4 mod 5 against
#: 0, 3 mod 5), so the costliest events — processing a frame, the task step — never stack.
TRACKER_PERIOD = 0.01
TRACKER_OFFSET = 0.006
#: Tick of the task manager [s]: phases, grasp steps and timeouts (the follower, IK and
#: safety run at the preset's period).
TASK_PERIOD = 0.01


@dataclasses.dataclass
class ControllerParts:
    """Handles to the controller's systems (for logging and tests)."""

    tracker: HandTracker
    wrench: WrenchFilter
    task: TaskManager
    follower: System
    selector: TargetSelector
    diff_ik: DifferentialIK
    safety: SafetySupervisor
    ee: EePose
    diagram: Diagram | None = None
    corners: System | None = None  # ClothCornerDetector with task.corners_from = camera


def make_follower(preset: ControllerPreset, table_top_height: float) -> System:
    """The follower system the preset names (``mpc``, ``original`` or ``admittance``)."""
    if preset.follower == "mpc":
        return CollaborativeMpc(preset, preset.period, table_top_height=table_top_height)
    if preset.follower == "original":
        return OriginalFollower(preset, table_top_height=table_top_height)  # its own 1.125 Hz
    return AdmittanceFollower(preset, preset.period, table_top_height=table_top_height)


#: Station outputs the controller reads, and station inputs it drives.
CONTROLLER_INPUTS = (ports.KINECT_BODY_FRAMES, ports.FT_WRENCH_MEASURED, ports.LWR_POSITION_MEASURED,
                     ports.LWR_VELOCITY_ESTIMATED, ports.GRIPPER_STATE, ports.GRIPPER_CONTACT,
                     ports.LWR_STATUS_STALE)
CONTROLLER_OUTPUTS = (ports.LWR_POSITION, ports.GRIPPER_COMMAND)
#: Optional station outputs: read (after :data:`CONTROLLER_INPUTS`) only with
#: ``task.corners_from: camera``; the hardware station has no images today.
CAMERA_INPUTS = (ports.KINECT_COLOR_IMAGE, ports.KINECT_DEPTH_IMAGE)


#: Internal signals exported by the controller Diagram for logging and plots (name → system
#: handle in :class:`ControllerParts`, port).
DIAGNOSTIC_OUTPUTS = {
    ports.DIAG_HAND_POSITION_W: ("tracker", "hand_position_W"),
    ports.DIAG_HAND_VELOCITY_W: ("tracker", "hand_velocity_W"),
    ports.DIAG_HAND_TRACKING_LOST: ("tracker", "tracking_lost"),
    ports.DIAG_HAND_STATE: ("tracker", "hand_state"),
    ports.DIAG_FORCE_W: ("wrench", "force_W"),
    ports.DIAG_PHASE: ("task", "phase"),
    ports.DIAG_FOLD_INDEX: ("task", "fold_index"),
    ports.DIAG_CONTROL_MODE: ("task", "control_mode"),
    ports.DIAG_FOLD_PLAN: ("task", "fold_plan"),
    ports.DIAG_EE_TARGET_W: ("selector", "ee_target_W"),
    ports.DIAG_SAFETY_STATUS: ("safety", "safety_status"),
    ports.DIAG_MPC_STATUS: ("follower", "mpc_status"),
}


class _StationPorts:
    """The station's port names as seen from inside the controller Diagram.

    Each station output the controller reads becomes one exported input of the Diagram that
    fans out directly to every consumer (no relay system: an abstract relay would copy each
    Kinect frame, and every relay adds a cache entry to invalidate on each tick).
    """

    def __init__(self, builder: DiagramBuilder):
        self._builder = builder
        self._consumers: dict[str, list] = {name: [] for name in CONTROLLER_INPUTS}

    def connect_output(self, name: str, input_port) -> None:
        """Feed the station output ``name`` to ``input_port`` (a controller system's input)."""
        consumers = self._consumers.setdefault(name, []) if name in CAMERA_INPUTS else \
            self._consumers[name]
        consumers.append(input_port)

    def connect_input(self, name: str, port) -> None:
        self._builder.ExportOutput(port, name)

    def export_inputs(self) -> None:
        """Declare the Diagram's inputs, in :data:`CONTROLLER_INPUTS` order."""
        for name, consumers in self._consumers.items():
            if not consumers:
                raise RuntimeError(f"controller input {name!r} has no consumer")
            self._builder.ExportInput(consumers[0], name)
            for port in consumers[1:]:
                self._builder.ConnectInput(name, port)


def make_controller(scenario: Scenario, preset: ControllerPreset) -> tuple[Diagram, ControllerParts]:
    """The controller as one Diagram whose ports carry the station's port names.

    Inputs: :data:`CONTROLLER_INPUTS` (the station outputs it reads), in that order; outputs:
    :data:`CONTROLLER_OUTPUTS` (the station inputs it drives). The same Diagram runs against
    the simulated and the hardware station.
    """
    builder = DiagramBuilder()
    station = _StationPorts(builder)
    parts = _wire(builder, station, scenario, preset)
    station.export_inputs()
    for name, (attr, port) in DIAGNOSTIC_OUTPUTS.items():
        system = getattr(parts, attr)
        src = system.get_output(port) if attr == "tracker" else system.GetOutputPort(port)
        builder.ExportOutput(src, name)
    if parts.corners is not None:
        for port in ("cloth_corners_W", "corners_valid", "corners_time"):
            builder.ExportOutput(parts.corners.GetOutputPort(port), f"diag.{port}")
    diagram = builder.Build()
    diagram.set_name("controller")
    parts.diagram = diagram
    return diagram, parts


def add_controller(builder: DiagramBuilder, station: System, scenario: Scenario,
                   preset: ControllerPreset) -> ControllerParts:
    """Add the controller Diagram to ``builder`` and connect it to ``station`` by port name.

    Args:
        builder: the builder holding ``station``.
        station: a sim or hardware station (ports of :mod:`drake_fold.ports`).
        scenario: cell geometry (Kinect pose, table height, initial arm pose, task config).
        preset: the controller variant.

    Returns:
        Handles to the controller's systems; ``parts.diagram`` is the controller Diagram.
    """
    diagram, parts = make_controller(scenario, preset)
    builder.AddNamedSystem("controller", diagram)
    for name in CONTROLLER_INPUTS:
        builder.Connect(station.GetOutputPort(name), diagram.GetInputPort(name))
    for name in CAMERA_INPUTS:
        if diagram.HasInputPort(name):
            builder.Connect(station.GetOutputPort(name), diagram.GetInputPort(name))
    for name in CONTROLLER_OUTPUTS:
        builder.Connect(diagram.GetOutputPort(name), station.GetInputPort(name))
    return parts


def _wire(builder: DiagramBuilder, station: _StationPorts, scenario: Scenario,
          preset: ControllerPreset) -> ControllerParts:
    """Add and connect every controller system (``station`` gives the station's outputs)."""
    period = preset.period
    X_WC = kinect_pose(scenario)
    q0 = np.deg2rad(scenario.arm.initial_q_deg)
    arm = scenario.arm.spec
    add = builder.AddNamedSystem

    # Kinect frames come at 30 Hz: the tracker polls at 100 Hz, offset from the task manager's
    # ticks (TRACKER_OFFSET); a poll without a new frame does nothing.
    slow = period > TRACKER_PERIOD
    tracker_config = tracker_preset(preset.tracker)
    if preset.follower == "original" and preset.original.kf_per_tick:
        # The seed's loop filtered the newest frame once per (blocking) robot command.
        tracker_config.frame_interval = command_period(preset)
    tracker = add("hand_tracker", HandTracker(
        tracker_config, X_WC, period if slow else TRACKER_PERIOD,
        offset=0.0 if slow else TRACKER_OFFSET))
    no_classifier = add("hand_classifier_absent", ConstantVectorSource(np.zeros(2)))
    builder.Connect(no_classifier.get_output_port(), tracker.get_hand_state_classified_input_port())
    station.connect_output(ports.KINECT_BODY_FRAMES, tracker.get_body_frames_input_port())

    wconf = wrench_preset("original" if preset.tracker == "original" else "tuned")
    from drake_fold.plant_models import tool_mass_properties

    wconf.tool_mass, com = tool_mass_properties(scenario)
    wconf.tool_com_S = [float(v) for v in com]
    wrench = add("wrench_filter", WrenchFilter(wconf, period, arm))
    station.connect_output(ports.FT_WRENCH_MEASURED, wrench.GetInputPort("wrench_measured"))
    station.connect_output(ports.LWR_POSITION_MEASURED, wrench.GetInputPort("lwr_position"))
    zero1 = add("constant_zero", ConstantVectorSource(np.zeros(1)))
    builder.Connect(zero1.get_output_port(), wrench.GetInputPort("held_mass"))
    builder.Connect(zero1.get_output_port(), wrench.GetInputPort("tare_request"))

    ee = add("ee_pose", EePose(arm))
    station.connect_output(ports.LWR_POSITION_MEASURED, ee.get_input_port())

    corners, detector = _add_corner_source(builder, station, scenario, X_WC)
    from drake_fold.control.signals import ee_pose_from_q

    p0, yaw0 = ee_pose_from_q(q0, arm)
    reach = None
    if preset.reach.check:
        from drake_fold.control.reach import ReachModel

        reach = ReachModel(scenario, preset.reach)
    task = add("task_manager", TaskManager(max(period, TASK_PERIOD), X_WC, scenario.task,
                                           initial_ee_position_W=p0, initial_ee_yaw=yaw0,
                                           reach=reach))
    tin = task.GetInputPort
    builder.Connect(corners, tin("cloth_corners_W"))
    builder.Connect(tracker.get_output("hand_tip_W"), tin("hand_tip_W"))
    builder.Connect(tracker.get_output("hand_line_W"), tin("hand_line_W"))
    builder.Connect(tracker.get_output("hand_state"), tin("hand_state"))
    builder.Connect(tracker.get_output("tracking_lost"), tin("tracking_lost"))
    builder.Connect(ee.GetOutputPort("ee_position_W"), tin("ee_position_W"))
    builder.Connect(ee.GetOutputPort("ee_yaw_W"), tin("ee_yaw_W"))
    builder.Connect(wrench.GetOutputPort("force_W"), tin("force_W"))
    builder.Connect(wrench.GetOutputPort("contact_force_step"), tin("contact_force_step"))
    station.connect_output(ports.GRIPPER_STATE, tin("gripper_state"))
    station.connect_output(ports.GRIPPER_CONTACT, tin("gripper_contact"))

    follower = add("follower", make_follower(preset, scenario.cell.table_top_height))
    fin = follower.GetInputPort
    builder.Connect(tracker.get_output("hand_position_W"), fin("hand_position_W"))
    builder.Connect(tracker.get_output("hand_velocity_W"), fin("hand_velocity_W"))
    builder.Connect(task.GetOutputPort("fold_plan"), fin("fold_plan"))
    builder.Connect(ee.GetOutputPort("ee_position_W"), fin("ee_position_W"))
    builder.Connect(wrench.GetOutputPort("force_W"), fin("force_W"))
    builder.Connect(ee.GetOutputPort("ee_yaw_W"), fin("ee_yaw_W"))
    builder.Connect(tracker.get_output("hand_line_W"), fin("hand_line_W"))
    if follower.HasInputPort("hand_time"):
        builder.Connect(tracker.get_output("hand_time"), fin("hand_time"))
    builder.Connect(task.GetOutputPort("control_mode"), fin("control_mode"))

    selector = add("target_selector", TargetSelector())
    sin = selector.GetInputPort
    builder.Connect(task.GetOutputPort("control_mode"), sin("control_mode"))
    builder.Connect(task.GetOutputPort("ee_target_W"), sin("task_target_W"))
    builder.Connect(follower.GetOutputPort("ee_target_W"), sin("follower_target_W"))
    builder.Connect(follower.GetOutputPort("ee_velocity_W"), sin("follower_velocity_W"))

    diff_ik = add("diff_ik", DifferentialIK(preset, period, arm))
    builder.Connect(selector.GetOutputPort("ee_target_W"), diff_ik.GetInputPort("ee_target_W"))
    builder.Connect(selector.GetOutputPort("ee_velocity_W"), diff_ik.GetInputPort("ee_velocity_W"))
    station.connect_output(ports.LWR_POSITION_MEASURED, diff_ik.GetInputPort("q_measured"))

    safety = add("safety", SafetySupervisor(preset, period, q_initial=q0,
                                            arm_lag=scenario.arm.command_latency, arm=arm))
    kin_t = add("kinect_clock", FrameTimestamp())
    station.connect_output(ports.KINECT_BODY_FRAMES, kin_t.get_input_port())
    ft_t = add("ft_clock", SampleClock(6, period))
    station.connect_output(ports.FT_WRENCH_MEASURED, ft_t.get_input_port())
    sfi = safety.GetInputPort
    builder.Connect(diff_ik.GetOutputPort("q_command"), sfi("q_command"))
    station.connect_output(ports.LWR_POSITION_MEASURED, sfi("q_measured"))
    station.connect_output(ports.LWR_VELOCITY_ESTIMATED, sfi("v_estimated"))
    station.connect_output(ports.FT_WRENCH_MEASURED, sfi("wrench_measured"))
    builder.Connect(wrench.GetOutputPort("force_W"), sfi("force_W"))
    builder.Connect(kin_t.get_output_port(), sfi("kinect_timestamp"))
    builder.Connect(ft_t.get_output_port(), sfi("ft_timestamp"))
    builder.Connect(tracker.get_output("tracking_lost"), sfi("tracking_lost"))
    builder.Connect(task.GetOutputPort("phase"), sfi("task_phase"))
    station.connect_output(ports.LWR_STATUS_STALE, sfi("arm_status_stale"))
    builder.Connect(safety.GetOutputPort("safety_status"), tin("safety_status"))
    builder.Connect(safety.GetOutputPort(ports.LWR_POSITION), diff_ik.GetInputPort("q_sent"))

    station.connect_input(ports.LWR_POSITION, safety.GetOutputPort(ports.LWR_POSITION))
    station.connect_input(ports.GRIPPER_COMMAND, task.GetOutputPort("gripper_command"))
    return ControllerParts(tracker=tracker, wrench=wrench, task=task, follower=follower,
                           selector=selector, diff_ik=diff_ik, safety=safety, ee=ee,
                           corners=detector)


def _add_corner_source(builder: DiagramBuilder, station: _StationPorts, scenario: Scenario,
                       X_WC) -> tuple:
    """The TaskManager's ``cloth_corners_W`` source per ``task.corners_from``: the layout
    constant, or a :class:`ClothCornerDetector` on the Kinect images at ``camera.rate``.

    Returns:
        (output port, the detector or None).
    """
    if scenario.task.corners_from == "layout":
        const = builder.AddNamedSystem("cloth_corners_layout",
                                       ConstantVectorSource(layout_corners_W(scenario)))
        return const.get_output_port(), None
    if not scenario.camera.enabled:
        raise ConfigError("task.corners_from: 'camera' needs camera.enabled: true")
    from drake_fold.cell_geometry import camera_info
    from drake_fold.perception.corner_detector import ClothCornerDetector, CornerDetectorParams
    from drake_fold.perception.fabric_finder import Intrinsics

    info = camera_info(scenario.camera)
    K = Intrinsics(info.focal_x(), info.focal_y(), info.center_x(), info.center_y())
    params = CornerDetectorParams(tuple(scenario.fabric.size), scenario.cell.table_top_height)
    detector = builder.AddNamedSystem("cloth_corner_detector", ClothCornerDetector(
        K, X_WC, params, 1.0 / scenario.camera.rate))
    station.connect_output(ports.KINECT_COLOR_IMAGE, detector.GetInputPort("color_image"))
    station.connect_output(ports.KINECT_DEPTH_IMAGE, detector.GetInputPort("depth_image"))
    return detector.GetOutputPort("cloth_corners_W"), detector
