"""The RGB-D camera inside the default cell (issue 3, Done-when point 3, on the whole station).

``tests/test_sim_rgbd.py`` checks the renderer on a table + cloth scene; here the image comes
from the sim station itself (``camera.enabled``): plant geometry (arm, gripper, table) and the
cloth's deformable mesh in one SceneGraph, with the robot on its pre-computed path. Twice:
with the cloth flat while the robot waits at its corner, and in the middle of fold 1 with the
flap in the air. The cloth's pixels (its denim colour) must overlap the projection of the
cloth's particle triangles (IoU ≥ 0.9), where pixels the robot or the operator's arm covers
(their render labels) are taken out of the projection; the depth at the cloth's centre
particle (mid-fold: the centre of the half still on the table) equals the true distance of its
top surface along the optical axis within 1 cm.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_fold.cell_geometry import kinect_pose
from drake_fold.kinematics import LWR4
from drake_fold.plant_models import FT_MODEL, GRIPPER_MODEL
from drake_fold.scenario import load_scenario
from drake_fold.sim.cloth.fabric import CLOTH_RENDER_LABEL
from drake_fold.sim.operator.arm_geometry import OPERATOR_ARM_RENDER_LABEL
from drake_fold.sim.rgbd import project_points
from drake_fold.station.scripted_station import build_scripted_station


def _images(station, ctx):
    cam = station.GetSubsystemByName("kinect_rgbd")
    color = np.array(station.GetOutputPort("kinect.color_image").Eval(ctx).data)[:, :, :3]
    depth = np.array(station.GetOutputPort("kinect.depth_image").Eval(ctx).data)[:, :, 0]
    label = np.array(cam.label_image_output_port().Eval(
        station.GetSubsystemContext(cam, ctx)).data)
    return color, depth, label[:, :, 0]


def _cloth_coloured(color):
    """Denim pixels by chroma (blue well above red and green), so the shaded, steep flap
    counts too; excludes the light-blue background, the brown table, the orange/grey robot."""
    c = color.astype(float)
    r, g, b = c[:, :, 0], c[:, :, 1], c[:, :, 2]
    return (b > 1.8 * r) & (b > 1.2 * g) & (b > 15)


def _robot_labels(plant) -> set[int]:
    out = set()
    for name in (LWR4.model, FT_MODEL, GRIPPER_MODEL):
        inst = plant.GetModelInstanceByName(name)
        out |= {int(b) for b in plant.GetBodyIndices(inst)}
    return out


def _projected(grid, x, X_WC, cam_cfg, shape):
    uv = project_points(x, X_WC, cam_cfg)[:, :2]
    mask = np.zeros(shape, np.uint8)
    for tri in grid.triangles:
        cv2.fillConvexPoly(mask, np.round(uv[tri] * 16).astype(np.int32), 1, cv2.LINE_8, 4)
    return mask.astype(bool)


@pytest.fixture(scope="module")
def cell():
    sc = load_scenario("two_folds")
    sc.operator.standing_position = [1.22, 0.08, -0.70]  # as tests/test_cell_scripted_folds.py
    sc.camera.enabled = True
    return sc, build_scripted_station(sc)


@pytest.mark.slow
def test_cell_image_shows_the_cloth_where_its_particles_are(cell):
    sc, cell = cell
    sim = Simulator(cell.diagram)
    station = cell.station
    plant = station.GetSubsystemByName("plant")
    fabric = station.GetSubsystemByName("fabric")
    robot = _robot_labels(plant)
    X_WC = kinect_pose(sc)
    cam_cfg = sc.camera  # the intrinsics the station renders with
    t_wait = cell.folds.robot.segments[2].t1 - 0.2  # robot at its corner, pinch closing
    t_lift = next(t for t, s in cell.folds.operator_events if s.phase == 4)
    for t, lifted in ((t_wait, False), (t_lift + 1.5, True)):
        sim.AdvanceTo(t)
        ctx = station.GetMyContextFromRoot(sim.get_context())
        color, depth, label = _images(station, ctx)
        x = np.asarray(station.GetOutputPort("truth.cloth_particles").Eval(ctx)).reshape(-1, 3)
        assert (x[:, 2].max() > sc.cell.table_top_height + 0.1) == lifted
        seen = _cloth_coloured(color)
        covered = np.isin(label, list(robot) + [OPERATOR_ARM_RENDER_LABEL])
        expected = _projected(fabric.grid, x, X_WC, cam_cfg, seen.shape) & ~covered
        iou = (seen & expected).sum() / (seen | expected).sum()
        assert expected.sum() > 1000
        assert iou >= 0.9, (t, iou)
        # Depth probe: the cloth's centre when flat; mid-fold, the centre of the half that
        # stays on the table (the cloth centre is then under the rising flap's crease).
        i = fabric.grid.nx // 4 if lifted else fabric.grid.nx // 2
        centre = fabric.grid.index(i, fabric.grid.ny // 2)
        u, v, _ = project_points(x[centre:centre + 1], X_WC, cam_cfg)[0]
        top = x[centre] + np.array([0.0, 0.0, 0.5 * sc.fabric.thickness])
        true = project_points(top[None], X_WC, cam_cfg)[0, 2]
        r, col = int(round(v)), int(round(u))
        assert label[r, col] == CLOTH_RENDER_LABEL, (t, "cloth centre hidden")
        assert depth[r, col] == pytest.approx(true, abs=0.01), t
        print(f"t = {t:.2f} s: IoU {iou:.3f}, centre depth {depth[r, col]:.4f} m vs true "
              f"{true:.4f} m, robot and arm cover {covered.sum()} px")
