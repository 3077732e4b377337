"""Run metrics from logged time series (pure functions; units in each docstring).

The simulation writes its logs to ``log.npz``; :func:`compute_metrics` turns them into the
``metrics.json`` summary, so the tests can recompute any figure from the same logs.
"""

from __future__ import annotations

import numpy as np


def error_stats_cm(err_m: np.ndarray) -> dict[str, float]:
    """Mean, RMS and max of absolute errors given in metres, reported in centimetres.

    Returns NaNs when ``err_m`` is empty.
    """
    e = np.abs(np.asarray(err_m, float))
    e = e[np.isfinite(e)]
    if e.size == 0:
        return {"mean": float("nan"), "rms": float("nan"), "max": float("nan")}
    return {"mean": float(100 * e.mean()), "rms": float(100 * np.sqrt(np.mean(e**2))),
            "max": float(100 * e.max())}


def along_axis_error(p_robot: np.ndarray, p_hand: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Signed distance along the fold axis between robot corner and hand [m].

    Args:
        p_robot: (N, 3) robot grasp point [m].
        p_hand: (N, 3) operator's hand [m].
        axis: (N, 3) or (3,) fold direction in the table plane (need not be unit).
    """
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    return np.sum((np.asarray(p_robot) - np.asarray(p_hand)) * a, axis=-1)


def travel_along_axis_cm(p: np.ndarray, axis: np.ndarray) -> float:
    """Net travel [cm] of a point along the fold axis, first to last sample.

    Args:
        p: (N, 3) positions [m].
        axis: (N, 3) or (3,) fold direction (need not be unit); its first row is used.
    """
    p = np.asarray(p, float)
    if p.shape[0] < 2:
        return float("nan")
    a = np.asarray(axis, float).reshape(-1, 3)[0]
    a = a / np.linalg.norm(a)
    return float(100 * abs((p[-1] - p[0]) @ a))


def mean_speed_cm_s(p: np.ndarray, t: np.ndarray) -> float:
    """Mean speed [cm/s]: path length of ``p`` (N, 3) [m] over the time span of ``t`` [s]."""
    p, t = np.asarray(p, float), np.asarray(t, float)
    if p.shape[0] < 2 or not t[-1] > t[0]:
        return float("nan")
    return float(100 * np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)) / (t[-1] - t[0]))


def tick_stats_ms(durations_s: np.ndarray) -> dict[str, float]:
    """p50/p99/max of durations given in seconds, in milliseconds."""
    d = np.asarray(durations_s, float) * 1e3
    if d.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {"p50": float(np.percentile(d, 50)), "p99": float(np.percentile(d, 99)),
            "max": float(d.max())}


def segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [start, stop) where a boolean mask is true."""
    m = np.asarray(mask, bool).astype(int)
    edges = np.diff(np.concatenate([[0], m, [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))
