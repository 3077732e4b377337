"""Wall time of the whole simulated cell: 20 s of cell time, camera off and on.

The cell is the sim station (MultibodyPlant with the arm, F/T sensor, gripper and table; the
cloth; the scripted operator; the simulated Kinect body stream; the F/T model) with the robot on
its pre-computed corner path (``drake_fold.station.scripted_station``): in the first 20 s the person and
the robot do both folds, so the cloth, the operator and the Kinect are busy the whole time.
"camera on" enables the RGB-D camera and pulls colour + depth at ``camera.rate`` (a consumer
evaluates both image ports every frame, as a perception system would; the station's camera
renders on demand). Build time (IK of the path, station build) is reported apart.

Run: ``python benchmarks/bench_cell.py [--duration 20] [--rate 30] [--scale 0.25]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_fold.scenario import load_scenario
from drake_fold.sim.operator.core import Phase
from drake_fold.station.scripted_station import build_scripted_station


class ImagePuller(LeafSystem):
    """Evaluates the colour and depth inputs every ``period`` [s] and counts the frames."""

    def __init__(self, period: float):
        super().__init__()
        self._color = self.DeclareAbstractInputPort("color", AbstractValue.Make(ImageRgba8U()))
        self._depth = self.DeclareAbstractInputPort("depth",
                                                    AbstractValue.Make(ImageDepth32F()))
        self._frames = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._pull)

    def _pull(self, context, state) -> EventStatus:
        self._color.Eval(context)
        self._depth.Eval(context)
        state.get_mutable_vector(self._frames).SetAtIndex(
            0, context.get_discrete_state(self._frames).GetAtIndex(0) + 1.0)
        return EventStatus.Succeeded()

    def frames(self, context) -> int:
        return int(context.get_discrete_state(self._frames).GetAtIndex(0))


def run(camera: bool, duration: float, rate: float, scale: float) -> dict:
    sc = load_scenario("two_folds")
    sc.operator.standing_position = [1.22, 0.08, -0.70]  # as tests/test_cell_scripted_folds.py
    sc.camera.enabled = camera
    sc.camera.rate, sc.camera.scale = rate, scale
    puller = ImagePuller(1.0 / rate) if camera else None

    def extend(builder, station):
        if puller is not None:
            builder.AddSystem(puller)
            builder.Connect(station.GetOutputPort("kinect.color_image"), puller.get_input_port(0))
            builder.Connect(station.GetOutputPort("kinect.depth_image"), puller.get_input_port(1))

    w0 = time.perf_counter()
    cell = build_scripted_station(sc, extend=extend)
    build = time.perf_counter() - w0
    sim = Simulator(cell.diagram)
    sim.Initialize()
    w0 = time.perf_counter()
    sim.AdvanceTo(duration)
    wall = time.perf_counter() - w0
    ctx = sim.get_context()
    _, particles = cell.log(ctx, "particles")
    _, op = cell.log(ctx, "operator")
    out = {"camera": camera, "sim_s": duration, "wall_s": wall, "build_s": build,
           "finite": bool(np.all(np.isfinite(particles))),
           "operator": f"fold {int(op[-1, 1]) + 1} {Phase(int(op[-1, 0])).name}"}
    if puller is not None:
        img = cell.station.GetOutputPort("kinect.color_image").Eval(
            cell.station.GetMyContextFromRoot(ctx))
        frames = puller.frames(puller.GetMyContextFromRoot(ctx))
        out["image"] = f"{img.width()}x{img.height()} colour + depth, {frames} frames"
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    ap.add_argument("--rate", type=float, default=30.0, help="camera frame rate [Hz]")
    ap.add_argument("--scale", type=float, default=0.25, help="camera render scale [-]")
    args = ap.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"({os.cpu_count()} cores)")
    rows = [run(camera, args.duration, args.rate, args.scale) for camera in (False, True)]
    print(f"{'camera':<7}| {'sim s':>6} | {'wall s':>7} | {'real-time x':>11} | {'build s':>7} | notes")
    for r in rows:
        notes = r.get("image", "")
        notes += f"{'; ' if notes else ''}operator at the end: {r['operator']}"
        if not r["finite"]:
            notes += "; NON-FINITE STATE"
        print(f"{'on' if r['camera'] else 'off':<7}| {r['sim_s']:6.1f} | {r['wall_s']:7.2f} | "
              f"{r['sim_s'] / r['wall_s']:11.2f} | {r['build_s']:7.2f} | {notes}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
