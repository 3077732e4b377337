"""A look at the cell: Meshcat HTML and a rendered PNG of the default pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    Meshcat,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from drake_fold import ports
from drake_fold.scenario import Scenario

RENDERER = "vtk"


def ensure_renderer(scene_graph) -> str:
    """Add Drake's VTK renderer (headless) to a SceneGraph once; returns its name."""
    if not scene_graph.HasRenderer(RENDERER):
        scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    return RENDERER


def look_at(eye: np.ndarray, target: np.ndarray) -> RigidTransform:
    """Pose of a Drake camera (X right, Y down, Z forward) at ``eye`` looking at ``target``."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), eye)


def write_cell_view(scenario: Scenario, out: Path, *, png: bool = True,
                    meshcat: Meshcat | None = None) -> dict[str, Path]:
    """Write ``cell.html`` (Meshcat scene) and optionally ``cell.png`` into ``out``.

    Returns:
        The written files by kind.
    """
    from pydrake.systems.analysis import Simulator

    from drake_fold.station.sim_scene import add_cell_simulation
    from drake_fold.station.sim_station import build_sim_station

    out.mkdir(parents=True, exist_ok=True)
    meshcat = meshcat or Meshcat()
    parts = build_sim_station(scenario, meshcat)
    add_cell_simulation(parts, scenario, meshcat)
    camera = None
    if png:
        ensure_renderer(parts.scene_graph)
        w, h = 960, 720
        core = RenderCameraCore(RENDERER, CameraInfo(w, h, np.deg2rad(50.0)),
                                ClippingRange(0.05, 20.0), RigidTransform())
        color = ColorRenderCamera(core, False)
        depth = DepthRenderCamera(core, DepthRange(0.06, 19.0))
        X_WB = look_at(np.array([1.9, -1.5, 1.35]), np.array([0.45, 0.0, 0.35]))
        camera = parts.builder.AddNamedSystem(
            "cell_view_camera",
            RgbdSensor(parts.scene_graph.world_frame_id(), X_WB, color, depth))
        parts.builder.Connect(parts.scene_graph.get_query_output_port(),
                              camera.query_object_input_port())
    diagram = parts.builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    q0 = np.deg2rad(scenario.arm.initial_q_deg)
    diagram.GetInputPort(ports.LWR_POSITION).FixValue(ctx, q0)
    diagram.GetInputPort(ports.GRIPPER_COMMAND).FixValue(ctx, np.asarray(scenario.gripper.initial_command))
    sim.Initialize()
    diagram.ForcedPublish(ctx)
    files = {}
    html = out / "cell.html"
    html.write_text(meshcat.StaticHtml())
    files["html"] = html
    if camera is not None:
        import matplotlib.image

        img = camera.color_image_output_port().Eval(camera.GetMyContextFromRoot(ctx))
        rgba = np.array(img.data, copy=True).reshape(img.height(), img.width(), 4)
        p = out / "cell.png"
        matplotlib.image.imsave(p, rgba[:, :, :3])
        files["png"] = p
    return files

