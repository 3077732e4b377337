"""Driver-side safety core: command expiry and step/velocity limits (pure functions).

Every arm driver passes each target through :func:`next_target` before it reaches the
device: a command older than the expiry is replaced by the hold position, and every step is
limited to ``min(v_max · dt, max_step)`` per joint and clipped to the joint range. So if the
link dies between two writes, the arm has at most one limited step left to travel.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_fold import kinematics


@dataclasses.dataclass(frozen=True)
class MotionLimits:
    """Joint-space limits applied by the driver.

    Attributes:
        v_max: per-joint speed limit [rad/s] (7).
        max_step: per-joint limit on one target change [rad].
        q_min, q_max: joint range [rad] (7 each).
    """

    v_max: np.ndarray
    max_step: float
    q_min: np.ndarray
    q_max: np.ndarray

    @staticmethod
    def lwr(velocity_scale: float = 0.5, max_step: float = 0.05,
            margin: float = 0.0) -> MotionLimits:
        """LWR IV+ datasheet limits scaled by ``velocity_scale``; range shrunk by ``margin`` [rad]."""
        return MotionLimits(kinematics.V_MAX * velocity_scale, max_step,
                            kinematics.Q_MIN + margin, kinematics.Q_MAX - margin)


def command_is_fresh(received_at: float | None, now: float, expiry: float) -> bool:
    """True when a command arrived at most ``expiry`` seconds before ``now`` [s]."""
    return received_at is not None and 0.0 <= now - received_at <= expiry


def limit_step(q_from: np.ndarray, q_to: np.ndarray, dt: float,
               limits: MotionLimits) -> np.ndarray:
    """``q_to`` clipped to the joint range and to one limited step from ``q_from`` [rad]."""
    q_from = np.asarray(q_from, dtype=float).reshape(7)
    q_to = np.clip(np.asarray(q_to, dtype=float).reshape(7), limits.q_min, limits.q_max)
    step = np.minimum(limits.v_max * max(dt, 0.0), limits.max_step)
    return q_from + np.clip(q_to - q_from, -step, step)


def next_target(q_last_target: np.ndarray, q_command: np.ndarray | None, fresh: bool,
                q_hold: np.ndarray, dt: float, limits: MotionLimits) -> tuple[np.ndarray, bool]:
    """The next joint target to send [rad] and whether the driver is holding.

    Args:
        q_last_target: the target sent last cycle [rad].
        q_command: the latest LCM command [rad], or None if none arrived yet.
        fresh: whether that command is within its expiry.
        q_hold: where to hold when the command is stale or unusable (usually the last
            target, so the arm stops where it was sent) [rad].
        dt: time since the last target [s].
        limits: the step/velocity/range limits.
    """
    usable = (q_command is not None and fresh
              and np.all(np.isfinite(np.asarray(q_command, dtype=float))))
    goal = np.asarray(q_command, dtype=float) if usable else np.asarray(q_hold, dtype=float)
    return limit_step(q_last_target, goal, dt, limits), not usable
