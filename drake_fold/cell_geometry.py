"""Cell geometry the controller and the simulation both read, computed from the Scenario alone
(no plant): the Kinect's and the table's poses in the world, the RGB-D camera's intrinsics."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.sensors import CameraInfo

from drake_fold.config.sensors import CameraConfig
from drake_fold.scenario import Scenario


def kinect_pose(scenario: Scenario) -> RigidTransform:
    """X_WC: the Kinect camera frame (SDK camera space) in the world, from the Scenario."""
    rpy = np.deg2rad(scenario.cell.kinect_rpy_deg)
    return RigidTransform(RollPitchYaw(rpy), np.asarray(scenario.cell.kinect_position, float))


def table_pose(scenario: Scenario) -> RigidTransform:
    """X_WT: the table top's surface centre in the world."""
    c = scenario.cell
    return RigidTransform([c.table_center_xy[0], c.table_center_xy[1], c.table_top_height])


def camera_info(camera: CameraConfig) -> CameraInfo:
    """Drake CameraInfo of the (scaled) image: size and intrinsics multiplied by ``scale``.

    The principal point maps pixel centres: c' = (c + 0.5)·s − 0.5.
    """
    s = float(camera.scale)
    w, h = max(1, round(camera.width * s)), max(1, round(camera.height * s))
    return CameraInfo(w, h, camera.fx * s, camera.fy * s, (camera.cx + 0.5) * s - 0.5,
                      (camera.cy + 0.5) * s - 0.5)
