"""Cloth layers in a fold along the cloth's long side (W y, 0.5 m).

The grasps lift the +y edge only 15 cm (less than the 25 cm flap; the operator lifts it 25 cm), so the
crease first forms ~7 cm from the middle and has to roll back while the flap is laid down. Real
cloth rolls its crease and the table holds the bottom layer; the model's 2.5 cm grid cannot
roll a hairpin crease, so the flap pushes the bottom layer over the table (docs/cloth_model.md,
Limits). The drag test documents that (strict xfail: it fails loudly once fixed); the second
test checks that the operator's fold-2 outline follows the cloth wherever it ended up.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_fold.scenario import Scenario
from drake_fold.sim.cloth.fabric import fabric_from_scenario
from drake_fold.sim.cloth.script import GraspPlan, ScriptedGrasps, hold
from drake_fold.sim.operator.core import FoldPlan, fold_path, min_jerk
from drake_fold.sim.operator.script import second_outline

INSET = 0.008  # pinch point inside the corner [m]
LIFT = 0.15  # the operator's least lift (lift_height; it lifts this 25 cm flap 0.25 m) [m]
T_FOLD = 5.2  # (0.48 m carry + 2 × lift) / 0.15 m/s, the operator's default pace [s]


def _long_side_plan(a: np.ndarray, d: np.ndarray, t0: float) -> GraspPlan:
    return GraspPlan(
        segments=[(0.0, t0, hold(a)),
                  (t0, t0 + T_FOLD, lambda s: fold_path(a, d, float(min_jerk(s)), LIFT, 0.0)),
                  (t0 + T_FOLD, t0 + T_FOLD + 3.0, hold(d))],
        closed=[(0.3, t0 + T_FOLD + 0.3)])


def _run_long_side_fold():
    sc = Scenario()
    builder = DiagramBuilder()
    fabric = builder.AddSystem(fabric_from_scenario(sc))
    z = sc.cell.table_top_height + 0.5 * sc.fabric.thickness
    # Robot (grasp 0): BL (0.37, 0.25) → BR (0.37, −0.25); operator (grasp 1): TL → TR.
    plans = []
    for x, sx in ((0.37, 1.0), (0.67, -1.0)):
        a = np.array([x + sx * INSET, 0.25 - INSET, z])
        d = np.array([x + sx * INSET, -0.25 + INSET, z + 0.01])
        plans.append(_long_side_plan(a, d, 0.5))
    grasps = builder.AddSystem(ScriptedGrasps(plans))
    builder.Connect(grasps.points_port, fabric.grasp_points_port)
    builder.Connect(grasps.closed_port, fabric.grasp_closed_port)
    sim = Simulator(builder.Build())
    ctx = fabric.GetMyContextFromRoot(sim.get_context())
    start = fabric.positions(ctx)[fabric.corner_indices].copy()
    drift = np.zeros(4)
    for t in np.arange(0.5, 8.01, 0.25):
        sim.AdvanceTo(t)
        c = fabric.positions(ctx)[fabric.corner_indices]
        drift = np.maximum(drift, np.linalg.norm((c - start)[:, :2], axis=1))
    return start, fabric.positions(ctx)[fabric.corner_indices].copy(), drift, fabric, ctx


@pytest.fixture(scope="module")
def long_side_fold():
    return _run_long_side_fold()


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known limit: the grid cannot roll a lying hairpin "
                   "crease; the bottom layer is pushed 13 cm (docs/cloth_model.md, Limits)")
def test_long_side_fold_leaves_bottom_layer_in_place(long_side_fold):
    start, end, drift, fabric, ctx = long_side_fold
    br, bl, tl, tr = range(4)
    # The unheld bottom-layer corners (BR, TR) creep by less than 2 cm at any time.
    assert drift[br] < 0.02 and drift[tr] < 0.02, drift
    # The fold happened: the carried corners lie on the bottom ones, one layer up.
    np.testing.assert_allclose(end[bl, :2], end[br, :2], atol=0.03)
    np.testing.assert_allclose(end[tl, :2], end[tr, :2], atol=0.03)
    assert end[bl, 2] > end[br, 2] and end[tl, 2] > end[tr, 2]
    # The crease rolled back to the middle: the doubled cloth spans y ∈ [−0.25, 0].
    x = fabric.positions(ctx)
    assert x[:, 1].max() < 0.02 and x[:, 1].min() > -0.27


def _fold1_plan() -> FoldPlan:
    """Fold 1 of the run: the operator carries TL onto TR, the robot BL onto BR."""
    outline = np.array([[0.37, -0.25, 0.201], [0.37, 0.25, 0.201], [0.67, 0.25, 0.201],
                        [0.67, -0.25, 0.201]])
    return FoldPlan(outline, human=2, robot=1, human_target=3, robot_target=0,
                    hand_line=np.array([-1.0, 0.0, 0.0]))


def test_second_outline_of_a_clean_fold_is_the_doubled_rectangle():
    plan = _fold1_plan()
    corners = plan.outline.copy()
    corners[1] = corners[0] + [0.0, 0.0, 0.002]  # BL laid on BR
    corners[2] = corners[3] + [0.0, 0.0, 0.002]  # TL laid on TR
    out = second_outline(plan, corners)
    np.testing.assert_allclose(out[:, :2], [[0.67, -0.25], [0.37, -0.25], [0.37, 0.0],
                                            [0.67, 0.0]], atol=1e-9)
    # A flap that fell 4 cm short: the outer corners are the bottom ones, and the crease lies
    # 2 cm further towards +y (the bottom layer is 2 cm longer than half the cloth, the top
    # layer 2 cm shorter).
    corners[1, 1] = corners[2, 1] = -0.21
    out = second_outline(plan, corners)
    np.testing.assert_allclose(out[:, :2], [[0.67, -0.25], [0.37, -0.25], [0.37, 0.02],
                                            [0.67, 0.02]], atol=1e-9)


@pytest.mark.slow
def test_second_outline_follows_the_cloth_after_a_dragged_fold(long_side_fold):
    """After the long-side fold (bottom layer pushed ~13 cm), every corner of the outline the
    operator plans fold 2 on has cloth within the grasp radius, and the outer corners are the
    cloth's real ends along the fold direction."""
    start, end, drift, fabric, ctx = long_side_fold
    assert drift[0] > 0.05  # the scenario this test is about: the bottom layer was dragged
    x = fabric.positions(ctx)
    out = second_outline(_fold1_plan(), end)
    for p in out:
        assert np.min(np.linalg.norm(x[:, :2] - p[:2], axis=1)) < 0.01, p
    assert abs(out[0, 1] - x[:, 1].min()) < 0.01 and abs(out[1, 1] - x[:, 1].min()) < 0.01
    # The crease corners are at the cloth's +y end (the real crease), not fold 1's plan.
    assert abs(out[2, 1] - x[:, 1].max()) < 0.03 and abs(out[3, 1] - x[:, 1].max()) < 0.03
