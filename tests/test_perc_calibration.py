"""Calibration: the real colour boards reproduce the stored intrinsics; X_WC from a board."""

from __future__ import annotations

import json

import cv2
import numpy as np
from conftest import shared_data
from pydrake.math import RigidTransform, RollPitchYaw

from drake_fold.cli import main
from drake_fold.perception.calibration import (
    X_C_CV,
    board_points,
    calibrate_intrinsics,
    camera_pose_from_board,
)
from drake_fold.perception.fabric_finder import Intrinsics, load_intrinsics


def test_real_colour_boards_reproduce_stored_intrinsics():
    folder = shared_data("seed_cell/calibration_color")
    stored = load_intrinsics(shared_data("seed_cell/color_intrinsics.json"))
    images = [cv2.imread(str(p)) for p in sorted(folder.glob("*.png"))]
    res = calibrate_intrinsics(images, (7, 5), 0.03)
    k = res.intrinsics
    print(f"\ncalibration: fx {k.fx:.2f} (stored {stored.fx:.2f}, {100 * (k.fx / stored.fx - 1):+.2f}%)"
          f" fy {k.fy:.2f} (stored {stored.fy:.2f}, {100 * (k.fy / stored.fy - 1):+.2f}%) "
          f"cx {k.cx:.1f} cy {k.cy:.1f} rms {res.rms_reprojection_px:.3f} px, {res.views} views")
    assert res.views == 4
    assert abs(k.fx / stored.fx - 1) < 0.01 and abs(k.fy / stored.fy - 1) < 0.01
    assert res.rms_reprojection_px <= 0.5


def test_camera_pose_from_board_at_known_pose():
    K = Intrinsics(1046.3, 1046.7, 959.7, 524.2)
    X_WB = RigidTransform(RollPitchYaw(0.0, 0.0, 0.3), [0.5, -0.1, 0.2])
    X_WC = RigidTransform(RollPitchYaw(np.deg2rad([160.0, 5.0, 90.0])), [0.7, 0.05, 1.4])
    X_CvB = X_C_CV.inverse().multiply(X_WC.inverse()).multiply(X_WB)
    obj = board_points((7, 5), 0.03)
    rvec, _ = cv2.Rodrigues(X_CvB.rotation().matrix())
    px, _ = cv2.projectPoints(obj, rvec, X_CvB.translation(), K.matrix(), np.zeros(5))
    px = px.reshape(-1, 2) + np.random.default_rng(0).normal(0, 0.2, (35, 2))
    est, rms = camera_pose_from_board(px, (7, 5), 0.03, X_WB, K)
    assert np.linalg.norm(est.translation() - X_WC.translation()) < 0.01
    R_err = est.rotation().inverse().multiply(X_WC.rotation()).ToAngleAxis().angle()
    assert np.degrees(R_err) < 0.5
    assert rms < 0.5


def test_cli_errors_and_json(tmp_path, capsys):
    assert main(["calibrate"]) == 2
    p = tmp_path / "blank.png"
    cv2.imwrite(str(p), np.full((100, 100, 3), 128, np.uint8))
    assert main(["calibrate", str(p), str(p), str(p)]) == 1
    (tmp_path / "k.json").write_text(json.dumps({"fx": 1, "fy": 1, "cx": 0, "cy": 0}))
    assert main(["calibrate", "--intrinsics", str(tmp_path / "k.json"), "--pose-image",
                 str(p)]) == 1
