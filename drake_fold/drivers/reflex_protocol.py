"""Reflex One over rosbridge: ROS message dicts and rosbridge JSON operations (pure functions).

Topics and services of reflex-ros-pkg (hardware-protocols.md §5): ``/reflex_one/command_position``
(``PoseCommand``: f1 f2 f3 preshape1 preshape2 [rad]),
``/reflex_one/hand_state`` (``Hand``), ``/reflex_one/calibrate_fingers``
(``std_srvs/Empty``). rosbridge carries them as JSON over a WebSocket (port 9090).
"""

from __future__ import annotations

import json

import numpy as np

COMMAND_TOPIC = "/reflex_one/command_position"
#: Upstream reflex-ros-pkg types (configurable: ``reflex.command_type`` / ``state_type``).
COMMAND_TYPE = "reflex_msgs/PoseCommand"
STATE_TOPIC = "/reflex_one/hand_state"
STATE_TYPE = "reflex_msgs/Hand"
CALIBRATE_SERVICE = "/reflex_one/calibrate_fingers"
CALIBRATE_MANUAL_SERVICE = "/reflex_one/calibrate_manual"
DEFAULT_PORT = 9090

MOTOR_NAMES = ("f1", "f2", "f3", "preshape1", "preshape2")
#: Motor position ranges [rad]: fingers 0..3.75, preshapes 0..1.75.
MOTOR_MIN = np.zeros(5)
MOTOR_MAX = np.array([3.75, 3.75, 3.75, 1.75, 1.75])


class ReflexProtocolError(ValueError):
    """A message is malformed or holds values outside the Reflex One's range."""


def clamp_command(q: np.ndarray) -> np.ndarray:
    """Motor targets [rad] clipped to the Reflex One's ranges; NaN/inf is an error."""
    q = np.asarray(q, dtype=float).reshape(5)
    if not np.all(np.isfinite(q)):
        raise ReflexProtocolError(f"gripper command is not finite: {q}")
    return np.clip(q, MOTOR_MIN, MOTOR_MAX)


def pose_command_msg(q: np.ndarray) -> dict[str, float]:
    """``PoseCommand`` dict of five motor targets [rad] (clipped to range)."""
    return {n: float(v) for n, v in zip(MOTOR_NAMES, clamp_command(q), strict=True)}


def parse_pose_command(msg: dict) -> np.ndarray:
    """Five targets [rad] of a ``PoseCommand`` dict (the emulator side)."""
    try:
        q = np.array([float(msg[n]) for n in MOTOR_NAMES])
    except (KeyError, TypeError, ValueError) as e:
        raise ReflexProtocolError(f"bad PoseCommand {msg!r}: {e}") from None
    if not np.all(np.isfinite(q)):
        raise ReflexProtocolError(f"PoseCommand is not finite: {msg!r}")
    return q


def hand_msg(position: np.ndarray, velocity: np.ndarray, load: np.ndarray,
             contact: np.ndarray | None = None, pressure: np.ndarray | None = None) -> dict:
    """A ``Hand`` dict (the emulator side): 3 fingers, 5 motors."""
    contact = np.zeros((3, 9), bool) if contact is None else np.asarray(contact, bool)
    pressure = np.zeros((3, 9)) if pressure is None else np.asarray(pressure, float)
    fingers = [{"proximal": float(position[i]), "distal_approx": 0.0,
                "contact": [bool(c) for c in contact[i]],
                "pressure": [float(p) for p in pressure[i]]} for i in range(3)]
    motors = [{"joint_angle": float(position[i]), "raw_angle": float(position[i]),
               "velocity": float(velocity[i]), "load": float(load[i]), "voltage": 12.0,
               "temperature": 35, "error_state": ""} for i in range(5)]
    return {"finger": fingers, "motor": motors}


def parse_hand_msg(msg: dict) -> dict[str, np.ndarray]:
    """Arrays of a ``Hand`` dict: position, velocity, load (5), error_state (5 ints),
    contact (3×9 bool), pressure (3×9), and ``tactile``: whether the message carried the
    flags (missing ones read as no contact).

    Raises:
        ReflexProtocolError: missing fields, wrong counts or non-finite angles.
    """
    try:
        motors = msg["motor"]
        fingers = msg["finger"]
        if len(motors) != 5 or len(fingers) != 3:
            raise ReflexProtocolError(
                f"Hand needs 5 motors and 3 fingers, got {len(motors)} and {len(fingers)}")
        position = np.array([float(m["joint_angle"]) for m in motors])
        velocity = np.array([float(m.get("velocity", 0.0)) for m in motors])
        load = np.array([float(m.get("load", 0.0)) for m in motors])
        error = np.array([0 if m.get("error_state") in ("", None, 0, "0") else 1
                          for m in motors], dtype=int)
        contact = np.array([[bool(c) for c in (f.get("contact") or [False] * 9)][:9]
                            for f in fingers], dtype=bool)
        pressure = np.array([[float(p) for p in (f.get("pressure") or [0.0] * 9)][:9]
                             for f in fingers], dtype=float)
        # Tactile flags are reported only when every finger carries nine of each.
        tactile = all(len(f.get("contact") or []) == 9 and len(f.get("pressure") or []) == 9
                      for f in fingers)
    except ReflexProtocolError:
        raise
    except (KeyError, TypeError, ValueError) as e:
        raise ReflexProtocolError(f"bad Hand message: {e!r}") from None
    if contact.shape != (3, 9) or pressure.shape != (3, 9):
        raise ReflexProtocolError("Hand fingers need 9 contact and 9 pressure values each")
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(velocity))):
        raise ReflexProtocolError("Hand motor angles or velocities are not finite")
    return {"position": position, "velocity": velocity, "load": load, "error_state": error,
            "contact": contact, "pressure": pressure, "tactile": tactile}


def parse_rosbridge(text: str | bytes) -> dict:
    """One rosbridge JSON operation as a dict (must have an ``op``)."""
    try:
        msg = json.loads(text)
    except (ValueError, UnicodeDecodeError) as e:
        raise ReflexProtocolError(f"rosbridge frame is not JSON: {e}") from None
    if not isinstance(msg, dict) or not isinstance(msg.get("op"), str):
        raise ReflexProtocolError(f"rosbridge frame without an op: {str(msg)[:80]}")
    return msg
