"""Fault switches shared by the emulators, and the simulated KRC joint tracking core."""

from __future__ import annotations

import threading
import time

import numpy as np

LOOPBACK = "127.0.0.1"


class FaultSwitch:
    """Which fault kinds are active until when (thread-safe).

    Args:
        kinds: the fault kinds this emulator knows.
    """

    def __init__(self, kinds: tuple[str, ...]):
        self.kinds = kinds
        self._until: dict[str, float] = {}
        self._lock = threading.Lock()
        self.injected: dict[str, int] = {}

    def inject(self, kind: str, duration: float) -> None:
        """Activate ``kind`` for ``duration`` seconds from now."""
        if kind not in self.kinds:
            raise ValueError(f"unknown fault {kind!r}; this emulator knows {list(self.kinds)}")
        with self._lock:
            self._until[kind] = time.monotonic() + duration
            self.injected[kind] = self.injected.get(kind, 0) + 1

    def clear(self) -> None:
        with self._lock:
            self._until.clear()

    def active(self, kind: str) -> bool:
        with self._lock:
            return time.monotonic() < self._until.get(kind, 0.0)


def track_first_order(q: np.ndarray, target: np.ndarray, dt: float, tau: float,
                      v_max: np.ndarray) -> np.ndarray:
    """One step of a position-controlled joint: first-order lag ``tau`` [s], speed-limited."""
    alpha = min(dt / tau, 1.0) if tau > 0 else 1.0
    dq = np.clip((target - q) * alpha, -v_max * dt, v_max * dt)
    return q + dq
