"""Wall time of the cloth simulation: 20 s of cell time, camera off and on.

The scripted two-fold grasps (``drake_fold.sim.cloth.script``) drive both grasps for the
first 12.5 s (both folds); the rest is the folded cloth at rest. "camera on" adds a SceneGraph
with the table, the cloth's deformable render geometry and the Kinect RGB-D camera rendering
colour + depth at ``--rate`` Hz (RgbdSensor + ZeroOrderHolds, VTK, headless).

Run: ``python benchmarks/bench_fabric.py [--duration 20] [--scale 0.25] [--rate 30]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.geometry import Box, GeometryInstance, PerceptionProperties, Rgba, SceneGraph
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_fold.scenario import Scenario
from drake_fold.sim.cloth.fabric import add_fabric
from drake_fold.sim.cloth.geometry import default_kinect_pose
from drake_fold.sim.cloth.script import ScriptedGrasps, two_fold_plans
from drake_fold.sim.rgbd import add_kinect_rgbd_discrete, kinect_camera_config


def build(camera: bool, scale: float, rate: float):
    sc = Scenario()
    builder = DiagramBuilder()
    sg = None
    if camera:
        sg = builder.AddSystem(SceneGraph())
        src = sg.RegisterSource("table")
        cell = sc.cell
        table = GeometryInstance(
            RigidTransform([cell.table_center_xy[0], cell.table_center_xy[1],
                            cell.table_top_height - 0.02]),
            Box(cell.table_size[0], cell.table_size[1], 0.04), "table")
        props = PerceptionProperties()
        props.AddProperty("phong", "diffuse", Rgba(0.85, 0.75, 0.6, 1.0))
        table.set_perception_properties(props)
        sg.RegisterAnchoredGeometry(src, table)
    fabric = add_fabric(builder, None, sg, sc, None)
    plans, _ = two_fold_plans(tuple(sc.cell.fabric_center_xy), tuple(sc.fabric.size),
                              sc.cell.table_top_height, sc.fabric.thickness)
    grasps = builder.AddSystem(ScriptedGrasps(plans))
    builder.Connect(grasps.points_port, fabric.grasp_points_port)
    builder.Connect(grasps.closed_port, fabric.grasp_closed_port)
    cam = None
    if camera:
        X_WC = default_kinect_pose(tuple(sc.cell.kinect_position), tuple(sc.cell.kinect_rpy_deg))
        cam = add_kinect_rgbd_discrete(builder, sg, X_WC, kinect_camera_config(scale, rate))
    return builder.Build(), fabric, cam


def run(camera: bool, duration: float, scale: float, rate: float) -> dict:
    diagram, fabric, cam = build(camera, scale, rate)
    sim = Simulator(diagram)
    sim.Initialize()
    t0 = time.perf_counter()
    sim.AdvanceTo(duration)
    wall = time.perf_counter() - t0
    ctx = fabric.GetMyContextFromRoot(sim.get_context())
    out = {"camera": camera, "sim_s": duration, "wall_s": wall, "realtime_x": duration / wall,
           "finite": bool(np.all(np.isfinite(fabric.particles_port.Eval(ctx))))}
    if cam is not None:
        zoh = cam.color_image.get_system()
        img = cam.color_image.Eval(zoh.GetMyContextFromRoot(sim.get_context()))
        out["image"] = f"{img.width()}x{img.height()} @ {rate:g} Hz"
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    ap.add_argument("--scale", type=float, default=0.25, help="camera render scale [-]")
    ap.add_argument("--rate", type=float, default=30.0, help="camera frame rate [Hz]")
    args = ap.parse_args()
    for camera in (False, True):
        r = run(camera, args.duration, args.scale, args.rate)
        extra = f", {r['image']}" if "image" in r else ""
        print(f"camera {'on ' if camera else 'off'}: {r['sim_s']:.1f} s simulated in "
              f"{r['wall_s']:.2f} s wall = {r['realtime_x']:.2f}x real time{extra}"
              f"{'' if r['finite'] else ' (NON-FINITE STATE)'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
