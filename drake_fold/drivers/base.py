"""What every driver process shares: its LCM handle, the latest-command slot, health reports.

A driver is an object with ``run(stop)``: it loops until the ``threading.Event`` is set,
bridging LCM and its device. The process wrapper (``drake-fold driver NAME``) just calls it.
"""

from __future__ import annotations

import contextlib
import struct
import sys
import threading
import time

import lcm

from drake_fold.drivers.link_stats import STATE_NAMES, LinkStats


class LatestMessage:
    """The last decoded LCM message with its wall-clock receive time (thread-safe)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._msg = None
        self._received: float | None = None
        self._count = 0

    def put(self, msg, now: float) -> None:
        with self._lock:
            self._msg, self._received = msg, now
            self._count += 1

    def get(self) -> tuple[object | None, float | None, int]:
        """(message, receive wall time [s], how many arrived so far)."""
        with self._lock:
            return self._msg, self._received, self._count


class LcmPump:
    """Handles subscriptions of an ``lcm.LCM`` in a background thread."""

    def __init__(self, lc: lcm.LCM):
        self.lc = lc
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def subscribe(self, channel: str, msg_type, slot: LatestMessage) -> None:
        def handler(_channel, data):
            # A message of another type (wrong fingerprint) or a truncated one is ignored.
            with contextlib.suppress(ValueError, KeyError, IndexError, struct.error):
                slot.put(msg_type.decode(data), time.time())

        self.lc.subscribe(channel, handler)

    def start(self) -> LcmPump:
        self._thread = threading.Thread(target=self._loop, daemon=True, name="lcm-pump")
        self._thread.start()
        return self

    def _loop(self) -> None:
        while not self._stop.is_set():
            self.lc.handle_timeout(20)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)


class DriverBase:
    """Health reporting shared by the drivers.

    Args:
        driver, link: names reported in ``lcmt_df_driver_status``.
        lc: the LCM handle.
        status_channel: where health is published.
        log: callable taking one line (default: stderr with a timestamp).
    """

    status_interval = 0.5

    def __init__(self, driver: str, link: str, lc: lcm.LCM, status_channel: str, log=None):
        self.lc = lc
        self.stats = LinkStats(driver, link)
        self.status_channel = status_channel
        self._log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self._last_status = 0.0
        self.log_lines: list[str] = []

    def log(self, line: str) -> None:
        text = f"[{time.strftime('%H:%M:%S')}] {self.stats.driver}/{self.stats.link}: {line}"
        self.log_lines.append(text)
        self._log(text)

    def report(self, state: int, message: str) -> None:
        """Enter ``state`` with ``message``; logs and publishes at once when it changed."""
        if self.stats.set_state(state, message):
            self.log(f"{STATE_NAMES[state]}: {message}")
            self.publish_status(force=True)

    def fault(self, kind: str, message: str) -> None:
        """Count a fault of ``kind`` and report it (logged once per episode)."""
        if self.stats.fault(kind, message):
            self.log(f"fault ({kind}): {message}")
            self.publish_status(force=True)

    def publish_status(self, force: bool = False) -> None:
        now = time.time()
        if force or now - self._last_status >= self.status_interval:
            self._last_status = now
            self.lc.publish(self.status_channel, self.stats.to_lcm(now).encode())
