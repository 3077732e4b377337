"""Fabric finder: real towel photo vs hand marks, synthetic RGB-D render of the cell."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_fold.cli import main
from drake_fold.perception.fabric_finder import (
    Intrinsics,
    find_fabric_corners,
    find_fabric_corners_world,
    label_corners,
)

DATA = Path(__file__).resolve().parent / "data" / "towels"
#: Yellow towel corners marked by hand on towels_1003x797.jpg [px], order BR, BL, TL, TR
#: (read off 8× zoomed crops of the full-resolution photo, divided by 4).
TOWEL_MARKS = np.array([[920.6, 763.0], [411.0, 753.0], [430.0, 55.0], [935.0, 59.0]])

KINECT = Intrinsics(1046.32, 1046.69, 959.75, 524.20)  # seed_cell color_intrinsics.json
X_WC = RigidTransform(RollPitchYaw(np.deg2rad([180.0, 0.0, 90.0])), [0.635, 0.0, 1.5])


def test_towel_photo_corners_within_2_percent_of_diagonal():
    image = cv2.imread(str(DATA / "towels_1003x797.jpg"))
    corners = find_fabric_corners(image, hue_range=(15, 35), min_saturation=80)
    err = np.linalg.norm(corners - TOWEL_MARKS, axis=1)
    diag = np.hypot(*image.shape[:2])
    print(f"\ntowel corner errors [px] {np.round(err, 1)}; 2% of diagonal = {0.02 * diag:.1f}")
    assert np.all(err < 0.02 * diag)


def look_at(p_W, target_W) -> RigidTransform:
    """Kinect pose at p_W looking at target_W (Z out, image-up Y towards world +x)."""
    z = np.subtract(target_W, p_W)
    z /= np.linalg.norm(z)
    y = np.array([1.0, 0.0, 0.0]) - z[0] * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), p_W)


def render_cloth(corners_W, X_WC, K: Intrinsics, size=(1080, 1920), table_z=0.20,
                 cloth_bgr=(90, 40, 20), table_bgr=(235, 235, 235), rng=None):
    """Pinhole render (fillPoly) of a flat cloth on a table plane; depth in metres."""
    h, w = size
    X_CW = X_WC.inverse()
    p_C = np.array([X_CW.multiply(p) for p in corners_W])
    uv = np.column_stack([K.fx * -p_C[:, 0] / p_C[:, 2] + K.cx, K.fy * -p_C[:, 1] / p_C[:, 2] + K.cy])
    color = np.full((h, w, 3), table_bgr, np.uint8)
    cv2.fillPoly(color, [np.round(uv * 16).astype(np.int32)], cloth_bgr, cv2.LINE_AA, shift=4)
    # Depth of the table plane z = table_z (the cloth lies on it): ray–plane intersection.
    uu, vv = np.meshgrid(np.arange(w), np.arange(h))
    rays_C = np.stack([-(uu - K.cx) / K.fx, -(vv - K.cy) / K.fy, np.ones_like(uu, float)], -1)
    R, p0 = X_WC.rotation().matrix(), X_WC.translation()
    dz = rays_C @ R[2]
    depth = (table_z - p0[2]) / dz
    if rng is not None:
        color = np.clip(color + rng.normal(0, 3, color.shape), 0, 255).astype(np.uint8)
        depth = depth + rng.normal(0, 0.002, depth.shape)
    return color, depth.astype(np.float32), uv


@pytest.mark.parametrize("yaw_deg, tilt_deg", [(0.0, 0.0), (12.0, 0.0), (-7.0, 25.0)])
def test_rendered_cell_world_corners_within_1cm(yaw_deg, tilt_deg):
    rng = np.random.default_rng(3)
    yaw = np.deg2rad(yaw_deg)
    Rz = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    half = np.array([[0.15, -0.25], [0.15, 0.25], [-0.15, 0.25], [-0.15, -0.25]])
    corners_W = np.column_stack([half @ Rz.T + [0.635, 0.0], np.full(4, 0.20)])
    X = X_WC if tilt_deg == 0 else look_at([0.635 + 1.3 * np.sin(np.deg2rad(tilt_deg)), 0.05,
                                            0.2 + 1.3 * np.cos(np.deg2rad(tilt_deg))],
                                           [0.635, 0.0, 0.2])
    color, depth, _ = render_cloth(corners_W, X, KINECT, rng=rng)
    det = find_fabric_corners_world(color, depth, KINECT, X)
    # Match by nearest true corner (labels are checked separately).
    err = [np.min(np.linalg.norm(corners_W - p, axis=1)) for p in det.corners_W]
    print(f"\nworld corner errors [mm] {np.round(np.array(err) * 1000, 1)}, edges "
          f"{np.round(det.edge_lengths, 4)}")
    assert max(err) < 0.01
    assert sorted(np.round(det.edge_lengths, 2)) == [0.3, 0.3, 0.5, 0.5]


def test_labels_follow_the_paper():
    # Image corners: bottom-right, top-left, bottom-left, top-right in arbitrary order.
    q = np.array([[100, 900], [120, 100], [900, 880], [880, 120]], float)
    np.testing.assert_allclose(label_corners(q), [[900, 880], [100, 900], [120, 100], [880, 120]])


def test_cli_prints_pixels_and_metres(tmp_path, capsys):
    half = np.array([[0.15, -0.25], [0.15, 0.25], [-0.15, 0.25], [-0.15, -0.25]])
    corners_W = np.column_stack([half + [0.635, 0.0], np.full(4, 0.20)])
    small = KINECT.scaled(0.5)
    color, depth, _ = render_cloth(corners_W, X_WC, small, size=(540, 960))
    cv2.imwrite(str(tmp_path / "c.png"), color)
    np.save(tmp_path / "d.npy", depth)
    (tmp_path / "k.json").write_text(json.dumps({"fx": small.fx, "fy": small.fy,
                                                 "cx": small.cx, "cy": small.cy}))
    assert main(["find-fabric", str(tmp_path / "c.png"), "--depth", str(tmp_path / "d.npy"),
                 "--intrinsics", str(tmp_path / "k.json")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out["corners_px"]) == ["BR", "BL", "TL", "TR"]
    assert 1.2 < out["corners_C"]["BR"][2] < 1.4
    assert main(["find-fabric", str(tmp_path / "nope.png")]) == 2


def test_no_cloth_is_a_clear_error():
    with pytest.raises(ValueError, match="no cloth"):
        find_fabric_corners(np.full((200, 200, 3), 200, np.uint8))
