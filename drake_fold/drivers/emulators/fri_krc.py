"""A FRI 1.x KRC on loopback: sends 916-byte measurements every cycle, applies commands.

State machine as on the real KRC running ``friOpen``/``friStart``: it starts in monitor mode
(MON), reports a quality from the fraction of measurements the PC answered over the
last 0.2 s, and switches to
command mode (CMD) after ``start_delay`` seconds of PERFECT quality (what the KRL program's
``friStart`` waits for). In CMD it follows the commanded joint positions; when quality falls
below OK it drops back to MON and holds where the arm is. A commanded step above ``max_step``
(``max_step_speed`` × cycle) is refused (the KRC would stop with a safety error): MON and hold.

Faults: ``timeout`` (stop sending), ``disconnect`` (close and reopen the socket on a new port
afterwards), ``garbled`` (send junk instead of measurements), ``quality_drop`` (force BAD).
"""

from __future__ import annotations

import collections
import socket
import threading
import time

import numpy as np

from drake_fold import kinematics
from drake_fold.drivers import fri_protocol as fri
from drake_fold.drivers.emulators.faults import LOOPBACK, FaultSwitch, track_first_order

FAULTS = ("timeout", "disconnect", "garbled", "quality_drop")


def quality_of(answered_fraction: float) -> int:
    """FRI quality from the fraction of measurements answered in time."""
    if answered_fraction >= 0.98:
        return fri.QUALITY_PERFECT
    if answered_fraction >= 0.90:
        return fri.QUALITY_OK
    if answered_fraction >= 0.70:
        return fri.QUALITY_BAD
    return fri.QUALITY_UNACCEPTABLE


class FriKrcEmulator:
    """Sends FRI measurements to ``(LOOPBACK, pc_port)`` every ``cycle`` seconds.

    Args:
        pc_port: the driver's UDP port.
        q0: initial joints [rad].
        cycle: measurement period [s] (1 ms as ``friOpen(1)``).
        tau: joint tracking time constant in CMD [s].
        start_delay: PERFECT quality needed this long before CMD [s].
        max_step_speed: largest accepted command change per cycle, as a speed [rad/s]: a step
            over ``max_step_speed * cycle`` is refused (0.01 rad at 1 ms).
    """

    def __init__(self, pc_port: int, q0: np.ndarray | None = None, cycle: float = 0.001,
                 tau: float = 0.005, start_delay: float = 0.05,
                 max_step_speed: float = 10.0):
        self.pc_addr = (LOOPBACK, pc_port)
        self.q = np.deg2rad([0.0, 35.0, 0.0, -85.0, 0.0, 60.0, 0.0]) if q0 is None else \
            np.asarray(q0, float).copy()
        self.target = self.q.copy()
        self.cycle, self.tau, self.start_delay = cycle, tau, start_delay
        self.max_step = max_step_speed * cycle  # [rad] per cycle
        self.state = fri.STATE_MON
        self.faults = FaultSwitch(FAULTS)
        self.lock = threading.Lock()
        self._answered: collections.deque[bool] = collections.deque(
            maxlen=max(50, int(round(0.2 / cycle))))  # quality over the last 0.2 s
        self._perfect_since: float | None = None
        self._stop = threading.Event()
        self._sock = self._open()
        self.sent = 0
        self.answered = 0
        self.safety_stops = 0
        #: (monotonic time, state) at every state change.
        self.state_log: list[tuple[float, int]] = []
        #: (monotonic time, target) whenever a command was applied in CMD.
        self.target_log: collections.deque[tuple[float, np.ndarray]] = collections.deque(
            maxlen=20000)
        self._rng = np.random.default_rng(1)

    @staticmethod
    def _open() -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind((LOOPBACK, 0))
        s.setblocking(False)
        return s

    def inject(self, kind: str, duration: float) -> None:
        self.faults.inject(kind, duration)

    def start(self) -> FriKrcEmulator:
        threading.Thread(target=self._loop, daemon=True, name="fri-krc").start()
        return self

    def stop(self) -> None:
        self._stop.set()

    def joints(self) -> np.ndarray:
        with self.lock:
            return self.q.copy()

    def _set_state(self, state: int, now: float) -> None:
        if state != self.state:
            self.state = state
            self.state_log.append((now, state))
            if state == fri.STATE_MON:
                self.target = self.q.copy()

    def _receive_commands(self, expect_seq: int, now: float) -> bool:
        got = False
        while True:
            try:
                data = self._sock.recv(2048)
            except (BlockingIOError, OSError):
                return got
            try:
                cmd = fri.decode_command(data)
            except fri.FriProtocolError:
                continue
            if cmd.refl_seq != expect_seq:
                continue
            got = True
            if self.state == fri.STATE_CMD and cmd.cmd_flags & fri.CMD_JNTPOS:
                if np.max(np.abs(cmd.jnt_pos - self.target)) > self.max_step:
                    self.safety_stops += 1
                    self._set_state(fri.STATE_MON, now)
                else:
                    self.target = np.clip(cmd.jnt_pos, kinematics.Q_MIN, kinematics.Q_MAX)
                    self.target_log.append((now, self.target.copy()))

    def _loop(self) -> None:
        seq = 0
        next_t = time.monotonic()
        t0 = next_t
        awaiting: int | None = None
        was_disconnected = False
        while not self._stop.is_set():
            now = time.monotonic()
            with self.lock:
                if awaiting is not None:
                    ok = self._receive_commands(awaiting, now)
                    self._answered.append(ok)
                    self.answered += ok
                    awaiting = None
                frac = sum(self._answered) / max(len(self._answered), 1)
                quality = quality_of(frac) if len(self._answered) >= 25 else fri.QUALITY_OK
                if self.faults.active("quality_drop"):
                    quality = fri.QUALITY_BAD
                if quality == fri.QUALITY_PERFECT:
                    self._perfect_since = self._perfect_since or now
                else:
                    self._perfect_since = None
                if self.state == fri.STATE_CMD and quality < fri.QUALITY_OK:
                    self._set_state(fri.STATE_MON, now)
                elif (self.state == fri.STATE_MON and self._perfect_since is not None
                      and now - self._perfect_since >= self.start_delay):
                    self._set_state(fri.STATE_CMD, now)
                if self.state != fri.STATE_CMD:
                    self.target = self.q.copy()
                self.q = track_first_order(self.q, self.target, self.cycle, self.tau,
                                           kinematics.V_MAX)
                silent = self.faults.active("timeout") or self.faults.active("disconnect")
                if self.faults.active("disconnect"):
                    was_disconnected = True
                elif was_disconnected:
                    self._sock.close()
                    self._sock = self._open()
                    was_disconnected = False
                if not silent:
                    seq = (seq + 1) & 0xFFFF
                    if self.faults.active("garbled"):
                        data = self._rng.integers(0, 256, fri.MSR_SIZE, dtype=np.uint8).tobytes()
                    else:
                        data = fri.encode_measurement(fri.FriMeasurement(
                            send_seq=seq, timestamp=now - t0, state=self.state, quality=quality,
                            desired_msr_sample_time=self.cycle,
                            desired_cmd_sample_time=self.cycle, answer_rate=frac,
                            msr_jnt_pos=self.q, cmd_jnt_pos=self.target))
                    try:
                        self._sock.sendto(data, self.pc_addr)
                        self.sent += 1
                        awaiting = seq
                    except OSError:
                        awaiting = None
                else:
                    self._answered.append(False)
            next_t += self.cycle
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.05:
                next_t = time.monotonic()
        self._sock.close()
