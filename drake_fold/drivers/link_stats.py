"""Health bookkeeping of one driver link: rate, latency percentiles, faults, state message.

A small object with explicit time arguments (no clock inside), so it is tested without
sleeping. :meth:`LinkStats.to_lcm` packs it into ``lcmt_df_driver_status``.
"""

from __future__ import annotations

import collections
import time

import numpy as np

from drake_fold.drivers.lcmtypes import lcmt_df_driver_status

STATE_STARTING, STATE_OK, STATE_HOLDING, STATE_FAULT = 0, 1, 2, 3
STATE_NAMES = {STATE_STARTING: "starting", STATE_OK: "ok", STATE_HOLDING: "holding",
               STATE_FAULT: "fault"}


class LinkStats:
    """Rolling statistics of one link.

    Args:
        driver: driver name (kuka, ati, reflex, kinect).
        link: link name (kvp, fri, serial, netft, rosbridge, bridge, playback).
        window: length of the rate window [s].
        max_latency_samples: latency samples kept for the percentiles.
    """

    def __init__(self, driver: str, link: str, window: float = 2.0,
                 max_latency_samples: int = 20000):
        self.driver = driver
        self.link = link
        self.window = window
        self._exchanges: collections.deque[float] = collections.deque()
        self.latencies_ms: collections.deque[float] = collections.deque(
            maxlen=max_latency_samples)
        self.faults: dict[str, int] = {}
        self.state = STATE_STARTING
        self.message = "starting"
        self.fault_kind = ""
        self.total_exchanges = 0
        self.first_exchange: float | None = None
        self.last_exchange: float | None = None

    def exchange(self, now: float) -> None:
        """Count one completed device exchange at wall time ``now`` [s]."""
        self._exchanges.append(now)
        self.total_exchanges += 1
        if self.first_exchange is None:
            self.first_exchange = now
        self.last_exchange = now
        while self._exchanges and now - self._exchanges[0] > self.window:
            self._exchanges.popleft()

    def rate(self, now: float) -> float:
        """Exchanges per second over the window ending at ``now`` [Hz]."""
        while self._exchanges and now - self._exchanges[0] > self.window:
            self._exchanges.popleft()
        if len(self._exchanges) < 2:
            return 0.0
        span = max(now - self._exchanges[0], 1e-9)
        return (len(self._exchanges) - 1) / span

    def mean_rate(self) -> float:
        """Exchanges per second from the first to the last exchange [Hz]."""
        if self.first_exchange is None or self.total_exchanges < 2:
            return 0.0
        return (self.total_exchanges - 1) / max(self.last_exchange - self.first_exchange, 1e-9)

    def latency(self, ms: float) -> None:
        """Record one command-to-device latency [ms] (ignored if negative or absurd)."""
        if 0.0 <= ms < 60_000.0:
            self.latencies_ms.append(ms)

    def percentiles(self) -> tuple[float, float]:
        """(p50, p99) latency [ms]; NaN when there are no samples."""
        if not self.latencies_ms:
            return float("nan"), float("nan")
        a = np.fromiter(self.latencies_ms, dtype=float)
        return float(np.percentile(a, 50)), float(np.percentile(a, 99))

    def fault(self, kind: str, message: str) -> bool:
        """Enter the fault state; counts (and returns True for) a new episode of ``kind``.

        Repeats of the same kind while already faulted (every dropped packet of one outage)
        are one episode.
        """
        new = self.state != STATE_FAULT or self.fault_kind != kind
        if new:
            self.faults[kind] = self.faults.get(kind, 0) + 1
        self.state, self.message, self.fault_kind = STATE_FAULT, message, kind
        return new

    def set_state(self, state: int, message: str) -> bool:
        """Change state/message; True if anything changed."""
        changed = (state, message) != (self.state, self.message)
        self.state, self.message = state, message
        return changed

    def to_lcm(self, now: float | None = None) -> lcmt_df_driver_status:
        """The status message (``now`` wall time [s], default the current time)."""
        now = time.time() if now is None else now
        msg = lcmt_df_driver_status()
        msg.utime = int(now * 1e6)
        msg.driver, msg.link = self.driver, self.link
        msg.state, msg.message = self.state, self.message[:500]
        msg.rate_hz = self.rate(now)
        msg.latency_p50_ms, msg.latency_p99_ms = self.percentiles()
        msg.num_samples = len(self.latencies_ms)
        kinds = sorted(self.faults)
        msg.num_fault_kinds = len(kinds)
        msg.fault_kind = kinds
        msg.fault_count = [self.faults[k] for k in kinds]
        return msg

    def summary(self) -> dict:
        """JSON-ready figures of the whole run."""
        p50, p99 = self.percentiles()
        return {"driver": self.driver, "link": self.link, "rate_hz": round(self.mean_rate(), 2),
                "exchanges": self.total_exchanges,
                "latency_p50_ms": None if np.isnan(p50) else round(p50, 3),
                "latency_p99_ms": None if np.isnan(p99) else round(p99, 3),
                "latency_samples": len(self.latencies_ms), "faults": dict(self.faults),
                "state": STATE_NAMES[self.state], "message": self.message}
