"""Corner labelling: the paper's BR/BL/TL/TR rule for an overhead and a tilted sensor."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_fold.decision.corners import (
    CORNER_LABELS,
    camera_pose_from_rpy,
    cloth_corner_problem,
    convex_hull_xy,
    corner_labels,
    is_convex,
    label_corners_camera,
    label_corners_world,
    signed_area,
)

X_WC_DEFAULT = camera_pose_from_rpy([0.635, 0.0, 1.5], [180.0, 0.0, 90.0])


def rectangle(center=(0.635, 0.0), size=(0.3, 0.5), yaw=0.0, z=0.2) -> np.ndarray:
    """Corners of a size[0] (along x at yaw 0) × size[1] rectangle, counter-clockwise."""
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = np.cos(yaw), np.sin(yaw)
    xy = local @ np.array([[c, s], [-s, c]]) + np.asarray(center)
    return np.column_stack([xy, np.full(4, z)])


def test_camera_pose_matches_drake_rpy():
    X = RigidTransform(RollPitchYaw(np.deg2rad([180.0, 0.0, 90.0])), [0.635, 0.0, 1.5])
    np.testing.assert_allclose(X_WC_DEFAULT, X.GetAsMatrix4(), atol=1e-12)
    np.testing.assert_allclose(label_corners_world(rectangle(), X), label_corners_world(
        rectangle(), X_WC_DEFAULT))


def test_default_overhead_camera_labels():
    # C X = W +y (sensor's left), C Y = W +x (image up, towards the person), C Z = −W z.
    P = label_corners_world(rectangle(), X_WC_DEFAULT)
    got = rectangle()[P]
    np.testing.assert_allclose(got[:, :2], [[0.485, -0.25], [0.485, 0.25], [0.785, 0.25],
                                            [0.785, -0.25]], atol=1e-12)


@pytest.mark.parametrize("yaw_deg", [-30, -20, -10, 0, 10, 20, 30])
def test_labels_follow_the_cloth_under_rotation(yaw_deg):
    P0 = rectangle()
    P = rectangle(yaw=np.deg2rad(yaw_deg))
    perm0 = label_corners_world(P0, X_WC_DEFAULT)
    perm = label_corners_world(P, X_WC_DEFAULT)
    np.testing.assert_array_equal(perm, perm0)  # same physical corner keeps its label


def test_labels_independent_of_input_order():
    P = rectangle(yaw=0.3)
    expected = P[label_corners_world(P, X_WC_DEFAULT)]
    rng = np.random.default_rng(0)
    for _ in range(10):
        Q = P[rng.permutation(4)]
        np.testing.assert_allclose(Q[label_corners_world(Q, X_WC_DEFAULT)], expected)


def original_depth_rule(p_C: np.ndarray) -> np.ndarray:
    """The original's arrange(): sort by depth; nearest two: smaller x is BR; far: smaller x TR."""
    idx = np.argsort(p_C[:, 2])
    near, far = idx[:2], idx[2:]
    br, bl = sorted(near, key=lambda i: p_C[i, 0])
    tr, tl = sorted(far, key=lambda i: p_C[i, 0])
    return np.array([br, bl, tl, tr])


def test_tilted_camera_agrees_with_the_original_depth_rule():
    # A sensor behind the robot, 1.2 m up, pitched 50° down, looking along +W x.
    c, s = np.cos(np.deg2rad(50)), np.sin(np.deg2rad(50))
    x_C, z_C = np.array([0.0, 1.0, 0.0]), np.array([c, 0.0, -s])  # X_C: the sensor's left
    X_WC = RigidTransform(RotationMatrix(np.column_stack([x_C, np.cross(z_C, x_C), z_C])),
                          [-0.3, 0.0, 1.2])
    rng = np.random.default_rng(3)
    for _ in range(200):
        P = rectangle(center=(0.6 + 0.1 * rng.uniform(-1, 1), 0.1 * rng.uniform(-1, 1)),
                      size=(rng.uniform(0.2, 0.4), rng.uniform(0.4, 0.6)),
                      yaw=np.deg2rad(rng.uniform(-25, 25)))
        p_C = X_WC.inverse().multiply(P.T).T
        np.testing.assert_array_equal(label_corners_world(P, X_WC), original_depth_rule(p_C))


def test_clockwise_from_the_sensor():
    p_C = np.array([[-0.2, -0.1, 1.0], [0.2, -0.1, 1.0], [0.2, 0.1, 1.0], [-0.2, 0.1, 1.0]])
    perm = label_corners_camera(p_C)
    np.testing.assert_array_equal(perm, [0, 1, 2, 3])  # BR is at −X_C (sensor's right), low Y
    # Positive turn about +Z_C = clockwise for a viewer looking along +Z_C.
    assert signed_area(p_C[perm, :2]) > 0


def test_bad_input_raises():
    with pytest.raises(ValueError, match="finite"):
        label_corners_camera(np.array([[0, 0, 1.0], [1, 0, 1], [1, 1, np.nan], [0, 1, 1]]))
    with pytest.raises(ValueError, match="front"):
        label_corners_camera(np.array([[0, 0, -1.0], [1, 0, 1], [1, 1, 1], [0, 1, 1]]))
    with pytest.raises(ValueError, match="convex"):
        label_corners_camera(np.array([[0, 0, 1.0], [1, 0, 1], [0.2, 0.2, 1], [0, 1, 1]]))


def test_cloth_corner_problem():
    assert cloth_corner_problem(rectangle()) is None
    assert "finite" in cloth_corner_problem(np.full((4, 3), np.nan))
    tilted = rectangle()
    tilted[0, 2] += 0.2
    assert "flat" in cloth_corner_problem(tilted)
    dart = np.array([[0, 0, 0.2], [0.4, 0, 0.2], [0.1, 0.1, 0.2], [0, 0.4, 0.2]])
    assert "convex" in cloth_corner_problem(dart)
    assert "long" in cloth_corner_problem(rectangle(size=(0.01, 0.5)))
    assert "shape" in cloth_corner_problem(np.zeros((2, 3)))


def test_polygon_helpers():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    assert signed_area(sq) == pytest.approx(1.0)
    assert is_convex(sq) and is_convex(sq[::-1])
    assert not is_convex(np.array([[0, 0], [1, 0], [0.2, 0.2], [0, 1.0]]))
    pts = np.vstack([sq, [[0.5, 0.5], [0.5, 0.0]]])
    assert sorted(convex_hull_xy(pts).tolist()) == [0, 1, 2, 3]
    assert corner_labels(4) == CORNER_LABELS
    assert corner_labels(5) == ("P0", "P1", "P2", "P3", "P4")
