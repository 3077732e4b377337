"""The per-tick shortcuts of the safety supervisor, task manager and hand tracker give what the
general code gives: field-by-field copies list every field, fast constructors equal the
dataclasses', scalar-math tests equal NumPy's."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from drake_fold.config.estimation import tracker_preset
from drake_fold.control import safety_core as sc
from drake_fold.control.diff_ik_core import grasp_kinematics
from drake_fold.control.presets import load_preset
from drake_fold.decision.phases import TaskInputs
from drake_fold.decision.task_state import float_tuple
from drake_fold.estimation import hand_tracker_core, joint_filter
from drake_fold.estimation.hand_tracker_core import HandTrackerCore
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame
from drake_fold.numerics.vec import all_finite

NASTY = [np.nan, np.inf, -np.inf, 1e308, -1e308, 1.7e308, 0.0, -0.0, 1.0]


def _frame(k: int, rng) -> BodyFrame:
    pos = (np.tile([0.1, 0.2, 1.2], (NUM_JOINTS, 1)) + 0.01 * rng.standard_normal((NUM_JOINTS, 3))
           + [0.002 * k, 0.0, 0.0])
    if k in (40, 41):
        pos[:, 0] += 0.5  # a spike: a pending gated run, the anchor and the output shift
    return BodyFrame(timestamp=k / 30, bodies=[Body(1, pos, np.full(NUM_JOINTS, 2.0), 3, 3)])


def _vector(core: HandTrackerCore) -> np.ndarray:
    e = core.estimate()
    return np.r_[e.position, e.velocity, e.covariance.ravel(), e.hand_tip, e.wrist, e.thumb,
                 e.prediction, e.hand_state, e.tracking_lost]


def test_tracker_copy_fields_are_all_listed():
    core = HandTrackerCore(tracker_preset("gated"))
    core.process(_frame(0, np.random.default_rng(0)), defer=True)
    assert set(vars(core)) == set(hand_tracker_core.COPY_FIELDS)
    for f in core.filters.values():
        assert set(vars(f)) == set(joint_filter.COPY_FIELDS)
    assert {f.name for f in dataclasses.fields(joint_filter.JointFilter)} == set(
        joint_filter.COPY_FIELDS)


def test_tracker_copy_continues_like_a_deep_copy_and_independently():
    rng = np.random.default_rng(3)
    frames = [_frame(k, rng) for k in range(90)]
    core = HandTrackerCore(tracker_preset("gated"))
    for f in frames[:42]:
        core.process(f, defer=True)
    assert any(f._pending for f in core.filters.values())  # a gated run is going on
    twin, deep = core.copy(), copy.deepcopy(core)
    assert twin.fusion is not core.fusion and twin.filters is not core.filters
    for a, b in zip(core.filters.values(), twin.filters.values(), strict=True):
        assert a is not b and a.kf is not b.kf and a._pending is not b._pending
    before = _vector(core)
    for f in frames[42:]:
        twin.process(f, defer=True)
        deep.process(f, defer=True)
        np.testing.assert_array_equal(_vector(twin), _vector(deep))
    twin.process_deferred()
    deep.process_deferred()
    np.testing.assert_array_equal(_vector(twin), _vector(deep))
    np.testing.assert_array_equal(_vector(core), before)  # the original did not move


def test_safety_state_fast_constructor_sets_every_field():
    names = [f.name for f in dataclasses.fields(sc.SafetyState)]
    values = dict(started=True, q_out=np.ones(7), v_out=np.zeros(7), status=sc.STATUS_OK,
                  active=frozenset({"tension"}), hold_since=1.0, clear_since=math.nan,
                  events=((0.0, "tension", ""),))
    assert list(values) == names
    fast = sc.new_state(**values)
    assert vars(fast).keys() == vars(sc.SafetyState(**values)).keys()
    assert all(getattr(fast, k) is v for k, v in values.items())


@pytest.mark.parametrize("bad", NASTY)
def test_finite_tests_equal_numpy(bad):
    for n in (1, 3, 7):
        for i in range(n):
            v = np.ones(n)
            v[i] = bad
            want = bool(np.all(np.isfinite(v)))
            assert sc._finite(v) == want
            assert all_finite(v) == want and all_finite(tuple(v.tolist())) == want
    assert sc._finite(float(bad)) == math.isfinite(bad)


def test_float_tuple_and_all_finite_other_types():
    assert float_tuple(np.array([1.0, 2.0, 3.0])) == (1.0, 2.0, 3.0)
    assert all(type(x) is float for x in float_tuple(np.array([1, 2, 3])))
    assert all_finite([1.0, math.nan]) is False and all_finite((1, 2)) is True
    assert all_finite(np.ones((2, 2))) is True


def test_grasp_position_and_outside_equal_the_kinematics():
    core = sc.SafetyCore(load_preset("default").safety, 0.004)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(-2.0, 2.0, 7)
        p, out = core._grasp_position(q)
        _, want, _ = grasp_kinematics(q)
        assert p.tobytes() == want.tobytes()
        assert out == max(0.0, float(np.maximum(core.box_lo - want, want - core.box_hi).max()))


def test_task_inputs_from_vectors_equals_the_dataclass():
    rng = np.random.default_rng(2)
    for tip in (rng.normal(size=3), np.array([np.nan, 0.0, 0.0]), [0.1, 0.2, 0.3]):
        args = (rng.normal(size=12), tip, rng.normal(size=3), np.array([3.0]), np.array([0.0]),
                rng.normal(size=3), rng.normal(size=3), np.array([0.5]), np.zeros(5),
                np.array([np.nan]), np.array([0.3]), np.ones(3))
        u = TaskInputs.from_vectors(1.5, *args)
        ref = TaskInputs(**vars(u))
        assert vars(ref).keys() == vars(u).keys()
        assert u.tracking_lost == (not np.all(np.isfinite(tip)))
        assert u.safety_status == 1 and u.hand_state == 3
    with pytest.raises(ValueError):
        TaskInputs.from_vectors(0.0, *((np.zeros(12), np.zeros(4)) + args[2:]))
