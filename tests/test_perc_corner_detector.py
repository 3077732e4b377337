"""ClothCornerDetector: pure detection on synthetic RGB-D renders (accepted, labelled, rejected
bad hulls and occluded edges) and the system's hold-last-valid behaviour."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_fold.decision.corners import label_corners_world
from drake_fold.perception.corner_detector import (
    ClothCornerDetector,
    CornerDetectorParams,
    corner_set_error,
    detect_cloth_corners,
)
from drake_fold.perception.fabric_finder import Intrinsics

K = Intrinsics(265.0, 265.0, 239.875, 134.875)  # the sim camera at scale 0.25 (480 × 270)
X_WC = RigidTransform(RollPitchYaw(np.deg2rad([180.0, 0.0, 90.0])), [0.52, 0.0, 1.5])
TABLE = 0.20
PARAMS = CornerDetectorParams((0.3, 0.5), TABLE)
DENIM, TABLE_RGB, SKIN = (40, 70, 140), (140, 107, 76), (230, 150, 140)


def _project(p_W):
    X_CW = X_WC.inverse()
    p_C = np.array([X_CW.multiply(p) for p in p_W])
    return np.column_stack([K.fx * -p_C[:, 0] / p_C[:, 2] + K.cx,
                            K.fy * -p_C[:, 1] / p_C[:, 2] + K.cy]), p_C[:, 2]


def _render(corners_W, blobs=(), rng=None):
    """RGBA + depth of a flat cloth on the table; ``blobs``: (centre_W, radius [m], height [m],
    rgb) discs of an occluder ``height`` above the table, drawn over the cloth."""
    h, w = 270, 480
    color = np.zeros((h, w, 4), np.uint8)
    color[..., :3], color[..., 3] = TABLE_RGB, 255
    uu, vv = np.meshgrid(np.arange(w), np.arange(h))
    rays = np.stack([-(uu - K.cx) / K.fx, -(vv - K.cy) / K.fy, np.ones((h, w))], -1)
    R, p0 = X_WC.rotation().matrix(), X_WC.translation()
    depth = (TABLE - p0[2]) / (rays @ R[2])
    uv, _ = _project(corners_W)
    cv2.fillPoly(color, [np.round(uv * 16).astype(np.int32)], (*DENIM, 255), cv2.LINE_8, shift=4)
    for centre, radius, height, rgb in blobs:
        c = np.array(centre, float)
        c[2] = TABLE + height
        uv_c, z = _project([c])
        r_px = K.fx * radius / z[0]
        disc = (uu - uv_c[0, 0]) ** 2 + (vv - uv_c[0, 1]) ** 2 <= r_px**2
        color[disc, :3] = rgb
        depth[disc] = z[0]
    if rng is not None:
        depth = depth + rng.normal(0.0, 0.001, depth.shape)
    return color, depth.astype(np.float32)


def _cloth(size=(0.3, 0.5), centre=(0.52, 0.0), yaw_deg=0.0):
    a = np.deg2rad(yaw_deg)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    half = 0.5 * np.array([[size[0], -size[1]], [size[0], size[1]], [-size[0], size[1]],
                           [-size[0], -size[1]]])
    return np.column_stack([half @ R.T + centre, np.full(4, TABLE)])


@pytest.mark.parametrize("size, yaw", [((0.3, 0.5), 0.0), ((0.3, 0.5), 9.0),
                                       ((0.15, 0.5), -5.0), ((0.3, 0.25), 4.0)])
def test_full_and_once_folded_cloth_accepted_within_1cm_in_label_order(size, yaw):
    true = _cloth(size, yaw_deg=yaw)
    color, depth = _render(true, rng=np.random.default_rng(1))
    det = detect_cloth_corners(color, depth, K, X_WC, PARAMS)
    assert det.corners_W is not None, det.reason
    assert corner_set_error(det.corners_W, true) < 0.01
    # Label order: the TaskManager's rule on the true corners gives the same sequence.
    expected = true[label_corners_world(true, X_WC.GetAsMatrix4())]
    assert np.max(np.linalg.norm(det.corners_W - expected, axis=1)) < 0.01
    assert sorted(det.shape) == sorted(size)


def test_hand_on_a_corner_makes_a_bad_hull_that_is_rejected():
    true = _cloth()
    # A skin-coloured hand over an edge is not cloth and leaves the hull alone ...
    color, depth = _render(true, blobs=[((0.67, 0.0, 0), 0.03, 0.02, SKIN)])
    det = detect_cloth_corners(color, depth, K, X_WC, PARAMS)
    assert det.corners_W is not None and corner_set_error(det.corners_W, true) < 0.01
    # ... over a corner it hides the corner: the cut hull is 3 cm short, rejected ...
    color, depth = _render(true, blobs=[((0.67, -0.25, 0), 0.03, 0.02, SKIN)])
    assert "match no cloth shape" in detect_cloth_corners(color, depth, K, X_WC, PARAMS).reason
    # ... a denim sleeve (cloth-coloured, 2 cm above the table) beyond the corner stretches it.
    color, depth = _render(true, blobs=[((0.72, -0.31, 0), 0.035, 0.02, DENIM)])
    det = detect_cloth_corners(color, depth, K, X_WC, PARAMS)
    assert det.corners_W is None
    assert "match no cloth shape" in det.reason or "occluded" in det.reason, det.reason


def test_wrong_size_and_no_cloth_rejected_with_reasons():
    color, depth = _render(_cloth((0.4, 0.4)))
    det = detect_cloth_corners(color, depth, K, X_WC, PARAMS)
    assert det.corners_W is None and "match no cloth shape" in det.reason
    empty = np.zeros((270, 480, 4), np.uint8)
    empty[..., :3] = TABLE_RGB
    det = detect_cloth_corners(empty, depth, K, X_WC, PARAMS)
    assert det.corners_W is None and "no cloth" in det.reason


def test_occluder_along_an_edge_rejected():
    """Half the cloth hidden under a raised bar: the visible half looks like a folded cloth
    (0.3 × 0.25), but its new edge runs along the occluder, so it is rejected."""
    true = _cloth()
    color, depth = _render(true)
    hidden = _cloth((0.4, 0.3), centre=(0.52, 0.27))
    uv, z = _project(np.column_stack([hidden[:, :2], np.full(4, TABLE + 0.3)]))
    bar = np.zeros(depth.shape, np.uint8)
    cv2.fillPoly(bar, [np.round(uv).astype(np.int32)], 1)
    color[bar > 0, :3] = (250, 110, 10)
    depth[bar > 0] = float(z.mean())
    det = detect_cloth_corners(color, depth, K, X_WC, PARAMS)
    assert det.corners_W is None and "occluded" in det.reason, det.reason


def _images(color, depth):
    img = ImageRgba8U(color.shape[1], color.shape[0])
    img.mutable_data[:] = color
    dimg = ImageDepth32F(depth.shape[1], depth.shape[0])
    dimg.mutable_data[:] = depth[..., None]
    return AbstractValue.Make(img), AbstractValue.Make(dimg)


def test_system_outputs_nan_until_first_valid_then_holds_it():
    det = ClothCornerDetector(K, X_WC, PARAMS, period=0.5)
    ctx = det.CreateDefaultContext()
    out = det.GetOutputPort("cloth_corners_W")
    assert np.all(np.isnan(out.Eval(ctx)))
    assert det.GetOutputPort("corners_valid").Eval(ctx)[0] == 0.0

    def step(color, depth, t):
        c, d = _images(color, depth)
        det.GetInputPort("color_image").FixValue(ctx, c)
        det.GetInputPort("depth_image").FixValue(ctx, d)
        ctx.SetTime(t)
        values = det.EvalUniquePeriodicDiscreteUpdate(ctx)
        ctx.SetDiscreteState(values)

    bad = _render(_cloth((0.4, 0.4)))
    step(*bad, 0.0)
    assert np.all(np.isnan(out.Eval(ctx)))
    true = _cloth(yaw_deg=6.0)
    step(*_render(true), 0.5)
    held = np.array(out.Eval(ctx))
    assert corner_set_error(held.reshape(4, 3), true) < 0.01
    assert det.GetOutputPort("corners_valid").Eval(ctx)[0] == 1.0
    assert det.GetOutputPort("corners_time").Eval(ctx)[0] == pytest.approx(0.5)
    step(*bad, 1.0)  # rejected: the last valid corners stay, flagged not fresh
    np.testing.assert_array_equal(out.Eval(ctx), held)
    assert det.GetOutputPort("corners_valid").Eval(ctx)[0] == 0.0
    assert det.GetOutputPort("corners_time").Eval(ctx)[0] == pytest.approx(0.5)


def test_controller_reads_images_only_with_corners_from_camera():
    from drake_fold.config.validation import ConfigError
    from drake_fold.control.diagram import CAMERA_INPUTS, CONTROLLER_INPUTS, make_controller
    from drake_fold.control.presets import load_preset
    from drake_fold.scenario import load_scenario

    sc = load_scenario("two_folds_camera")
    preset = load_preset(sc.controller)
    diagram, parts = make_controller(sc, preset)
    names = [diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports())]
    assert names == list(CONTROLLER_INPUTS) + list(CAMERA_INPUTS)
    assert parts.corners is not None
    sc.task.corners_from = "layout"
    diagram, parts = make_controller(sc, preset)
    assert diagram.num_input_ports() == len(CONTROLLER_INPUTS) and parts.corners is None
    sc.task.corners_from, sc.camera.enabled = "camera", False
    with pytest.raises(ConfigError, match="task.corners_from"):
        make_controller(sc, preset)
