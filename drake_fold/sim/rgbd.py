"""Simulated Kinect v2 RGB-D camera (Drake RgbdSensor + RenderEngineVtk, headless).

The Kinect camera frame C (SDK camera space: X to the sensor's left, Y up, Z out of the lens)
differs from Drake's camera frame D (X right, Y down, Z forward) by a half turn about Z:
``X_WD = X_WC · RotZ(π)``. Colour and depth share the colour camera's intrinsics (depth is
"registered" to the colour image, as the Kinect SDK's MapDepthFrameToColorSpace gives), so a
pixel (u, v) of the colour image has its depth at the same (u, v). Depth is the distance along
D's z (= C's z) [m], valid 0.5–4.5 m (the Kinect v2 range).

Intrinsics: the Kinect v2 colour camera calibration shipped in
``drake_fold/sim/data/kinect_v2_intrinsics.json`` (the "Old Camera Matrix", i.e. the raw
1920×1080 camera before undistortion; the simulated image has no lens distortion); they are
``CameraConfig``'s defaults. The scene is whatever SceneGraph holds with the perception role:
in the cell, the plant (table, arm, gripper), the cloth's deformable mesh
(:func:`drake_fold.sim.cloth.fabric.register_cloth_geometry`) and the operator's forearm and hand
(:mod:`drake_fold.sim.operator.arm_geometry`).
"""

from __future__ import annotations

import dataclasses
import json
from importlib import resources

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.primitives import ZeroOrderHold
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U, RgbdSensor

from drake_fold.cell_geometry import camera_info
from drake_fold.config.sensors import CameraConfig

#: Name of the VTK renderer the cameras use (added to SceneGraph on first use).
RENDERER_NAME = "drake_fold_vtk"
#: Kinect v2 colour resolution [px].
KINECT_COLOR_SIZE = (1920, 1080)
#: Kinect v2 depth range [m].
KINECT_DEPTH_RANGE = (0.5, 4.5)

#: Rotation from Drake's camera frame D to the Kinect camera frame C.
R_CD = RotationMatrix.MakeZRotation(np.pi)


def kinect_v2_color_intrinsics() -> dict:
    """The packaged Kinect v2 colour calibration: ``{"fx", "fy", "cx", "cy", "width",
    "height", "distortion"}`` [px] (raw camera matrix before undistortion)."""
    text = (resources.files("drake_fold.sim.data") / "kinect_v2_intrinsics.json").read_text()
    data = json.loads(text)
    K = np.asarray(data["Old Camera Matrix"], float)
    return {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2],
            "width": KINECT_COLOR_SIZE[0], "height": KINECT_COLOR_SIZE[1],
            "distortion": list(np.ravel(data["Distortion Parameters"]))}


def kinect_camera_config(scale: float = 0.25, rate: float = 30.0,
                         enabled: bool = True) -> CameraConfig:
    """A CameraConfig with the packaged Kinect v2 colour intrinsics (full resolution) and
    the given render ``scale`` [-] and ``rate`` [Hz]."""
    k = kinect_v2_color_intrinsics()
    return CameraConfig(enabled=enabled, rate=rate, width=k["width"], height=k["height"],
                        fx=k["fx"], fy=k["fy"], cx=k["cx"], cy=k["cy"], scale=scale)


def drake_camera_pose(X_WC: RigidTransform) -> RigidTransform:
    """Pose X_WD of Drake's camera frame (X right, Y down, Z forward) for a Kinect frame C."""
    return RigidTransform(X_WC.rotation() @ R_CD, X_WC.translation())


def ensure_renderer(scene_graph) -> str:
    """Add the headless VTK renderer to ``scene_graph`` once; returns its name."""
    if not scene_graph.HasRenderer(RENDERER_NAME):
        scene_graph.AddRenderer(RENDERER_NAME, MakeRenderEngineVtk(RenderEngineVtkParams()))
    return RENDERER_NAME


def make_kinect_rgbd(scene_graph, X_WC: RigidTransform, camera: CameraConfig) -> RgbdSensor:
    """An RgbdSensor (not yet added to a builder) at the Kinect pose X_WC."""
    core = RenderCameraCore(ensure_renderer(scene_graph), camera_info(camera),
                            ClippingRange(0.05, 10.0), RigidTransform())
    color = ColorRenderCamera(core, False)
    depth = DepthRenderCamera(core, DepthRange(*KINECT_DEPTH_RANGE))
    return RgbdSensor(scene_graph.world_frame_id(), drake_camera_pose(X_WC), color, depth)


def add_kinect_rgbd(builder, scene_graph, X_WC: RigidTransform,
                    camera: CameraConfig) -> RgbdSensor:
    """Add an on-demand RGB-D camera at the Kinect pose and connect it to SceneGraph.

    Images are rendered whenever ``color_image_output_port()`` /
    ``depth_image_32F_output_port()`` are evaluated (no state, no rate); use
    :func:`add_kinect_rgbd_discrete` for images sampled at ``camera.rate``.

    Args:
        builder: DiagramBuilder; scene_graph: the diagram's SceneGraph.
        X_WC: Kinect camera-frame pose in W (C: X left, Y up, Z out).
        camera: intrinsics at full resolution and the render ``scale``.
    """
    sensor = builder.AddSystem(make_kinect_rgbd(scene_graph, X_WC, camera))
    sensor.set_name("kinect_rgbd")
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor


@dataclasses.dataclass
class SampledRgbd:
    """An RGB-D camera whose colour and depth are rendered and held every period.

    Attributes:
        sensor: the on-demand RgbdSensor.
        color_image: output port of the held colour image (ImageRgba8U).
        depth_image: output port of the held depth image (ImageDepth32F, m).
        period: sampling period [s].
    """

    sensor: RgbdSensor
    color_image: object
    depth_image: object
    period: float


def add_kinect_rgbd_discrete(builder, scene_graph, X_WC: RigidTransform,
                             camera: CameraConfig) -> SampledRgbd:
    """Like :func:`add_kinect_rgbd`, but colour and depth are rendered every 1/camera.rate s
    and held in between (two ZeroOrderHolds; only these two images are rendered)."""
    sensor = add_kinect_rgbd(builder, scene_graph, X_WC, camera)
    info = camera_info(camera)
    period = 1.0 / camera.rate
    holds = []
    for port, model in ((sensor.color_image_output_port(), ImageRgba8U(info.width(),
                                                                       info.height())),
                        (sensor.depth_image_32F_output_port(), ImageDepth32F(info.width(),
                                                                             info.height()))):
        zoh = builder.AddSystem(ZeroOrderHold(period, AbstractValue.Make(model)))
        builder.Connect(port, zoh.get_input_port())
        holds.append(zoh.get_output_port())
    return SampledRgbd(sensor, holds[0], holds[1], period)


def project_points(p_W: np.ndarray, X_WC: RigidTransform, camera: CameraConfig) -> np.ndarray:
    """(M, 2) pixel coordinates (u right, v down) of world points in the scaled image, and
    their depth as a third column [px, px, m] (pinhole, same model as the renderer)."""
    info = camera_info(camera)
    X_DW = drake_camera_pose(X_WC).inverse()
    p_D = (X_DW.rotation().matrix() @ np.asarray(p_W, float).T).T + X_DW.translation()
    u = info.focal_x() * p_D[:, 0] / p_D[:, 2] + info.center_x()
    v = info.focal_y() * p_D[:, 1] / p_D[:, 2] + info.center_y()
    return np.column_stack([u, v, p_D[:, 2]])
