"""Fold plan: the paper's decision model, the second fold, and convex polygonal cloth."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drake_fold.decision.corners import camera_pose_from_rpy, label_corners_world
from drake_fold.decision.fold_plan import (
    choose_refold_corners,
    corner_set_distance,
    corner_set_shape_distance,
    folded_corners,
    folded_outline,
    line_angle,
    plan_fold,
    second_fold_plan,
)

X_WC = camera_pose_from_rpy([0.635, 0.0, 1.5], [180.0, 0.0, 90.0])
LABELS = ("BR", "BL", "TL", "TR")
IDX = {k: i for i, k in enumerate(LABELS)}


def rectangle(center=(0.635, 0.0), size=(0.3, 0.5), yaw=0.0, z=0.2) -> np.ndarray:
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = np.cos(yaw), np.sin(yaw)
    xy = local @ np.array([[c, s], [-s, c]]) + np.asarray(center)
    return np.column_stack([xy, np.full(4, z)])


def labelled(P: np.ndarray) -> np.ndarray:
    return P[label_corners_world(P, X_WC)]


# (human corner, the edge the hand line lies along) → (robot start, robot end, human end).
# Written from the paper (Fig. 3) and the original's table (seed-system-facts.md §4.3), not
# computed by the code under test.
EXPECTED = {
    ("BR", "BL"): ("BL", "TL", "TR"), ("BR", "TR"): ("TR", "TL", "BL"),
    ("BL", "BR"): ("BR", "TR", "TL"), ("BL", "TL"): ("TL", "TR", "BR"),
    ("TL", "TR"): ("TR", "BR", "BL"), ("TL", "BL"): ("BL", "BR", "TR"),
    ("TR", "TL"): ("TL", "BL", "BR"), ("TR", "BR"): ("BR", "BL", "TL"),
}


@pytest.mark.parametrize("yaw_deg", [-30, -20, -10, 0, 10, 20, 30])
@pytest.mark.parametrize("human,along", sorted(EXPECTED))
@pytest.mark.parametrize("sign,offset_deg", [(1, 0), (-1, 0), (1, 25), (-1, -25)])
def test_decision_table(yaw_deg, human, along, sign, offset_deg):
    C = labelled(rectangle(yaw=np.deg2rad(yaw_deg)))
    edge = (C[IDX[along]] - C[IDX[human]])[:2]
    a = np.deg2rad(offset_deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    h = sign * rot @ edge
    hand_line = np.array([h[0], h[1], -0.05])  # the forearm also points a little down
    plan = plan_fold(C, IDX[human], hand_line)
    robot, robot_end, human_end = EXPECTED[(human, along)]
    assert (plan.human_corner_label, plan.robot_start_label) == (human, robot)
    assert (plan.robot_end_label, plan.human_end_label) == (robot_end, human_end)
    np.testing.assert_allclose(plan.robot_start_W, C[IDX[robot]], atol=1e-12)
    np.testing.assert_allclose(plan.robot_end_W, C[IDX[robot_end]], atol=1e-9)
    np.testing.assert_allclose(plan.human_end_W, C[IDX[human_end]], atol=1e-9)
    # The fold moves the held edge towards the opposite one, half-way across.
    unit = (C[IDX[robot_end]] - C[IDX[robot]]) / np.linalg.norm(C[IDX[robot_end]] - C[IDX[robot]])
    np.testing.assert_allclose(plan.fold_axis_W, unit, atol=1e-9)
    np.testing.assert_allclose(plan.fold_line_W.mean(axis=0), C.mean(axis=0), atol=1e-9)
    assert plan.held_edge_length == pytest.approx(np.linalg.norm(edge))
    assert plan.hand_edge_angle == pytest.approx(abs(a), abs=1e-9)


def test_paper_figure_3_example():
    # Operator grabs BL, hand closer to the BL-BR line: robot BR → TR, fold bottom → top.
    C = labelled(rectangle())
    plan = plan_fold(C, IDX["BL"], C[IDX["BR"]] - C[IDX["BL"]] + [0.0, 0.05, 0.0])
    assert (plan.robot_start_label, plan.robot_end_label, plan.human_end_label) == (
        "BR", "TR", "TL")
    assert plan.fold_axis_W[0] == pytest.approx(1.0)  # bottom (robot side) → top


def test_second_fold_from_geometry_and_from_detection():
    C = labelled(rectangle())
    plan1 = plan_fold(C, IDX["TL"], np.array([0.0, -1.0, 0.0]))  # TL-TR edge folds to the robot
    F = folded_corners(plan1, X_WC)
    np.testing.assert_allclose(F[:, :2], [[0.485, -0.25], [0.485, 0.25], [0.635, 0.25],
                                          [0.635, -0.25]], atol=1e-9)
    plan2 = second_fold_plan(plan1, X_WC, IDX["TR"], np.array([-1.0, 0.0, 0.0]))
    assert (plan2.robot_start_label, plan2.robot_end_label, plan2.human_end_label) == (
        "BR", "BL", "TL")
    assert plan2.held_edge_length == pytest.approx(0.15)
    np.testing.assert_allclose(plan2.fold_line_W[:, 1], [0.0, 0.0], atol=1e-9)
    # Camera corners: re-detected and consistent → used; unchanged → geometry; far off → geometry.
    noisy = F + np.random.default_rng(1).normal(0.0, 0.01, F.shape)
    used, why = choose_refold_corners(noisy, F, C, 0.06)
    assert used is noisy and "re-detected" in why
    used, why = choose_refold_corners(C, F, C, 0.06)
    assert used is F and "unchanged" in why
    used, why = choose_refold_corners(F + [0.2, 0.0, 0.0], F, C, 0.06)
    assert used is F and "differ" in why
    # The cloth slid 12 cm: a detection of the predicted shape there is believed (max_slide),
    # unless its shape is wrong or it lies farther than max_slide.
    slid = F + [0.0, -0.12, 0.0] + np.random.default_rng(2).normal(0.0, 0.005, F.shape)
    used, why = choose_refold_corners(slid, F, C, 0.06, max_slide=0.25)
    assert used is slid and "slid" in why
    assert choose_refold_corners(slid, F, C, 0.06)[0] is F  # max_slide 0: never
    bent = slid.copy()
    bent[0, :2] += [0.08, -0.05]
    used, why = choose_refold_corners(bent, F, C, 0.06, max_slide=0.25)
    assert used is F and "shape" in why
    used, _ = choose_refold_corners(F + [0.0, -0.3, 0.0], F, C, 0.06, max_slide=0.25)
    assert used is F
    assert corner_set_shape_distance(np.roll(F, 2, axis=0) + [0.1, 0.2, 0.0], F) == \
        pytest.approx(0.0, abs=1e-12)
    assert choose_refold_corners(None, F, C, 0.06)[0] is F
    assert corner_set_distance(F, np.roll(F, 1, axis=0)) == pytest.approx(0.0)


def test_bad_input():
    C = labelled(rectangle())
    with pytest.raises(ValueError, match="direction"):
        plan_fold(C, 0, np.array([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="direction"):
        plan_fold(C, 0, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="range"):
        plan_fold(C, 4, np.array([1.0, 0.0, 0.0]))
    assert line_angle(np.array([1.0, 0.0]), np.array([-1.0, 0.0])) == pytest.approx(0.0)


@settings(max_examples=300, derandomize=True, deadline=None)
@given(cx=st.floats(0.4, 0.9), cy=st.floats(-0.3, 0.3), w=st.floats(0.05, 0.8),
       h=st.floats(0.05, 0.8), yaw=st.floats(-np.pi, np.pi), grabbed=st.integers(0, 3),
       hand_angle=st.floats(-np.pi, np.pi))
def test_robot_start_is_always_adjacent_to_the_human_corner(cx, cy, w, h, yaw, grabbed,
                                                            hand_angle):
    C = labelled(rectangle(center=(cx, cy), size=(w, h), yaw=yaw))
    plan = plan_fold(C, grabbed, np.array([np.cos(hand_angle), np.sin(hand_angle), 0.0]))
    r = LABELS.index(plan.robot_start_label)
    assert (r - grabbed) % 4 in (1, 3)  # adjacent, never diagonal, never the same
    assert plan.robot_end_label == LABELS[(grabbed + 2) % 4]  # diagonal to the human's start
    assert plan.human_end_label not in (plan.human_corner_label, plan.robot_start_label,
                                        plan.robot_end_label)
    assert plan.hand_edge_angle <= plan.other_edge_angle + 1e-12
    held = plan.robot_start_W - plan.human_corner_W
    assert abs(held @ plan.fold_axis_W) < 1e-9 and np.linalg.norm(plan.fold_axis_W) == (
        pytest.approx(1.0))
    assert (C.mean(axis=0) - plan.human_corner_W) @ plan.fold_axis_W > 0.0


@settings(max_examples=200, derandomize=True, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 8), grabbed=st.integers(0, 7),
       hand_angle=st.floats(-np.pi, np.pi))
def test_convex_polygon_cloth(seed, n, grabbed, hand_angle):
    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    ang = ang[np.diff(np.r_[ang, ang[0] + 2 * np.pi]) > 0.2]
    if len(ang) < 3:
        return
    r = rng.uniform(0.15, 0.3, len(ang))
    P = np.column_stack([0.6 + r * np.cos(ang), r * np.sin(ang), np.full(len(ang), 0.2)])
    from drake_fold.decision.corners import is_convex
    if not is_convex(P[:, :2]):
        return
    P = labelled(P)
    g = grabbed % len(P)
    plan = plan_fold(P, g, np.array([np.cos(hand_angle), np.sin(hand_angle), 0.0]))
    k = plan.labels.index(plan.robot_start_label)
    assert (k - g) % len(P) in (1, len(P) - 1)
    # End points are the mirror images of the start corners in the fold line.
    for start, end in ((plan.human_corner_W, plan.human_end_W),
                       (plan.robot_start_W, plan.robot_end_W)):
        mid = 0.5 * (start + end)
        assert (mid - plan.human_corner_W) @ plan.fold_axis_W == pytest.approx(plan.fold_depth)
    assert len(folded_outline(plan)) >= 3


@pytest.mark.parametrize("yaw_deg,human,hand", list(itertools.product(
    [-30, 0, 30], ["TL", "TR"], [(1.0, 0.0), (0.0, 1.0)])))
def test_two_folds_leave_a_quarter(yaw_deg, human, hand):
    C = labelled(rectangle(yaw=np.deg2rad(yaw_deg)))
    area = 0.3 * 0.5
    plan1 = plan_fold(C, IDX[human], np.array([*hand, 0.0]))
    F = folded_corners(plan1, X_WC)
    from drake_fold.decision.corners import signed_area
    assert abs(signed_area(F[:, :2])) == pytest.approx(area / 2)
    plan2 = plan_fold(F, IDX[human], np.array([hand[1], hand[0], 0.0]))
    F2 = folded_corners(plan2, X_WC)
    assert abs(signed_area(F2[:, :2])) == pytest.approx(area / 4)
