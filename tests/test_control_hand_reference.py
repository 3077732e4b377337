"""The follower's hand: a median over the last frame estimates."""

from __future__ import annotations

import numpy as np
import pytest

from drake_fold.control.hand_reference import MAX_SPREAD, median_hand, remember_hand

DT = 1 / 30  # Kinect frames [s]
V = np.array([0.15, -0.05, 0.02])  # a steady hand [m/s]


P0 = np.array([0.6, 0.2, 0.3])  # where the hand starts [m]


def _frames(n, spike_at=None, spike=None, spike_v=None):
    p0, spike = P0, np.zeros(3) if spike is None else spike
    recent = ()
    for k in range(n):
        p, v = p0 + V * k * DT, V.copy()
        if k == spike_at:
            p = p + spike
            v = v + (spike_v if spike_v is not None else spike / DT)
        recent = remember_hand(recent, k * DT, p, v, 3)
    return recent


def test_a_steady_hand_is_the_newest_estimate():
    recent = _frames(6)
    assert len(recent) == 3
    p, v = median_hand(recent)
    np.testing.assert_allclose(p, recent[-1][1], atol=1e-12)
    np.testing.assert_allclose(v, V, atol=1e-12)


@pytest.mark.parametrize("where", [3, 4, 5])
def test_one_bad_frame_in_three_has_no_effect(where):
    clean = median_hand(_frames(6))
    jump = np.array([0.0, -0.05, 0.0])
    p, v = median_hand(_frames(6, spike_at=where, spike=jump))
    # Whichever of the three frames is bad (the newest too: the other two carried forward),
    # the hand mirrored is the clean one.
    np.testing.assert_allclose(p, clean[0], atol=1e-12)
    np.testing.assert_allclose(v, clean[1], atol=1e-12)
    raw_newest = _frames(6, spike_at=where, spike=jump)[-1][1]
    assert where != 5 or np.linalg.norm(raw_newest - clean[0]) == pytest.approx(0.05)


def test_repeated_stamps_are_kept_once_and_old_frames_dropped_after_a_gap():
    recent = remember_hand((), 1.0, np.zeros(3), np.zeros(3), 3)
    assert remember_hand(recent, 1.0, np.ones(3), np.ones(3), 3) is recent  # same frame
    assert remember_hand(recent, 0.9, np.ones(3), np.ones(3), 3) is recent  # out of order
    assert remember_hand(recent, float("nan"), np.ones(3), np.ones(3), 3) is recent
    later = remember_hand(recent, 1.0 + MAX_SPREAD + 0.01, np.ones(3), np.ones(3), 3)
    assert len(later) == 1  # after a dropout only the new frame counts
    np.testing.assert_allclose(median_hand(later)[0], np.ones(3))
    assert len(remember_hand(recent, 1.05, np.ones(3), np.ones(3), 1)) == 1  # n = 1: latest only


def test_the_median_matches_numpy_for_odd_and_even_counts():
    from drake_fold.control.hand_reference import _median_rows

    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 4, 5):
        X = rng.normal(size=(n, 3))
        np.testing.assert_allclose(_median_rows(X), np.median(X, axis=0))


def test_a_one_frame_jump_is_replaced_by_the_prediction_and_real_motion_is_followed():
    from drake_fold.control.hand_reference import guard_jump

    last, jump = None, np.array([0.0, -0.05, 0.0])
    out = []
    for k in range(8):
        p = P0 + V * k * DT + (jump if k == 4 else 0.0)
        last = guard_jump(last, k * DT, p, V, 0.025)
        out.append(last)
    assert [o[3] for o in out] == [False, False, False, False, True, False, False, False]
    np.testing.assert_allclose(out[4][1], P0 + V * 4 * DT, atol=1e-12)  # the prediction
    # A hand that really moved 5 cm (every frame from 4 on): replaced once, then followed.
    last, seen = None, []
    for k in range(8):
        p = P0 + V * k * DT + (jump if k >= 4 else 0.0)
        last = guard_jump(last, k * DT, p, V, 0.025)
        seen.append(last[3])
    assert seen == [False] * 4 + [True] + [False] * 3
    np.testing.assert_allclose(last[1], P0 + V * 7 * DT + jump, atol=1e-12)
    # A steady hand is never touched; a gap longer than MAX_SPREAD restarts.
    assert not any(guard_jump(None, 0.0, P0, V, 0.025)[3] for _ in range(3))
    assert not guard_jump((0.0, P0, V, False), 1.0, P0 + 1.0, V, 0.025)[3]
