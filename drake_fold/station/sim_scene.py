"""The cell simulation around the station's physics: cloth, operator, sensor models.

:func:`add_cell_simulation` extends a sim station under construction (see
:mod:`drake_fold.station.sim_station`):

- ``ft.wrench_measured``: the weld reading through the ATI noise/bias/quantisation model;
- the cloth (``drake_fold.sim.cloth.fabric``) with two grasps — 0: the robot's pinch point, closed
  when the gripper's fingers are flexed; 1: the operator's hand — and its force on the palm;
- ``gripper.contact``: the fingers' tactile flags, set while the robot's grasp holds the cloth;
- the scripted operator (``drake_fold.sim.operator.system``), who waits for the robot to hold its corner;
- ``kinect.body_frames``: the operator's body through the Kinect model (latency, jitter, spikes,
  occlusion by the robot and the cloth);
- with ``camera.enabled``: ``kinect.color_image`` / ``kinect.depth_image`` from the VTK renderer;
- ground truth for metrics under ``truth.*`` (never read by the controller).
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.primitives import Multiplexer

from drake_fold import ports
from drake_fold.cell_geometry import kinect_pose
from drake_fold.plant_models import GRASP_FRAME, GRIPPER_BODY
from drake_fold.scenario import Scenario
from drake_fold.station.sim_signals import (
    FingerContactSensor,
    FramePositions,
    GripperClosedFlag,
    OccluderSpheres,
)

#: Independent sub-seeds of the scenario seed, by consumer.
SEED_STREAMS = ("operator", "kinect", "ft")


def sub_seed(seed: int, stream: str) -> int:
    """A reproducible seed for one random stream of the cell, derived from the scenario seed."""
    ss = np.random.SeedSequence([int(seed), SEED_STREAMS.index(stream)])
    return int(ss.generate_state(1)[0] % (2**31 - 1))


def add_cell_simulation(parts, scenario: Scenario, meshcat: Meshcat | None = None, *,
                        meshcat_recording: bool = True) -> None:
    """Wire cloth, operator and sensor models into a sim station under construction.

    ``meshcat_recording``: draw the cloth as recordable patches (else the live mesh).
    """
    from drake_fold.sim.cloth.fabric import add_fabric
    from drake_fold.sim.ft_sim import SimulatedFtSensor
    from drake_fold.sim.kinect_sim import SimulatedKinect
    from drake_fold.sim.operator.system import Operator, RobotHoldingFlag

    b, plant = parts.builder, parts.plant
    cell = scenario.cell

    # ---- F/T sensor model.
    ft_phys = b.GetSubsystemByName("ft.physical")
    # Read by the controller at its tick: only the samples a tick sees are taken (the 500 Hz
    # sensor's values). The physical wrench is the plant's reaction output, sampled at each
    # plant step; when the plant steps with the tick it changes only at the reads, so the
    # reading is computed when read, without a simulator stop between ticks.
    steps = scenario.plant_config.time_step / scenario.control_period
    ft = b.AddNamedSystem("ft.sensor_model", SimulatedFtSensor(
        scenario.ft_sensor, sub_seed(scenario.seed, "ft"), read_period=scenario.control_period,
        compute_on_read=abs(steps - round(steps)) < 1e-9 and round(steps) >= 1))
    b.Connect(ft_phys.get_output_port(), ft.get_input_port())
    b.ExportOutput(ft.get_output_port(), ports.FT_WRENCH_MEASURED)

    # ---- robot grasp point and gripper state.
    grasp_pos = b.AddNamedSystem("robot.grasp_point", FramePositions(plant, [GRASP_FRAME]))
    b.Connect(plant.get_body_poses_output_port(), grasp_pos.get_input_port())
    closed = b.AddNamedSystem("robot.gripper_closed", GripperClosedFlag())
    b.Connect(b.GetSubsystemByName("gripper.state_map").get_output_port(), closed.get_input_port())

    # ---- cloth.
    # The cloth's render geometry is only for the RGB-D camera (Meshcat draws it itself).
    fabric = add_fabric(b, plant, parts.scene_graph if scenario.camera.enabled else None,
                        scenario, GRIPPER_BODY)
    operator = b.AddNamedSystem("operator", Operator(
        scenario.operator, sub_seed(scenario.seed, "operator"), cell.table_top_height))
    points = b.AddNamedSystem("cloth.grasp_points", Multiplexer([3, 3]))
    flags = b.AddNamedSystem("cloth.grasp_closed", Multiplexer([1, 1]))
    b.Connect(grasp_pos.get_output_port(), points.get_input_port(0))
    b.Connect(operator.GetOutputPort("hand_grasp_point_W"), points.get_input_port(1))
    closed_port = closed.get_output_port()
    slips = [f for f in scenario.faults if f.kind == "gripper_slip"]
    if slips:  # fault injection (drake_fold.faults): the grasp lets go of the cloth
        from drake_fold.faults.systems import add_gripper_slip

        closed_port = add_gripper_slip(b, slips, closed_port, fabric.grasp_held_port,
                                       grasp_pos.get_output_port(), cell.table_top_height)
    b.Connect(closed_port, flags.get_input_port(0))
    b.Connect(operator.GetOutputPort("hand_closed"), flags.get_input_port(1))
    b.Connect(points.get_output_port(), fabric.grasp_points_port)
    b.Connect(flags.get_output_port(), fabric.grasp_closed_port)
    holding = b.AddNamedSystem("cloth.robot_holding",
                               RobotHoldingFlag(fabric.K, cell.table_top_height))
    b.Connect(fabric.grasp_held_port, holding.GetInputPort("grasp_held"))
    b.Connect(grasp_pos.get_output_port(), holding.GetInputPort("grasp_point_W"))
    b.Connect(fabric.corners_port, operator.GetInputPort("cloth_corners"))
    b.Connect(holding.get_output_port(), operator.GetInputPort("robot_holding"))
    b.Connect(grasp_pos.get_output_port(), operator.GetInputPort("robot_grasp_point_W"))
    contact = b.AddNamedSystem("gripper.tactile", FingerContactSensor(fabric.K))
    b.Connect(fabric.grasp_held_port, contact.get_input_port())
    b.ExportOutput(contact.get_output_port(), ports.GRIPPER_CONTACT)

    # ---- Kinect body stream.
    occluders = b.AddNamedSystem("kinect.occluders",
                                 OccluderSpheres(plant, arm=scenario.arm.spec))
    b.Connect(plant.get_body_poses_output_port(), occluders.get_input_port())
    hx, hy = 0.5 * cell.table_size[0], 0.5 * cell.table_size[1]
    cx, cy = cell.table_center_xy
    kinect = b.AddNamedSystem("kinect.model", SimulatedKinect(
        scenario.kinect, kinect_pose(scenario), sub_seed(scenario.seed, "kinect"),
        num_occluders=occluders.num_spheres, num_cloth_particles=fabric.grid.num_particles,
        table_box=(cx - hx, cx + hx, cy - hy, cy + hy, cell.table_top_height)))
    b.Connect(operator.GetOutputPort("body_W"), kinect.GetInputPort("body_W"))
    b.Connect(occluders.get_output_port(), kinect.GetInputPort("occluders_W"))
    b.Connect(fabric.particles_port, kinect.GetInputPort("cloth_particles_W"))
    b.ExportOutput(kinect.GetOutputPort("body_frames"), ports.KINECT_BODY_FRAMES)

    # ---- the operator's right forearm and hand as geometry: only for a camera or Meshcat
    # (SceneGraph pulls its pose, i.e. the body synthesis, at every plant step).
    if scenario.camera.enabled or meshcat is not None:
        from drake_fold.sim.operator.arm_geometry import add_operator_arm_geometry

        add_operator_arm_geometry(b, parts.scene_graph, operator.GetOutputPort("body_W"),
                                  scenario.operator.height, illustration=meshcat is not None)

    # ---- RGB-D camera.
    if scenario.camera.enabled:
        from drake_fold.sim.rgbd import add_kinect_rgbd

        camera = add_kinect_rgbd(b, parts.scene_graph, kinect_pose(scenario), scenario.camera)
        b.ExportOutput(camera.color_image_output_port(), ports.KINECT_COLOR_IMAGE)
        b.ExportOutput(camera.depth_image_32F_output_port(), ports.KINECT_DEPTH_IMAGE)

    # ---- Meshcat: the cloth (as moving patches when recorded, so that the replay shows it;
    # else a triangle mesh) and the hand.
    if meshcat is not None:
        from drake_fold.sim.cloth.meshcat import add_cloth_meshcat
        from drake_fold.station.hand_marker import HandStateMarker

        add_cloth_meshcat(b, fabric, meshcat, for_recording=meshcat_recording,
                          publish_period=scenario.visualization.publish_period)
        marker = b.AddNamedSystem("viz.operator_hand", HandStateMarker(meshcat))
        b.Connect(operator.GetOutputPort("hand_grasp_point_W"), marker.GetInputPort("hand_W"))
        b.Connect(kinect.GetOutputPort("body_frames"), marker.GetInputPort("body_frames"))

    # ---- ground truth (metrics only).
    b.ExportOutput(grasp_pos.get_output_port(), ports.TRUTH_EE_W)
    b.ExportOutput(operator.GetOutputPort("hand_grasp_point_W"), ports.TRUTH_HAND_W)
    b.ExportOutput(operator.GetOutputPort("hand_closed"), ports.TRUTH_HAND_CLOSED)
    b.ExportOutput(operator.GetOutputPort("truth"), ports.TRUTH_OPERATOR)
    b.ExportOutput(operator.GetOutputPort("body_W"), ports.TRUTH_OPERATOR_BODY)
    b.ExportOutput(fabric.corners_port, ports.TRUTH_CLOTH_CORNERS)
    b.ExportOutput(fabric.particles_port, ports.TRUTH_CLOTH_PARTICLES)
    b.ExportOutput(fabric.grasp_held_port, ports.TRUTH_GRASP_HELD)
    b.ExportOutput(fabric.attachment_forces_port, ports.TRUTH_ATTACHMENT_FORCES)
    b.ExportOutput(fabric.truth_summary_port, ports.TRUTH_FABRIC_SUMMARY)

