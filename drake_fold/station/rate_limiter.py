"""A slew-rate limiter for commands (the Reflex's Dynamixel motors move at a finite speed)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem


def slew(previous: np.ndarray, target: np.ndarray, max_step: float) -> np.ndarray:
    """Move ``previous`` toward ``target`` by at most ``max_step`` per element.

    Non-finite targets are ignored (the previous value is kept).
    """
    prev = np.asarray(previous, float)
    tgt = np.asarray(target, float)
    tgt = np.where(np.isfinite(tgt), tgt, prev)
    return prev + np.clip(tgt - prev, -max_step, max_step)


class RateLimiter(LeafSystem):
    """Output follows the input at no more than ``max_rate`` per second (per element).

    Args:
        size: vector size.
        max_rate: slew limit [unit/s].
        period: update period [s].
        initial: initial output.
    """

    def __init__(self, size: int, max_rate: float, period: float, initial: np.ndarray):
        super().__init__()
        self._step = float(max_rate) * float(period)
        self._in = self.DeclareVectorInputPort("command", size)
        self._x = self.DeclareDiscreteState(np.asarray(initial, float))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("limited", self._x)

    def _update(self, context, discrete_state) -> EventStatus:
        x = context.get_discrete_state(self._x).get_value()
        discrete_state.get_mutable_vector(self._x).SetFromVector(
            slew(x, self._in.Eval(context), self._step))
        return EventStatus.Succeeded()
