"""Simulated Kinect RGB-D camera: intrinsics, frame conversion, rendering the current cloth."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
import pytest
from pydrake.geometry import (
    Box,
    GeometryInstance,
    PerceptionProperties,
    RenderLabel,
    Rgba,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from drake_fold.cell_geometry import camera_info
from drake_fold.config.sensors import CameraConfig
from drake_fold.scenario import Scenario
from drake_fold.sim.cloth.fabric import add_fabric
from drake_fold.sim.cloth.geometry import default_kinect_pose
from drake_fold.sim.rgbd import (
    add_kinect_rgbd,
    drake_camera_pose,
    kinect_camera_config,
    kinect_v2_color_intrinsics,
    project_points,
)

TABLE_RGBA = (0.85, 0.75, 0.6, 1.0)
#: The original calibration file (../shared/data next to the checkout, on the development
#: machine only).
SEED_INTRINSICS = (Path(__file__).resolve().parents[2] / "shared" / "data" / "seed_cell"
                   / "color_intrinsics.json")


def test_packaged_intrinsics_are_the_kinect_v2_colour_calibration():
    k = kinect_v2_color_intrinsics()
    assert k["width"] == 1920 and k["height"] == 1080
    assert k["fx"] == pytest.approx(1046.32, abs=0.01)
    assert k["fy"] == pytest.approx(1046.69, abs=0.01)
    assert k["cx"] == pytest.approx(959.75, abs=0.01)
    assert k["cy"] == pytest.approx(524.20, abs=0.01)
    info = camera_info(kinect_camera_config(scale=0.25))
    assert (info.width(), info.height()) == (480, 270)
    assert info.focal_x() == pytest.approx(1046.32 / 4, abs=0.01)


def test_camera_config_defaults_are_the_packaged_kinect_v2_calibration():
    default, k = CameraConfig(), kinect_v2_color_intrinsics()
    assert (default.width, default.height) == (k["width"], k["height"])
    for name in ("fx", "fy", "cx", "cy"):
        assert getattr(default, name) == pytest.approx(k[name], abs=1e-9), name
    assert kinect_camera_config(enabled=False) == default


@pytest.mark.skipif(not SEED_INTRINSICS.exists(), reason="no ../shared/data/seed_cell here")
def test_packaged_calibration_is_the_seed_cell_file():
    packaged = resources.files("drake_fold.sim.data") / "kinect_v2_intrinsics.json"
    assert json.loads(packaged.read_text()) == json.loads(SEED_INTRINSICS.read_text())


def test_drake_camera_frame_is_the_kinect_frame_turned_half_about_z():
    X_WC = default_kinect_pose((0.52, 0.0, 1.5))
    R_WD = drake_camera_pose(X_WC).rotation().matrix()
    R_WC = X_WC.rotation().matrix()
    np.testing.assert_allclose(R_WD[:, 0], -R_WC[:, 0], atol=1e-12)  # D x right = −C x (left)
    np.testing.assert_allclose(R_WD[:, 1], -R_WC[:, 1], atol=1e-12)  # D y down = −C y (up)
    np.testing.assert_allclose(R_WD[:, 2], R_WC[:, 2], atol=1e-12)
    # Default overhead Kinect looks straight down; image up (C +y) is W +x.
    np.testing.assert_allclose(R_WC[:, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(R_WC[:, 1], [1, 0, 0], atol=1e-12)


def _render_setup(shape_fn=None):
    sc = Scenario()
    builder = DiagramBuilder()
    sg = builder.AddSystem(SceneGraph())
    src = sg.RegisterSource("table")
    hx, hy = 0.5 * sc.cell.table_size[0], 0.5 * sc.cell.table_size[1]
    top = sc.cell.table_top_height
    table = GeometryInstance(
        RigidTransform([sc.cell.table_center_xy[0], sc.cell.table_center_xy[1], top - 0.02]),
        Box(2 * hx, 2 * hy, 0.04), "table")
    props = PerceptionProperties()
    props.AddProperty("phong", "diffuse", Rgba(*TABLE_RGBA))
    props.AddProperty("label", "id", RenderLabel(3))
    table.set_perception_properties(props)
    sg.RegisterAnchoredGeometry(src, table)
    fabric = add_fabric(builder, None, sg, sc, None)
    X_WC = default_kinect_pose(tuple(sc.cell.kinect_position), tuple(sc.cell.kinect_rpy_deg))
    cam_cfg = kinect_camera_config(scale=0.25)
    cam = add_kinect_rgbd(builder, sg, X_WC, cam_cfg)
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    fctx = fabric.GetMyContextFromRoot(ctx)
    if shape_fn is not None:
        fabric.set_positions(fctx, shape_fn(fabric.positions(fctx).copy(), top))
    cctx = cam.GetMyContextFromRoot(ctx)
    color = np.array(cam.color_image_output_port().Eval(cctx).data)[:, :, :3]
    depth = np.array(cam.depth_image_32F_output_port().Eval(cctx).data)[:, :, 0]
    return fabric, fabric.positions(fctx), X_WC, cam_cfg, color, depth


def _cloth_mask(color):
    c = color.astype(float)
    # Denim blue: blue well above red, and dark (the default sky background is light blue).
    return (c[:, :, 2] > c[:, :, 0] + 40) & (c[:, :, 0] < 120)


def _projected_mask(fabric, x, X_WC, cam_cfg, shape):
    uv = project_points(x, X_WC, cam_cfg)[:, :2]
    mask = np.zeros(shape, np.uint8)
    for tri in fabric.grid.triangles:
        cv2.fillConvexPoly(mask, np.round(uv[tri] * 16).astype(np.int32), 1, cv2.LINE_8, 4)
    return mask.astype(bool)


def _lifted_fold(x, top):
    """Analytic deformed shape: the far (x > centre) half tilted up 60° about the middle."""
    out = x.copy()
    xc = np.median(x[:, 0])
    far = x[:, 0] > xc
    d = x[far, 0] - xc
    out[far, 0] = xc + d * np.cos(np.pi / 3)
    out[far, 2] = x[far, 2] + d * np.sin(np.pi / 3)
    return out


@pytest.mark.parametrize("shape_fn", [None, _lifted_fold], ids=["flat", "half_lifted"])
def test_rendered_cloth_matches_its_particles(shape_fn):
    fabric, x, X_WC, cam_cfg, color, depth = _render_setup(shape_fn)
    seen = _cloth_mask(color)
    expected = _projected_mask(fabric, x, X_WC, cam_cfg, seen.shape)
    iou = (seen & expected).sum() / (seen | expected).sum()
    assert expected.sum() > 1000
    assert iou >= 0.9, iou
    # Depth at the cloth centre particle = its top surface's distance along the optical axis.
    centre = fabric.grid.index(fabric.grid.nx // 2, fabric.grid.ny // 2)
    u, v, _ = project_points(x[centre:centre + 1], X_WC, cam_cfg)[0]
    top = x[centre] + np.array([0, 0, 0.5 * fabric.config.thickness])
    true = project_points(top[None], X_WC, cam_cfg)[0, 2]
    assert depth[int(round(v)), int(round(u))] == pytest.approx(true, abs=0.01)
