"""Camera calibration: intrinsics from chessboard views and X_WC from a board at a known pose.

Board frame B: origin at the first inner corner OpenCV reports, x along the board's rows (the
``columns`` direction of the pattern), y along its columns, z out of the board's back (OpenCV's
object-point convention), corners at ``(i·s, j·s, 0)`` with square size s [m].
The Kinect frame C is SDK camera space, i.e. OpenCV's camera frame turned 180° about z
(X_C = −x_cv, Y_C = −y_cv, Z_C = z_cv).
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_fold.perception.fabric_finder import Intrinsics

#: Pose of OpenCV's camera frame in the Kinect camera frame C (a half turn about z).
X_C_CV = RigidTransform(RotationMatrix.MakeZRotation(np.pi), np.zeros(3))


@dataclasses.dataclass
class CalibrationResult:
    """Intrinsics, RMS reprojection error [px] and the number of views used."""

    intrinsics: Intrinsics
    rms_reprojection_px: float
    views: int
    image_size: tuple[int, int]


def board_points(pattern: tuple[int, int], square: float) -> np.ndarray:
    """Object points (N, 3) [m] of a board with ``pattern`` = (columns, rows) inner corners."""
    cols, rows = pattern
    pts = np.zeros((cols * rows, 3), np.float32)
    pts[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    return pts


def find_board(image: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner-corner pixels (N, 2) of a chessboard, or None if not found."""
    if image.ndim == 3:
        gray = cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2GRAY)
    else:
        gray = image if image.dtype == np.uint8 else cv2.normalize(
            image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    ok, corners = cv2.findChessboardCorners(gray, pattern)
    if not ok:
        return None
    corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3))
    return corners.reshape(-1, 2)


def calibrate_intrinsics(images: list[np.ndarray], pattern: tuple[int, int] = (7, 5),
                         square: float = 0.03) -> CalibrationResult:
    """Pinhole + (k1, k2, p1, p2, k3) calibration from chessboard views.

    Raises:
        ValueError: fewer than 3 views with a detected board, or images of different sizes.
    """
    obj, img, size = [], [], None
    for im in images:
        s = im.shape[1], im.shape[0]
        if size is not None and s != size:
            raise ValueError("all calibration images must have the same size")
        size = s
        c = find_board(im, pattern)
        if c is not None:
            obj.append(board_points(pattern, square))
            img.append(c.astype(np.float32).reshape(-1, 1, 2))
    if len(obj) < 3:
        raise ValueError(f"need ≥ 3 views with a {pattern[0]}×{pattern[1]} board, found {len(obj)}")
    rms, K, dist, _, _ = cv2.calibrateCamera(obj, img, size, None, None)
    return CalibrationResult(Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2],
                                        tuple(np.ravel(dist)[:5].tolist())),
                             float(rms), len(obj), size)


def camera_pose_from_board(corners_px: np.ndarray, pattern: tuple[int, int], square: float,
                           X_WB: RigidTransform, intrinsics: Intrinsics) -> tuple[RigidTransform,
                                                                                  float]:
    """X_WC of the Kinect from a board at the known pose X_WB.

    Returns:
        (X_WC, RMS reprojection error [px]).
    """
    obj = board_points(pattern, square)
    px = np.asarray(corners_px, np.float64).reshape(-1, 1, 2)
    K, dist = intrinsics.matrix(), np.array(intrinsics.distortion, float)
    ok, rvec, tvec = cv2.solvePnP(obj, px, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise ValueError("solvePnP failed")
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj - px) ** 2, axis=-1))))
    R_cvB, _ = cv2.Rodrigues(rvec)
    X_CvB = RigidTransform(RotationMatrix(R_cvB), tvec.ravel())
    X_WC = X_WB.multiply(X_CvB.inverse()).multiply(X_C_CV.inverse())
    return X_WC, rms
