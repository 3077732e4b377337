"""The hand the follower mirrors, robust to a Kinect jump: a median or a jump guard (numpy).

A Kinect jump that the tracker's gate lets through (the gate is ~6 cm wide while the hand
moves) moves the estimate by most of the jump and its velocity by several times that per
second, for one frame; the follower, which leads the estimate by its latency, would then
steer the robot centimetres the wrong way and spend a few hundred milliseconds recovering
at its acceleration limit. :func:`median_hand` takes, per axis, the median of the last
``n`` frame estimates, each carried forward to the newest frame's time at its own velocity,
and the median of their velocities: one bad frame in three has no effect, while for a hand
moving at a steady velocity the result is the newest estimate itself. :func:`guard_jump`
replaces one frame that lands far from the last one carried forward by that prediction.

Both are options of the MPC preset (``mpc.hand_median_frames``, ``mpc.hand_jump_guard``) and
both are off in the shipped presets: in the closed loop they cost more than the jumps do
(figures in ``controllers/README.md``).
"""

from __future__ import annotations

import math

import numpy as np

#: Estimates older than this before the newest are dropped (after a dropout) [s].
MAX_SPREAD = 0.2


def remember_hand(recent: tuple, t: float, p: np.ndarray, v: np.ndarray, n: int) -> tuple:
    """The last ``n`` distinct frame estimates ``(t [s], p [m], v [m/s])`` with this one.

    A sample with the same time as the newest kept one replaces nothing (the tracker holds its
    estimate between frames); older ones beyond :data:`MAX_SPREAD` are dropped.
    """
    if not math.isfinite(t):
        return recent
    if recent and t <= recent[-1][0]:
        return recent
    kept = [r for r in recent if t - r[0] <= MAX_SPREAD][-(n - 1):] if n > 1 else []
    return (*kept, (float(t), np.array(p, dtype=float), np.array(v, dtype=float)))


def median_hand(recent: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis medians ``(p [m], v [m/s])`` of the kept estimates, carried to the newest time.

    Args:
        recent: non-empty, from :func:`remember_hand`.
    """
    t_new = recent[-1][0]
    if len(recent) == 1:
        return recent[0][1].copy(), recent[0][2].copy()  # the kept arrays stay unchanged
    P = np.array([p + v * (t_new - t) for t, p, v in recent])
    V = np.array([v for _, _, v in recent])
    return _median_rows(P), _median_rows(V)


def _median_rows(X: np.ndarray) -> np.ndarray:
    """Per-column median of a few rows (``np.median`` costs several times more here)."""
    S = np.sort(X, axis=0)
    mid = len(S) // 2
    return S[mid].copy() if len(S) % 2 else 0.5 * (S[mid - 1] + S[mid])


def guard_jump(last: tuple | None, t: float, p: np.ndarray, v: np.ndarray,
               threshold: float) -> tuple:
    """This frame's estimate, or the last one carried forward if it jumped.

    A frame estimate ``p`` [m] more than ``threshold`` [m] from the last kept estimate carried
    to time ``t`` [s] at its velocity is replaced by that prediction (and the last velocity),
    once: if the next frame is still that far off, the hand really moved and is followed. At
    a steady hand the deviation is millimetres, so nothing is ever replaced and there is no
    lag.

    Args:
        last: the previous result ``(t, p, v, replaced)`` or None.
        t, p, v: the new frame's time [s], position [m], velocity [m/s].
        threshold: the jump size [m].

    Returns:
        ``(t, p, v, replaced)``: what to follow, and whether it is a prediction.
    """
    p = np.asarray(p, dtype=float)
    v = np.asarray(v, dtype=float)
    if last is None or not math.isfinite(t) or t <= last[0] or t - last[0] > MAX_SPREAD:
        return float(t), p.copy(), v.copy(), False
    predicted = last[1] + last[2] * (t - last[0])
    if float(np.linalg.norm(p - predicted)) > threshold and not last[3]:
        return float(t), predicted, last[2].copy(), True
    return float(t), p.copy(), v.copy(), False
