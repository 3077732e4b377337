"""Reflex One driver: ``lcmt_df_gripper_command`` ↔ rosbridge (roslibpy) ↔ reflex-ros-pkg.

Publishes fresh LCM commands as ``PoseCommand`` on ``/reflex_one/command_position`` every
``command_period`` (stale → nothing is sent, the hand keeps its last position), and turns each
``/reflex_one/hand_state`` into ``lcmt_df_gripper_status``. No hand_state for ``io_timeout``,
or a lost connection, closes the session and reconnects. Calibration
(``/reflex_one/calibrate_fingers``) on start when configured.
"""

from __future__ import annotations

import contextlib
import threading
import time

import lcm
import numpy as np
import roslibpy

from drake_fold.config.hardware import HardwareConfig
from drake_fold.drivers import reflex_protocol as rp
from drake_fold.drivers.base import DriverBase, LatestMessage, LcmPump
from drake_fold.drivers.lcmtypes import lcmt_df_gripper_command, lcmt_df_gripper_status
from drake_fold.drivers.link_stats import STATE_HOLDING, STATE_OK
from drake_fold.drivers.safety import command_is_fresh


def gripper_status_message(state: dict[str, np.ndarray], now: float,
                           tactile: bool = False) -> lcmt_df_gripper_status:
    """``lcmt_df_gripper_status`` of :func:`reflex_protocol.parse_hand_msg`'s arrays;
    ``tactile_reported`` only when the hand has tactile sensing (``tactile``) and the message
    carried the flags."""
    msg = lcmt_df_gripper_status()
    msg.utime = int(now * 1e6)
    msg.position = [float(x) for x in state["position"]]
    msg.velocity = [float(x) for x in state["velocity"]]
    msg.load = [float(x) for x in state["load"]]
    msg.error_state = [int(x) for x in state["error_state"]]
    msg.contact = [[bool(c) for c in row] for row in state["contact"]]
    msg.pressure = [[float(p) for p in row] for row in state["pressure"]]
    msg.tactile_reported = bool(tactile and state.get("tactile", False))
    return msg


class ReflexDriver(DriverBase):
    """Bridges the gripper's LCM channels to rosbridge."""

    def __init__(self, config: HardwareConfig, lc: lcm.LCM | None = None, log=None):
        self.cfg = config.reflex
        self.channels = config.channels
        super().__init__("reflex", "rosbridge", lc or lcm.LCM(config.lcm_url),
                         config.channels.driver_status, log)
        self.command = LatestMessage()
        self.pump = LcmPump(self.lc)
        self.pump.subscribe(self.channels.gripper_command, lcmt_df_gripper_command, self.command)
        self._state_time: float | None = None
        self._bad_state = 0

    def _on_state(self, msg: dict) -> None:
        try:
            state = rp.parse_hand_msg(msg)
        except rp.ReflexProtocolError:
            self._bad_state += 1
            return
        now = time.time()
        self._state_time = now
        self.lc.publish(self.channels.gripper_status,
                        gripper_status_message(state, now, self.cfg.tactile).encode())
        self.stats.exchange(now)

    def run(self, stop: threading.Event) -> None:
        """Loop until ``stop`` is set."""
        self.pump.start()
        try:
            while not stop.is_set():
                self._session(stop)
                stop.wait(self.cfg.reconnect_period)
        finally:
            self.pump.stop()

    def _session(self, stop: threading.Event) -> None:
        where = f"rosbridge ws://{self.cfg.host}:{self.cfg.port}"
        ros = roslibpy.Ros(self.cfg.host, self.cfg.port, transport="asyncio")
        # This loop owns reconnection: one new client per connection attempt. roslibpy's own
        # retry would keep every lost or refused client reconnecting in the background, each one
        # a further rosbridge client once the server is back (three after one 0.6 s outage).
        ros.factory.maxRetries = 0
        try:
            try:
                ros.run(timeout=self.cfg.io_timeout)
            except Exception as e:  # roslibpy raises its own timeout and socket errors
                self.fault("disconnect", f"{where}: cannot connect ({type(e).__name__}); retrying")
                return
            command_topic = roslibpy.Topic(ros, rp.COMMAND_TOPIC, self.cfg.command_type)
            command_topic.advertise()
            state_topic = roslibpy.Topic(ros, rp.STATE_TOPIC, self.cfg.state_type)
            state_topic.subscribe(self._on_state)
            self._state_time = time.time()
            self.log(f"connected to {where}")
            if self.cfg.calibrate_on_start:
                self._calibrate(ros)
            last_count = 0
            while not stop.is_set():
                t = time.time()
                if not ros.is_connected:
                    self.fault("disconnect", f"{where}: connection lost; reconnecting")
                    return
                if t - self._state_time > self.cfg.io_timeout:
                    self.fault("timeout", f"{where}: no valid {rp.STATE_TOPIC} for "
                               f"{self.cfg.io_timeout:g} s; reconnecting")
                    return
                msg, received, count = self.command.get()
                if msg is not None and command_is_fresh(received, t, self.cfg.command_expiry):
                    try:
                        command_topic.publish(roslibpy.Message(rp.pose_command_msg(msg.position)))
                        if count != last_count:
                            self.stats.latency((time.time() - msg.utime * 1e-6) * 1e3)
                            last_count = count
                        self.report(STATE_OK, "streaming PoseCommand")
                    except rp.ReflexProtocolError as e:
                        self.report(STATE_HOLDING, f"rejected gripper command: {e}")
                else:
                    self.report(STATE_HOLDING, "no fresh gripper command: nothing sent, the "
                                "hand keeps its last position")
                self.publish_status()
                stop.wait(max(0.0, self.cfg.command_period - (time.time() - t)))
        finally:
            # Closing a dead connection may time out; it is gone anyway.
            with contextlib.suppress(Exception):
                ros.close(timeout=0.5)

    def _calibrate(self, ros: roslibpy.Ros) -> None:
        service = roslibpy.Service(ros, rp.CALIBRATE_SERVICE, "std_srvs/Empty")
        try:
            service.call(roslibpy.ServiceRequest(), timeout=30.0)
            self.log("finger calibration done")
        except Exception as e:  # roslibpy raises a generic exception on service failure
            self.fault("calibration", f"{rp.CALIBRATE_SERVICE} failed: {e}")
