"""A minimal rosbridge (v2 JSON protocol) WebSocket server with an emulated Reflex One.

Message layouts written out here from the device facts (hardware-protocols.md §5, reflex-ros-pkg's
message definitions), not from the driver: ``PoseCommand`` = {f1, f2, f3, preshape1,
preshape2} [rad]; ``Hand`` = {finger: 3 × {proximal, distal_approx, contact bool[9],
pressure float[9]}, motor: 5 × {joint_angle, raw_angle, velocity, load, voltage, temperature,
error_state}}. The Reflex One's driver does not fill the tactile fields: they go out at their
message defaults (False, 0.0), as on the real hand. rosbridge ops: ``publish`` {topic, msg},
``service_response`` {service, id, result, values}.

Handles ``advertise``/``unadvertise``, ``publish`` to ``/reflex_one/command_position``,
``subscribe``/``unsubscribe`` of ``/reflex_one/hand_state`` (published at 20 Hz like the
reflex driver) and ``call_service`` of the calibration services, on 127.0.0.1 with
autobahn's asyncio server in its own thread. The hand's five motors track the last
PoseCommand with a first-order lag.

Faults: ``disconnect`` (close every connection, refuse new ones), ``timeout`` (stop
publishing hand_state, ignore commands), ``garbled`` (send non-JSON text frames).
"""

from __future__ import annotations

import asyncio
import json
import threading
import time

import numpy as np
from autobahn.asyncio.websocket import WebSocketServerFactory, WebSocketServerProtocol

from drake_fold.drivers.emulators.faults import LOOPBACK, FaultSwitch, track_first_order

FAULTS = ("disconnect", "timeout", "garbled")
COMMAND_TOPIC = "/reflex_one/command_position"
STATE_TOPIC = "/reflex_one/hand_state"
CALIBRATION_SERVICES = ("/reflex_one/calibrate_fingers", "/reflex_one/calibrate_manual")
MOTORS = ("f1", "f2", "f3", "preshape1", "preshape2")
#: Motor ranges [rad]: fingers 0..3.75, preshapes 0..1.75 (hardware-protocols.md §5).
MOTOR_MIN, MOTOR_MAX = np.zeros(5), np.array([3.75, 3.75, 3.75, 1.75, 1.75])


def pose_command_targets(msg: object) -> np.ndarray | None:
    """Five targets [rad] of a ``PoseCommand`` dict, None if it is not one."""
    if not isinstance(msg, dict):
        return None
    try:
        q = np.array([float(msg[m]) for m in MOTORS])
    except (KeyError, TypeError, ValueError):
        return None
    return q if np.all(np.isfinite(q)) else None


def hand_state(position: np.ndarray, velocity: np.ndarray, load: np.ndarray) -> dict:
    """A Reflex One ``Hand`` dict: tactile fields at their defaults (not filled)."""
    fingers = [{"proximal": float(position[i]), "distal_approx": 0.0,
                "contact": [False] * 9, "pressure": [0.0] * 9} for i in range(3)]
    motors = [{"joint_angle": float(position[i]), "raw_angle": float(position[i]),
               "velocity": float(velocity[i]), "load": float(load[i]), "voltage": 12.0,
               "temperature": 35, "error_state": ""} for i in range(5)]
    return {"finger": fingers, "motor": motors}


class EmulatedReflex:
    """Five motor positions tracking their targets (thread-safe)."""

    def __init__(self, tau: float = 0.15, v_max: float = 4.0):
        self.position = np.zeros(5)
        self.velocity = np.zeros(5)
        self.target = np.zeros(5)
        self.tau, self.v_max = tau, np.full(5, v_max)
        self.lock = threading.Lock()
        self.commands_received = 0
        self.calibrations = 0
        #: (monotonic time, target) of every accepted command.
        self.command_log: list[tuple[float, np.ndarray]] = []

    def command(self, q: np.ndarray, now: float) -> None:
        with self.lock:
            self.target = np.clip(q, MOTOR_MIN, MOTOR_MAX)
            self.commands_received += 1
            self.command_log.append((now, self.target.copy()))

    def step(self, dt: float) -> None:
        with self.lock:
            q = track_first_order(self.position, self.target, dt, self.tau, self.v_max)
            self.velocity = (q - self.position) / dt
            self.position = q

    def hand_msg(self) -> dict:
        with self.lock:
            return hand_state(self.position, self.velocity, 0.01 * np.abs(self.velocity))


class RosbridgeEmulator:
    """rosbridge on ``ws://127.0.0.1:<port>`` (0 = a free port; read ``.port`` after start)."""

    def __init__(self, port: int = 0, state_rate: float = 20.0):
        self.hand = EmulatedReflex()
        self.faults = FaultSwitch(FAULTS)
        self.state_rate = state_rate
        self.port = port
        self._loop = asyncio.new_event_loop()
        self._protocols: set[WebSocketServerProtocol] = set()
        self._subscribers: set[WebSocketServerProtocol] = set()
        self._ready = threading.Event()
        self._server = None
        self.ops_received: dict[str, int] = {}
        #: ROS type each client declared per topic (advertise/subscribe ``type``).
        self.types: dict[str, str] = {}
        self.bad_commands = 0

    @property
    def clients(self) -> int:
        """How many WebSocket clients are connected now."""
        return len(self._protocols)

    def inject(self, kind: str, duration: float) -> None:
        self.faults.inject(kind, duration)
        if kind == "disconnect":
            self._loop.call_soon_threadsafe(self._drop_all)

    def _drop_all(self) -> None:
        for p in list(self._protocols):
            p.dropConnection(abort=True)

    def start(self) -> RosbridgeEmulator:
        threading.Thread(target=self._run, daemon=True, name="rosbridge").start()
        if not self._ready.wait(5.0):
            raise RuntimeError("rosbridge emulator did not start")
        return self

    def stop(self) -> None:
        self._loop.call_soon_threadsafe(self._loop.stop)

    def _handle(self, proto: WebSocketServerProtocol, payload: bytes) -> None:
        try:
            msg = json.loads(payload)
        except (ValueError, UnicodeDecodeError):
            return
        if not isinstance(msg, dict) or not isinstance(msg.get("op"), str):
            return
        op = msg["op"]
        self.ops_received[op] = self.ops_received.get(op, 0) + 1
        if op in ("advertise", "subscribe") and isinstance(msg.get("type"), str):
            self.types[msg.get("topic")] = msg["type"]
        if op == "subscribe" and msg.get("topic") == STATE_TOPIC:
            self._subscribers.add(proto)
        elif op == "unsubscribe" and msg.get("topic") == STATE_TOPIC:
            self._subscribers.discard(proto)
        elif op == "publish" and msg.get("topic") == COMMAND_TOPIC:
            q = pose_command_targets(msg.get("msg"))
            if q is None:
                self.bad_commands += 1
            elif not self.faults.active("timeout"):
                self.hand.command(q, time.monotonic())
        elif op == "call_service":
            service = msg.get("service")
            ok = service in CALIBRATION_SERVICES
            if ok:
                self.hand.calibrations += 1
                self.hand.command(np.zeros(5), time.monotonic())
            reply = {"op": "service_response", "service": service, "result": ok, "values": {}}
            if msg.get("id") is not None:
                reply["id"] = msg["id"]
            proto.sendMessage(json.dumps(reply).encode())

    async def _publish_state(self) -> None:
        dt = 1.0 / self.state_rate
        while True:
            await asyncio.sleep(dt)
            self.hand.step(dt)
            if self.faults.active("timeout") or self.faults.active("disconnect"):
                continue
            if self.faults.active("garbled"):
                text = b'{"op": "publish", "topic": "/reflex_one/hand_st\x00\xff garbage'
            else:
                text = json.dumps({"op": "publish", "topic": STATE_TOPIC,
                                   "msg": self.hand.hand_msg()}).encode()
            for p in list(self._subscribers):
                p.sendMessage(text)

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        emulator = self

        class Protocol(WebSocketServerProtocol):
            def onConnect(self, request):  # noqa: N802 (autobahn API)
                if emulator.faults.active("disconnect"):
                    raise ConnectionRefusedError("emulated disconnect")

            def onOpen(self):  # noqa: N802
                emulator._protocols.add(self)

            def onMessage(self, payload, isBinary):  # noqa: N802
                emulator._handle(self, payload)

            def onClose(self, wasClean, code, reason):  # noqa: N802
                emulator._protocols.discard(self)
                emulator._subscribers.discard(self)

        factory = WebSocketServerFactory()
        factory.protocol = Protocol
        self._server = self._loop.run_until_complete(
            self._loop.create_server(factory, LOOPBACK, self.port))
        self.port = self._server.sockets[0].getsockname()[1]
        self._loop.create_task(self._publish_state())
        self._ready.set()
        self._loop.run_forever()
