"""Which cloth corner the operator holds: near, closed and still for a dwell time.

A pure update: :func:`update_grab` takes the previous :class:`GrabState` and one sample of the
hand and returns the new state and the grabbed corner (or −1). The hand tip must be within an
effective radius of a corner *in the table plane* (W xy; the original tested the tilted camera's
x/y instead), at most ``max_height`` above it, the hand state Closed, and the tip must stay
(in 3-D) within ``stillness`` of where the dwell began for ``dwell`` seconds. An Open hand, lost
tracking, leaving the disc or moving resets the dwell; an Unknown/NotTracked hand state shorter
than ``unknown_gap`` is tolerated. With ``require_open_first`` the detector only arms after it
has seen the hand open, or away from every corner, so a hand still closed on a corner from the
previous fold does not count as a new grab. A state made with ``open_only`` (every fold after
the first) is armed only from outside, by the task once the hand has been open for a grace time:
a hand carrying the last corner is away from every corner too, and arriving with it at the
folded cloth's corner is not a grab of that corner.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.config.task import GrabConfig
from drake_fold.kinect_bodies import HandState


@dataclasses.dataclass(frozen=True)
class GrabState:
    """Dwell bookkeeping (all times in s, positions in W [m])."""

    armed: bool = False
    candidate: int = -1
    since: float = math.nan
    anchor: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    not_closed_since: float = math.nan
    open_only: bool = False  # only an arming from outside counts (see the module docstring)


def effective_radius(corners_W: np.ndarray, cfg: GrabConfig) -> float:
    """The grab radius, capped so the discs of neighbouring corners never overlap [m]."""
    xy = np.asarray(corners_W, dtype=float)[:, :2]
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
    spacing = float(np.min(d[~np.eye(len(xy), dtype=bool)]))
    return min(cfg.radius, cfg.radius_fraction * spacing)


def nearest_corner(p_W: np.ndarray, corners_W: np.ndarray) -> tuple[int, float]:
    """Index of the corner nearest to p in the table plane and that distance [m]."""
    d = np.linalg.norm(np.asarray(corners_W, dtype=float)[:, :2] - np.asarray(p_W)[:2], axis=1)
    i = int(np.argmin(d))
    return i, float(d[i])


def update_grab(state: GrabState, t: float, hand_tip_W: np.ndarray, hand_state: int,
                tracking_lost: bool, corners_W: np.ndarray,
                cfg: GrabConfig) -> tuple[GrabState, int]:
    """One sample of the grab detector.

    Args:
        state: previous state (``GrabState()`` when the wait begins).
        t: sample time [s].
        hand_tip_W: hand tip position in W [m].
        hand_state: :class:`drake_fold.kinect_bodies.HandState` value.
        tracking_lost: the hand is not tracked.
        corners_W: (N, 3) cloth corners in W [m].
        cfg: thresholds.

    Returns:
        (new state, index of the grabbed corner or −1).
    """
    tip = np.asarray(hand_tip_W, dtype=float).reshape(3)
    reset = dataclasses.replace(state, candidate=-1, since=math.nan,
                                anchor=(math.nan, math.nan, math.nan), not_closed_since=math.nan)
    if tracking_lost or not np.all(np.isfinite(tip)):
        return reset, -1
    radius = effective_radius(corners_W, cfg)
    i, dist = nearest_corner(tip, corners_W)
    armed = state.armed or not cfg.require_open_first
    if not state.open_only and (hand_state == HandState.Open or dist > 2.0 * radius):
        armed = True
    reset = dataclasses.replace(reset, armed=armed)
    near = dist <= radius and tip[2] - float(corners_W[i][2]) <= cfg.max_height
    if not armed or not near or hand_state == HandState.Open:
        return reset, -1
    if hand_state != HandState.Closed:
        if state.candidate != i:
            return reset, -1
        gap_start = state.not_closed_since if math.isfinite(state.not_closed_since) else t
        if t - gap_start > cfg.unknown_gap:
            return reset, -1
        return dataclasses.replace(state, armed=armed, not_closed_since=gap_start), -1
    if state.candidate != i or not math.isfinite(state.since):
        return GrabState(armed, i, t, tuple(float(x) for x in tip), math.nan,
                         state.open_only), (i if cfg.dwell <= 0.0 else -1)
    moved = float(np.linalg.norm(tip - np.asarray(state.anchor)))
    if moved > cfg.stillness:
        return GrabState(armed, i, t, tuple(float(x) for x in tip), math.nan,
                         state.open_only), -1
    new = dataclasses.replace(state, armed=armed, not_closed_since=math.nan)
    return new, (i if t - state.since >= cfg.dwell else -1)
