"""Kinect v2 driver: play a recorded session onto ``KINECT_BODIES``, or watch the bridge.

``source: playback`` publishes the frames of a recording at their real rate (times
``rate_scale``), looping if asked; the message ``timestamp`` is the recording's clock plus the
loop offset. ``source: bridge`` means the Windows host runs ``hw/kinect/kinect_bridge.py``,
which publishes the same messages; this driver then only monitors the stream's rate and
reports a silent bridge on ``DRIVER_STATUS``.
"""

from __future__ import annotations

import threading
import time

import lcm

from drake_fold.config.hardware import HardwareConfig
from drake_fold.drivers import kinect_protocol as kp
from drake_fold.drivers.base import DriverBase, LatestMessage, LcmPump
from drake_fold.drivers.lcmtypes import lcmt_df_kinect_bodies
from drake_fold.drivers.link_stats import STATE_OK
from drake_fold.kinect_bodies import BodyFrame


class KinectDriver(DriverBase):
    """Publishes or monitors Kinect body frames."""

    def __init__(self, config: HardwareConfig, lc: lcm.LCM | None = None, log=None,
                 frames: list[BodyFrame] | None = None):
        self.cfg = config.kinect
        self.channel = config.channels.kinect
        super().__init__("kinect", self.cfg.source, lc or lcm.LCM(config.lcm_url),
                         config.channels.driver_status, log)
        self.frames = frames
        if self.cfg.source == "playback" and frames is None:
            if not self.cfg.recording:
                raise ValueError("kinect.recording: playback needs a recording file")
            self.frames = kp.load_recording(self.cfg.recording)
        if self.cfg.source == "playback" and not self.frames:
            raise ValueError("kinect.recording: the recording has no frames")

    def run(self, stop: threading.Event) -> None:
        """Loop until ``stop`` is set (or the recording ends when not looping)."""
        if self.cfg.source == "bridge":
            self._monitor(stop)
        else:
            self._playback(stop)

    def _playback(self, stop: threading.Event) -> None:
        offsets = kp.playback_schedule(self.frames, self.cfg.rate_scale)
        span = self.frames[-1].timestamp - self.frames[0].timestamp
        period = span / max(len(self.frames) - 1, 1)
        loop_length = span + period
        self.log(f"playing {len(self.frames)} frames ({loop_length:.1f} s) onto {self.channel}")
        self.report(STATE_OK, "playing back")
        n_loop = 0
        start = time.monotonic()
        while not stop.is_set():
            for frame, offset in zip(self.frames, offsets, strict=True):
                due = start + offset
                if stop.wait(max(0.0, due - time.monotonic())):
                    return
                shifted = frame.copy()
                shifted.timestamp = frame.timestamp + n_loop * loop_length
                now = time.time()
                self.lc.publish(self.channel, kp.body_frame_to_lcm(shifted, int(now * 1e6))
                                .encode())
                self.stats.exchange(now)
                self.publish_status()
            if not self.cfg.loop:
                return
            n_loop += 1
            start += loop_length / self.cfg.rate_scale

    def _monitor(self, stop: threading.Event) -> None:
        slot = LatestMessage()
        pump = LcmPump(self.lc)
        pump.subscribe(self.channel, lcmt_df_kinect_bodies, slot)
        pump.start()
        seen = 0
        try:
            while not stop.wait(0.01):
                _, received, count = slot.get()
                now = time.time()
                for _ in range(count - seen):
                    self.stats.exchange(now)
                seen = count
                if received is None or now - received > 0.5:
                    self.fault("timeout", f"no body frame on {self.channel} for 0.5 s: is "
                               "hw/kinect/kinect_bridge.py running on the Windows host?")
                else:
                    self.report(STATE_OK, "bridge streaming")
                self.publish_status()
        finally:
            pump.stop()
