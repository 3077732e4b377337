"""The estimators' fast deep copies are exact and independent."""

from __future__ import annotations

import copy

import numpy as np

from drake_fold.config.estimation import WrenchFilterConfig, tracker_preset
from drake_fold.estimation.hand_tracker_core import HandTrackerCore
from drake_fold.estimation.joint_filter import MeasurementResult
from drake_fold.estimation.wrench_filter import WrenchFilterCore
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame
from drake_fold.numerics.fast_copy import Snapshot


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
