"""drake_fold.numerics: the fast paths equal the plain NumPy/filterpy they replace (to the bit
where the numbers must agree), copies are exact and independent, memos stay small."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from drake_fold.config.estimation import WrenchFilterConfig, tracker_preset
from drake_fold.control import safety_core as sc
from drake_fold.control.diff_ik_core import _grasp_kinematics, grasp_kinematics
from drake_fold.control.mpc_core import FollowerState
from drake_fold.decision.task_state import TaskState, float_tuple
from drake_fold.estimation.hand_tracker_core import HandTrackerCore
from drake_fold.estimation.joint_filter import MeasurementResult
from drake_fold.estimation.wrench_filter import (
    WrenchFilterCore,
)
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame
from drake_fold.numerics import diagonal_linalg, vec
from drake_fold.numerics.fast_copy import Snapshot
from drake_fold.numerics.frozen import replace
from drake_fold.numerics.vec import all_finite


def test_diagonal_inverse_and_solve_are_lapacks_bit_for_bit():
    rng = np.random.default_rng(3)
    for k in range(3000):
        n = (3, 6)[k % 2]
        d = rng.uniform(1e-6, 1e3, n) * rng.choice([1e-4, 1.0, 1e4])
        S = np.diag(d)
        np.testing.assert_array_equal(diagonal_linalg.inverse(S), np.linalg.inv(S))
        y = rng.normal(size=(n, 1)) * rng.choice([1e-3, 1.0, 1e3])
        np.testing.assert_array_equal(diagonal_linalg.solve(S, y), np.linalg.solve(S, y))
        np.testing.assert_array_equal(diagonal_linalg.solve(S, y[:, 0]),
                                      np.linalg.solve(S, y[:, 0]))


def test_diagonal_shortcut_leaves_other_matrices_to_lapack():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(3, 3))
    S = A @ A.T + np.eye(3)  # symmetric positive definite, not diagonal
    np.testing.assert_array_equal(diagonal_linalg.inverse(S), np.linalg.inv(S))
    y = rng.normal(size=(3, 1))
    np.testing.assert_array_equal(diagonal_linalg.solve(S, y), np.linalg.solve(S, y))
    with pytest.raises(np.linalg.LinAlgError):  # a zero on the diagonal: singular, as LAPACK says
        diagonal_linalg.inverse(np.diag([1.0, 0.0, 2.0]))
    nan = np.diag([1.0, np.nan, 2.0])
    with np.errstate(invalid="ignore"):
        got, want = diagonal_linalg.inverse(nan), np.linalg.inv(nan)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))


def test_kalman_filters_use_the_diagonal_shortcut():
    from drake_fold.config.estimation import tracker_preset
    from drake_fold.estimation.joint_filter import JointFilter

    f = JointFilter(tracker_preset("tuned"))
    f.step(0.0, np.array([0.1, 0.2, 1.5]))
    f.step(1.0 / 30.0, np.array([0.1, 0.2, 1.5]))
    assert f.kf.inv is diagonal_linalg.inverse
    # and its innovation covariance is diagonal, so the shortcut is the one taken
    S = f.kf.H @ f.kf.P @ f.kf.H.T + f.kf.R
    assert np.count_nonzero(S - np.diag(S.diagonal())) == 0


def test_float_min_max_propagate_nan_like_numpy():
    from drake_fold.numerics import compiled

    values = [-1.0, 0.0, 2.5, np.inf, -np.inf, np.nan]
    for a in values:
        for b in values:
            for fast, ref in ((compiled.fmin, np.minimum), (compiled.fmax, np.maximum)):
                got, want = fast(a, b), float(ref(a, b))
                assert (math.isnan(got) and math.isnan(want)) or got == want


NASTY = [np.nan, np.inf, -np.inf, 1e308, -1e308, 1.7e308, 0.0, -0.0, 1.0]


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


def _frame(k: int, rng) -> BodyFrame:
    pos = (np.tile([0.1, 0.2, 1.2], (NUM_JOINTS, 1)) + 0.01 * rng.standard_normal((NUM_JOINTS, 3))
           + [0.002 * k, 0.0, 0.0])
    if k == 40:
        pos[:, 0] += 0.5  # a spike: exercises the gated / manoeuvre book-keeping
    return BodyFrame(timestamp=k / 30, bodies=[Body(1, pos, np.full(NUM_JOINTS, 2.0), 3, 3)])


def _estimate_vector(core: HandTrackerCore) -> np.ndarray:
    e = core.estimate()
    return np.r_[e.position, e.velocity, e.covariance.ravel(), e.hand_state]


def test_tracker_copy_continues_exactly_like_the_original_and_independently():
    rng = np.random.default_rng(3)
    frames = [_frame(k, rng) for k in range(120)]
    core = HandTrackerCore(tracker_preset("gated"))
    for f in frames[:41]:
        core.process(f)
    twin = copy.deepcopy(core)
    assert twin is not core and twin.config is core.config  # configuration is shared
    for fa, fb in zip(core.filters.values(), twin.filters.values(), strict=True):
        assert fa.kf is not fb.kf  # arrays are shared until one of them binds new ones
    np.testing.assert_array_equal(_estimate_vector(twin), _estimate_vector(core))
    for f in frames[41:]:
        core.process(f)
    moved = _estimate_vector(core)
    assert not np.allclose(_estimate_vector(twin), moved)  # the copy did not move with it
    for f in frames[41:]:
        twin.process(f)
    np.testing.assert_array_equal(_estimate_vector(twin), moved)


def _freeze_kalman_arrays(kf) -> None:
    for v in vars(kf).values():
        if isinstance(v, np.ndarray):
            v.flags.writeable = False


def test_no_code_writes_into_a_kalman_array():
    """The premise of the shared-array copy: every step binds new arrays, none is written into
    (a write into a read-only array raises). Spikes, a gated run and a manoeuvre replay run."""
    rng = np.random.default_rng(5)
    frames = [_frame(k, rng) for k in range(120)]
    for k, f in enumerate(frames[70:]):  # from frame 70 the hand sets off at 3 m/s
        f.bodies[0].positions[:, 1] += 0.1 * (k + 1)
    core = HandTrackerCore(tracker_preset("gated"))
    wrench = WrenchFilterCore(WrenchFilterConfig())
    seen = set()
    q = np.deg2rad([0.0, -16.1, 0.0, 70.0, 0.0, -93.9, 0.0])
    for k, f in enumerate(frames):
        core.process(f)
        seen |= set(core.results.values())
        for jf in core.filters.values():
            if jf.kf is not None:
                _freeze_kalman_arrays(jf.kf)
        wrench.step(k / 30, rng.normal(0.0, 0.2, 6) + [0, 0, -10.5, 0, 0, 0], q)
        if wrench.kf is not None:
            _freeze_kalman_arrays(wrench.kf)
        assert np.isfinite(core.estimate().position).all()
    assert {MeasurementResult.GATED, MeasurementResult.MANOEUVRE} <= seen


def test_wrench_filter_copy_is_exact_and_independent():
    rng = np.random.default_rng(4)
    core = WrenchFilterCore(WrenchFilterConfig())
    q = np.deg2rad([0.0, -16.1, 0.0, 70.0, 0.0, -93.9, 0.0])
    samples = [rng.normal(0.0, 0.2, 6) + [0, 0, -10.5, 0, 0, 0] for _ in range(300)]
    def feed(c, batch, t0):
        for k, w in enumerate(batch):
            c.step(t0 + 0.002 * k, w, q)

    feed(core, samples[:150], 0.0)
    twin = copy.deepcopy(core)
    assert twin.kf is not core.kf and twin.bias is not core.bias
    feed(core, samples[150:], 0.3)
    assert not np.allclose(twin.wrench_S, core.wrench_S)
    feed(twin, samples[150:], 0.3)
    np.testing.assert_array_equal(twin.wrench_S, core.wrench_S)
    np.testing.assert_array_equal(twin.bias, core.bias)


def test_snapshot_copies_are_shared_and_thaw_is_independent():
    core = WrenchFilterCore(WrenchFilterConfig())
    snap = Snapshot((core, 0.0))
    assert copy.deepcopy(snap) is snap  # Drake's copies of the Context state cost nothing
    thawed, request = snap.thaw()
    assert thawed is not core and request == 0.0
    q = np.deg2rad([0.0, -16.1, 0.0, 70.0, 0.0, -93.9, 0.0])
    thawed.step(0.0, np.array([0.0, 0.0, -10.5, 0.0, 0.0, 0.0]), q)
    assert thawed._tare_count == 1 and core._tare_count == 0


def test_wrench_filter_copy_lists_every_array_field():
    """WrenchFilterCore.copy copies its array fields by name: a new array field must be listed
    (else the copy and the original would share it, and an in-place write would leak)."""
    from drake_fold.estimation import wrench_filter

    core = WrenchFilterCore(WrenchFilterConfig())
    q = np.deg2rad([0.0, -16.1, 0.0, 70.0, 0.0, -93.9, 0.0])
    for k in range(120):  # tared, filtering
        core.step(0.002 * k, np.array([0.1, 0.0, -10.5, 0.0, 0.01, 0.0]), q)
    arrays = {k for k, v in vars(core).items() if isinstance(v, np.ndarray)}
    assert arrays == set(wrench_filter._ARRAY_FIELDS) | set(wrench_filter._SHARED_ARRAYS)
    twin = core.copy()
    for name in wrench_filter._ARRAY_FIELDS:
        assert getattr(twin, name) is not getattr(core, name)
    assert twin.accel._p is not core.accel._p and twin.accel._t is not core.accel._t
    assert twin.config is core.config
    accel_arrays = {k for k, v in vars(core.accel).items() if isinstance(v, np.ndarray)}
    assert accel_arrays == {"accel", "raw"}
    for name in accel_arrays:
        assert getattr(twin.accel, name) is not getattr(core.accel, name)
    # the rest of its state is immutable (tuples of floats), so sharing it is safe
    assert isinstance(core.accel._stage1, tuple)
    assert all(isinstance(p, tuple) for p in core.accel._p)


@pytest.mark.parametrize("state, changes", [
    (TaskState(), {"since": 2.5, "fold_index": 1}),
    (FollowerState(), {"status": 1, "p": np.ones(3), "yaw": 0.3}),
])
def test_replace_equals_dataclasses_replace(state, changes):
    fast, slow = replace(state, **changes), dataclasses.replace(state, **changes)
    assert type(fast) is type(state) and fast is not state
    for f in dataclasses.fields(state):
        a, b = getattr(fast, f.name), getattr(slow, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b, equal_nan=True)
        elif isinstance(a, float) and np.isnan(a):
            assert np.isnan(b)
        else:
            assert a == b or a is b
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.status = 3
    with pytest.raises(TypeError, match="no field"):
        replace(state, no_such_field=1)


def test_kinematics_memos_match_the_uncached_results_and_stay_small():
    rng = np.random.default_rng(7)
    qs = rng.uniform(-2.0, 2.0, (12, 7))
    for q in np.vstack([qs, qs[::-1]]):
        R, p, J = grasp_kinematics(q)
        R0, p0, J0 = _grasp_kinematics(q)
        np.testing.assert_array_equal(R, R0)
        np.testing.assert_array_equal(J, J0)
        p[:] = 0.0  # a caller writing into its copy does not reach the memo
        np.testing.assert_array_equal(grasp_kinematics(q)[1], p0)
    from drake_fold.control.diff_ik_core import _KINEMATICS_MEMO, _KINEMATICS_MEMO_SIZE

    assert all(len(memo) <= _KINEMATICS_MEMO_SIZE for memo, _ in _KINEMATICS_MEMO.values())


def test_norm_and_clip_equal_numpy_bit_for_bit():
    rng = np.random.default_rng(11)
    for n in (2, 3, 6, 7):
        for _ in range(200):
            v = rng.normal(0.0, 10.0 ** rng.uniform(-6, 3), n)
            assert vec.norm(v) == float(np.linalg.norm(v))
            lo, hi = -abs(rng.normal()), abs(rng.normal())
            np.testing.assert_array_equal(vec.clip(v, lo, hi), np.clip(v, lo, hi))
    assert vec.norm([3.0, 4.0]) == 5.0  # a sequence works too
    assert np.isnan(vec.norm(np.array([1.0, np.nan])))
    assert np.isnan(vec.clip(np.array([np.nan]), -1.0, 1.0)[0])


def test_all_finite_equals_numpy_on_every_kind_of_input():
    cases = [np.random.default_rng(2).normal(size=7), np.array([1.0, np.nan]), np.array([np.inf]),
             np.array([1e308, 1e308]), np.array([np.inf, -np.inf]), np.array([]), np.eye(3),
             np.array([[1.0, np.nan]]), np.array(2.0), np.array([1, 2]), (1.0, 2.0),
             (1e308, 1e308), (np.float64(1.0), np.nan), [1.0, float("nan")], [[1.0, np.inf]],
             (), 3.0, float("inf"), 3, np.float64(np.nan)]
    for v in cases:
        assert vec.all_finite(v) == bool(np.isfinite(v).all()), v
