"""Grabbed-corner detection: near in the table plane, closed, still, for a dwell time."""

from __future__ import annotations

import numpy as np
import pytest

from drake_fold.config.task import GrabConfig
from drake_fold.decision.grab_detector import GrabState, effective_radius, update_grab
from drake_fold.kinect_bodies import HandState

CORNERS = np.array([[0.485, -0.25, 0.2], [0.485, 0.25, 0.2], [0.785, 0.25, 0.2],
                    [0.785, -0.25, 0.2]])
DT = 1 / 30


def run(samples, cfg=None, corners=CORNERS, armed=True):
    """samples: list of (tip, hand_state, lost); returns the first (time, corner) or None."""
    cfg = cfg or GrabConfig()
    s = GrabState(armed=armed)
    for k, (tip, hs, lost) in enumerate(samples):
        s, i = update_grab(s, k * DT, np.asarray(tip, float), hs, lost, corners, cfg)
        if i >= 0:
            return k * DT, i
    return None


def still(tip, n, hs=HandState.Closed, lost=False):
    return [(tip, hs, lost)] * n


def test_closed_near_and_still_for_the_dwell():
    tip = CORNERS[2] + [0.03, -0.02, 0.04]
    t, i = run(still(tip, 40))
    assert i == 2 and t == pytest.approx(0.5, abs=DT)


def test_one_frame_is_not_enough_and_open_resets():
    tip = CORNERS[0] + [0.0, 0.02, 0.02]
    assert run(still(tip, 10)) is None  # 0.33 s < 0.5 s dwell
    samples = still(tip, 12) + still(tip, 1, HandState.Open) + still(tip, 12)
    assert run(samples) is None
    assert run(samples + still(tip, 4))[1] == 0


def test_short_unknown_gap_is_tolerated_long_gap_resets():
    tip = CORNERS[1] + [0.01, 0.0, 0.03]
    assert run(still(tip, 8) + still(tip, 3, HandState.Unknown) + still(tip, 6))[1] == 1
    assert run(still(tip, 8) + still(tip, 9, HandState.Unknown) + still(tip, 6)) is None


def test_radius_height_stillness_tracking():
    cfg = GrabConfig()
    assert run(still(CORNERS[3] + [0.095, 0.0, 0.0], 40)) is None  # outside the 9 cm radius
    assert run(still(CORNERS[3] + [0.085, 0.0, 0.0], 40))[1] == 3
    assert run(still(CORNERS[3] + [0.0, 0.0, cfg.max_height + 0.01], 40)) is None  # too high
    wobble = [(CORNERS[3] + [0.02 * (-1) ** k, 0.0, 0.0], HandState.Closed, False)
              for k in range(40)]
    assert run(wobble)[1] == 3  # 4 cm jitter stays within the 5 cm stillness
    drift = [(CORNERS[3] + [0.0, 0.08 - 0.004 * k, 0.0], HandState.Closed, False)
             for k in range(40)]
    assert run(drift) is None  # moving 12 cm/s through the disc
    assert run(still(CORNERS[3], 40, lost=True)) is None
    assert run(still([np.nan, 0.0, 0.0], 40)) is None


def test_radius_is_capped_for_a_folded_sheet():
    folded = CORNERS.copy()
    folded[2:, 0] = 0.635  # 0.15 m × 0.5 m
    assert effective_radius(CORNERS, GrabConfig()) == pytest.approx(0.09)
    assert effective_radius(folded, GrabConfig()) == pytest.approx(0.45 * 0.15)
    mid = 0.5 * (folded[0] + folded[3])  # half-way between two corners 15 cm apart
    assert run(still(mid, 40), corners=folded) is None


def test_must_see_the_hand_open_first():
    tip = CORNERS[2] + [0.0, 0.0, 0.03]
    assert run(still(tip, 40), armed=False) is None  # still closed from the last fold
    assert run(still(tip, 1, HandState.Open) + still(tip, 40), armed=False)[1] == 2
    assert run(still(tip, 40), GrabConfig(require_open_first=False), armed=False)[1] == 2
