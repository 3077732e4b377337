"""Pure operator core: minimum-jerk profiles, fold geometry, body synthesis."""

from __future__ import annotations

import numpy as np
import pytest

from drake_fold.kinect_bodies import JointType as J
from drake_fold.sim.operator.body import FOREARM, UPPER_ARM, synthesize_body
from drake_fold.sim.operator.core import (
    Hesitation,
    choose_fold,
    held_edge_neighbour,
    min_jerk,
    min_jerk_velocity,
    plan_fold,
    progress_with_pause,
)

# [BR, BL, TL, TR] of the default cloth as some cyclic order (x 0.485..0.785, y ±0.25).
CORNERS = np.array([[0.485, 0.25, 0.2], [0.485, -0.25, 0.2], [0.785, -0.25, 0.2],
                    [0.785, 0.25, 0.2]])
OPERATOR_XY = np.array([1.35, 0.0])


def test_min_jerk_profile():
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == pytest.approx(1.0)
    assert min_jerk(0.5) == pytest.approx(0.5)
    tau = np.linspace(0, 1, 101)
    assert np.all(np.diff(min_jerk(tau)) >= 0)
    assert min_jerk_velocity(0.0) == 0.0 and min_jerk_velocity(1.0) == 0.0
    assert min_jerk_velocity(0.5) == pytest.approx(1.875)  # peak speed 1.875 x mean
    assert min_jerk(-1.0) == 0.0 and min_jerk(2.0) == 1.0


def test_progress_with_pause_stops_then_finishes():
    pause = Hesitation(at=0.4, duration=0.5)
    T = 2.0
    assert progress_with_pause(0.8, T, pause) == pytest.approx(0.4)
    assert progress_with_pause(1.0, T, pause) == pytest.approx(0.4)  # paused
    assert progress_with_pause(T + 0.5, T, pause) == pytest.approx(1.0)
    s = [progress_with_pause(t, T, pause) for t in np.linspace(0, T + 0.5, 200)]
    assert np.all(np.diff(s) >= -1e-12)


def test_plan_fold_geometry():
    p = plan_fold(CORNERS, human=3, robot=0)  # held edge along x at y=+0.25
    assert p.human_target == 2 and p.robot_target == 1
    np.testing.assert_allclose(p.hand_line, [-1.0, 0.0, 0.0])
    doubled = p.doubled_outline()
    np.testing.assert_allclose(doubled[:, 1], [-0.25, -0.25, 0.0, 0.0])
    with pytest.raises(ValueError, match="neighbour"):
        plan_fold(CORNERS, human=3, robot=1)


def test_held_edge_is_the_one_the_hand_points_along():
    assert held_edge_neighbour(CORNERS, 3, np.array([-1.0, 0.1])) == 0
    assert held_edge_neighbour(CORNERS, 3, np.array([0.2, -1.0])) == 2
    # Signed: pointing away from the edge does not pick it.
    assert held_edge_neighbour(CORNERS, 3, np.array([1.0, -0.3])) == 2


@pytest.mark.parametrize("direction,axis", [("along_x", 0), ("along_y", 1)])
def test_choose_fold_direction(direction, axis):
    for seed in range(6):
        p = choose_fold(CORNERS, np.random.default_rng(seed), OPERATOR_XY, direction=direction)
        edge = p.outline[p.robot] - p.outline[p.human]
        assert abs(edge[axis]) > 0.2 and abs(edge[1 - axis]) < 1e-9
        assert p.outline[p.human][0] == pytest.approx(0.785)  # a corner near the person


def test_choose_fold_second_is_perpendicular():
    p1 = choose_fold(CORNERS, np.random.default_rng(0), OPERATOR_XY, direction="along_x")
    p2 = choose_fold(p1.doubled_outline(), np.random.default_rng(1), OPERATOR_XY,
                     perpendicular_to=p1.hand_line)
    assert abs(p2.hand_line @ p1.hand_line) < 1e-9
    assert np.linalg.norm(p2.p_A - p2.p_D) == pytest.approx(0.3)


def test_choose_fold_random_covers_both_near_corners_and_edges():
    seen = {(p.human, p.robot) for p in
            (choose_fold(CORNERS, np.random.default_rng(s), OPERATOR_XY) for s in range(40))}
    assert seen == {(2, 1), (2, 3), (3, 0), (3, 2)}


def test_body_is_plausible_and_hand_line_matches():
    feet, H = np.array([1.35, 0.0, -0.70]), 1.75
    for g, u in ((np.array([0.79, 0.24, 0.2]), np.array([-1.0, 0.0, 0.0])),
                 (np.array([0.79, 0.24, 0.2]), np.array([0.0, -1.0, 0.0])),
                 (np.array([0.50, -0.25, 0.35]), np.array([0.0, 1.0, 0.0]))):
        P = synthesize_body(g, u, feet, H)
        assert P.shape == (25, 3) and np.all(np.isfinite(P))
        h = P[J.HandRight] - P[J.WristRight]
        assert h[:2] @ u[:2] / np.linalg.norm(h[:2]) > 0.99
        assert np.linalg.norm(P[J.ElbowRight] - P[J.ShoulderRight]) == pytest.approx(
            UPPER_ARM * H, rel=1e-6)
        assert np.linalg.norm(P[J.WristRight] - P[J.ElbowRight]) == pytest.approx(
            FOREARM * H, rel=1e-3)
        assert np.linalg.norm(P[J.HandTipRight] - (g + 0.02 * u + [0, 0, 0.01])) < 1e-6
        assert P[J.Head, 2] > P[J.ShoulderLeft, 2] and P[J.Head, 2] > P[J.SpineBase, 2]
        assert P[J.FootLeft, 2] < P[J.KneeLeft, 2] < P[J.HipLeft, 2]
        # Right arm on the person's right (+y when facing -x), left hand hangs on the left.
        assert P[J.ShoulderRight, 1] > P[J.ShoulderLeft, 1]
        assert P[J.HandLeft, 1] < 0.0
