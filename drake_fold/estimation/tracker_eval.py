"""Score hand-tracker presets on simulated Kinect streams with ground truth (seeded).

The streams are minimum-jerk reaches between random points in front of the sensor (folding-cell
speeds, < 1 m/s), sampled at 30 Hz with 2 ms timestamp jitter, 6 mm white position noise and
injected spikes (2 % of frames start a 1–3-frame spike of 5–30 cm in a random direction).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_fold.config.estimation import TrackerConfig
from drake_fold.estimation.hand_tracker_core import filter_positions
from drake_fold.kinect_bodies import Body, BodyFrame, JointType, TrackingState

RATE = 30.0
#: Wrist position relative to the hand in the simulated bodies [m].
WRIST_OFFSET = np.array([0.0, 0.07, 0.02])
#: Left hand relative to the right hand in the simulated bodies [m] (holding a cloth's edge).
LEFT_HAND_OFFSET = np.array([0.5, 0.0, 0.0])


def min_jerk(p0: np.ndarray, p1: np.ndarray, duration: float, t: np.ndarray) -> np.ndarray:
    """Minimum-jerk path p0 → p1 [m] over ``duration`` [s], sampled at times t (n,) → (n, 3)."""
    s = np.clip(t / duration, 0.0, 1.0)[:, None]
    return p0 + (p1 - p0) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def simulated_stream(seed: int, jitter: float = 0.006, spike_prob: float = 0.02,
                     max_spike_frames: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A seeded hand stream: (timestamps (n,) [s], truth (n, 3) [m], measured (n, 3) [m]).

    Args:
        seed: random seed.
        jitter: white measurement noise std per axis [m].
        spike_prob: probability per frame that a spike of 5–30 cm starts [-].
        max_spike_frames: spikes last 1 to this many frames [-].
    """
    rng = np.random.default_rng(seed)
    points = [np.array([0.1, -0.3, 1.5])]
    for _ in range(6):
        points.append(np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.1),
                                rng.uniform(1.2, 1.8)]))
    times, truth, t0 = [], [], 0.0
    for a, b in zip(points[:-1], points[1:], strict=True):
        duration, hold = rng.uniform(1.0, 2.0), rng.uniform(0.2, 0.8)
        tt = np.arange(0.0, duration + hold, 1.0 / RATE)
        times.append(t0 + tt)
        truth.append(min_jerk(a, b, duration, tt))
        t0 += tt[-1] + 1.0 / RATE
    t = np.concatenate(times) + rng.normal(0.0, 0.002, sum(len(x) for x in times))
    truth = np.concatenate(truth)
    meas = truth + rng.normal(0.0, jitter, truth.shape)
    i = 10
    while i < len(t) - 5:
        if rng.random() < spike_prob:
            n = int(rng.integers(1, max_spike_frames + 1))
            d = rng.normal(size=3)
            meas[i:i + n] += d / np.linalg.norm(d) * rng.uniform(0.05, 0.30)
            i += n + 3
        i += 1
    return t, truth, meas


def frames_from(t: np.ndarray, meas: np.ndarray, tracking: list[np.ndarray] | None = None,
                body_id: int = 1) -> list[BodyFrame]:
    """Body frames whose every joint sits at the measurement (the wrist offset by WRIST_OFFSET).

    Args:
        t: (n,) timestamps [s].
        meas: (n, 3) hand positions [m].
        tracking: optional per-frame (25,) tracking states (default all Tracked).
        body_id: the body's id.
    """
    frames = []
    for k, (tk, m) in enumerate(zip(t, meas, strict=True)):
        pos = np.tile(m, (25, 1))
        pos[int(JointType.WristRight)] = m + WRIST_OFFSET
        pos[int(JointType.HandLeft)] = m + LEFT_HAND_OFFSET
        tr = np.full(25, int(TrackingState.Tracked)) if tracking is None else tracking[k]
        frames.append(BodyFrame(float(tk), [Body(body_id, pos, tr)]))
    return frames


def rms(a: np.ndarray, b: np.ndarray) -> float:
    """RMS Euclidean distance between two (n, 3) arrays [m]."""
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def simulated_rms(configs: dict[str, TrackerConfig], seeds: range | list[int] = range(4),
                  max_spike_frames: int = 3) -> list[dict[str, float]]:
    """Per seed: RMS error [m] of the raw stream and of each named tracker configuration."""
    rows = []
    for seed in seeds:
        t, truth, meas = simulated_stream(seed, max_spike_frames=max_spike_frames)
        frames = frames_from(t, meas)
        row = {"seed": float(seed), "raw": rms(meas, truth)}
        for name, cfg in configs.items():
            row[name] = rms(filter_positions(frames, cfg)[1], truth)
        rows.append(row)
    return rows


@dataclasses.dataclass
class SpikeResult:
    """Effect of a 50 cm spike lasting two frames, over spike positions along a stream [m].

    Attributes:
        influence_max: largest |estimate(spiked) − estimate(those two frames lost)|.
        vs_clean_max, vs_clean_median: |estimate(spiked) − estimate(no spike)|, max and median
            (includes the information lost with the two frames, not only the spike's pull).
        positions: number of spike positions tried.
    """

    influence_max: float
    vs_clean_max: float
    vs_clean_median: float
    positions: int


def spike_effect(config: TrackerConfig, seed: int = 7, size: float = 0.5,
                 step: int = 20) -> SpikeResult:
    """Slide a two-frame spike of ``size`` [m] (along x) over a clean stream, every ``step``
    frames, and measure how far it moves the estimate."""
    t, _, meas = simulated_stream(seed, spike_prob=0.0)
    _, clean = filter_positions(frames_from(t, meas), config)
    influence, vs_clean = [], []
    for k in range(30, len(t) - 10, step):
        spiked = meas.copy()
        spiked[k:k + 2] += np.array([size, 0.0, 0.0])
        lost = [np.full(25, int(TrackingState.Tracked)) for _ in t]
        lost[k] = lost[k + 1] = np.full(25, int(TrackingState.NotTracked))
        _, est = filter_positions(frames_from(t, spiked), config)
        _, dropped = filter_positions(frames_from(t, meas, tracking=lost), config)
        influence.append(float(np.linalg.norm(est - dropped, axis=1).max()))
        vs_clean.append(float(np.linalg.norm(est - clean, axis=1).max()))
    return SpikeResult(max(influence), max(vs_clean), float(np.median(vs_clean)), len(influence))
