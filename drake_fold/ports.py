"""The station's port names: one list, used by the sim and the hardware stations alike.

Vectors are SI (rad, rad/s, N, N·m). ``ft.wrench_measured`` is ``[fx, fy, fz, tx, ty, tz]``: the
wrench the tool side (gripper and whatever it holds) exerts on the sensor, about the origin of
frame ``ft_sensor`` and expressed in it (ATI's order and sign: a hanging tool reads its weight).
``gripper.command`` / ``gripper.state`` are Reflex One motor positions
``[f1, f2, f3, preshape1, preshape2]`` [rad] (state: the same five, measured).
``gripper.contact`` is ``[f1, f2, f3]``: 1.0 where any of the finger's nine tactile sensors
reports contact, else 0.0 (the Reflex One's ``contact`` flags; in the simulation, the fingers
touch the cloth while the grasp holds it); NaN where the gripper reports no tactile flags.
``lwr.status_stale`` is 1.0 while the arm status is older than its expiry or the arm driver
reports a link fault (hardware station), else 0.0 (the simulation: always 0.0).
"""

from __future__ import annotations

#: Station inputs (the controller's outputs of the same names).
LWR_POSITION = "lwr.position"  #: joint targets (7) [rad]
GRIPPER_COMMAND = "gripper.command"  #: Reflex motor targets (5) [rad]

#: Station outputs (the controller's inputs of the same names).
LWR_POSITION_MEASURED = "lwr.position_measured"  #: (7) [rad]
LWR_VELOCITY_ESTIMATED = "lwr.velocity_estimated"  #: (7) [rad/s]
LWR_POSITION_COMMANDED = "lwr.position_commanded"  #: (7) [rad]
FT_WRENCH_MEASURED = "ft.wrench_measured"  #: (6) [N, N·m], sensor frame
GRIPPER_STATE = "gripper.state"  #: (5) [rad]
GRIPPER_CONTACT = "gripper.contact"  #: (3) [-]
LWR_STATUS_STALE = "lwr.status_stale"  #: (1) [-]
KINECT_BODY_FRAMES = "kinect.body_frames"  #: abstract BodyFrame
KINECT_COLOR_IMAGE = "kinect.color_image"  #: abstract ImageRgba8U (RGB-D camera scenarios)
KINECT_DEPTH_IMAGE = "kinect.depth_image"  #: abstract ImageDepth32F (RGB-D camera scenarios)

#: Inputs of every station: name → size (None for abstract).
STATION_INPUTS: dict[str, int | None] = {
    LWR_POSITION: 7,
    GRIPPER_COMMAND: 5,
}

#: Outputs of every station (sim and hardware).
STATION_OUTPUTS: dict[str, int | None] = {
    LWR_POSITION_MEASURED: 7,
    LWR_VELOCITY_ESTIMATED: 7,
    LWR_POSITION_COMMANDED: 7,
    FT_WRENCH_MEASURED: 6,
    GRIPPER_STATE: 5,
    GRIPPER_CONTACT: 3,
    LWR_STATUS_STALE: 1,
}

#: Outputs added by the cell simulation / Kinect (abstract ports; None = abstract).
KINECT_OUTPUTS: dict[str, int | None] = {
    KINECT_BODY_FRAMES: None,
}

#: Outputs of the RGB-D camera (``camera.enabled``; abstract images).
CAMERA_OUTPUTS: dict[str, int | None] = {
    KINECT_COLOR_IMAGE: None,
    KINECT_DEPTH_IMAGE: None,
}

#: Outputs of the sim station only (ground truth for metrics; never used by the controller).
TRUTH_PREFIX = "truth."
TRUTH_FT_WRENCH = "truth.ft_wrench"
TRUTH_EE_W = "truth.ee_W"
TRUTH_HAND_W = "truth.hand_W"
TRUTH_HAND_CLOSED = "truth.hand_closed"
TRUTH_OPERATOR = "truth.operator"
TRUTH_OPERATOR_BODY = "truth.operator_body"
TRUTH_CLOTH_CORNERS = "truth.cloth_corners"
TRUTH_CLOTH_PARTICLES = "truth.cloth_particles"
TRUTH_GRASP_HELD = "truth.grasp_held"
TRUTH_ATTACHMENT_FORCES = "truth.attachment_forces"
TRUTH_FABRIC_SUMMARY = "truth.fabric_summary"

#: The controller Diagram's diagnostic outputs (logged by the simulation; never a station's).
DIAG_PREFIX = "diag."
DIAG_HAND_POSITION_W = "diag.hand_position_W"
DIAG_HAND_VELOCITY_W = "diag.hand_velocity_W"
DIAG_HAND_TRACKING_LOST = "diag.hand_tracking_lost"
DIAG_HAND_STATE = "diag.hand_state"
DIAG_FORCE_W = "diag.force_W"
DIAG_PHASE = "diag.phase"
DIAG_FOLD_INDEX = "diag.fold_index"
DIAG_CONTROL_MODE = "diag.control_mode"
DIAG_FOLD_PLAN = "diag.fold_plan"
DIAG_EE_TARGET_W = "diag.ee_target_W"
DIAG_SAFETY_STATUS = "diag.safety_status"
DIAG_MPC_STATUS = "diag.mpc_status"

#: Every port name above (the station's, the camera's, the ground truth's, the controller's
#: diagnostics'): the one place they are written.
ALL_PORT_NAMES: tuple[str, ...] = tuple(
    v for k, v in sorted(globals().items())
    if k.isupper() and isinstance(v, str) and "." in v and not k.endswith("_PREFIX"))
