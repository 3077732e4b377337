"""Fast deep copies of the estimators' states (Drake copies abstract state at every update).

Drake clones an abstract state value each time an unrestricted update runs; for a Python object
that is :func:`copy.deepcopy`, whose generic machinery costs far more than the arrays it copies
(a filterpy ``KalmanFilter`` holds about twenty small arrays). :func:`fast_deepcopy` copies an
object's ``__dict__`` directly: arrays by ``ndarray.copy``, containers element by element,
filterpy filters field by field; configuration dataclasses (``drake_fold.config``), which are
never changed after loading, are shared.

:class:`Snapshot` avoids most copies instead: a state value that is never changed once stored
(copy on write), so Drake's copies of it are free and an update copies only what it changes.
"""

from __future__ import annotations

import copy
import enum

import numpy as np
from filterpy.kalman import KalmanFilter

_IMMUTABLE = (int, float, bool, str, bytes, type(None), enum.Enum, complex, np.generic)


def _is_config(value: object) -> bool:
    return type(value).__module__.startswith("drake_fold.config")


def copy_value(value, memo: dict):
    """A deep copy of ``value`` for the estimator states (see the module docstring)."""
    if isinstance(value, np.ndarray):  # the common case first
        return value.copy()
    if isinstance(value, _IMMUTABLE):
        return value
    if isinstance(value, dict):
        return {k: copy_value(v, memo) for k, v in value.items()}
    if isinstance(value, list):
        return [copy_value(v, memo) for v in value]
    if isinstance(value, tuple):
        return tuple(copy_value(v, memo) for v in value)
    if isinstance(value, KalmanFilter):
        return copy_kalman(value)
    if _is_config(value) or (callable(value) and not hasattr(value, "__dict__")):
        return value
    return copy.deepcopy(value, memo)


def copy_kalman(kf: KalmanFilter) -> KalmanFilter:
    """A filterpy filter that shares its arrays with ``kf`` (copy on write by construction).

    filterpy's ``predict`` and ``update`` never write into an array: they bind new ones
    (``self.x = ...``, ``self.P = ...``), and no drake_fold code writes into a filter's array
    either (tested in ``tests/test_numerics.py``), so the copy and the original diverge
    safely while costing one dict copy instead of about twenty array copies.
    """
    new = object.__new__(KalmanFilter)
    new.__dict__.update(kf.__dict__)
    return new


def fast_deepcopy(obj, memo: dict | None = None):
    """A new object of ``type(obj)`` whose attributes are :func:`copy_value` copies."""
    memo = {} if memo is None else memo
    if id(obj) in memo:
        return memo[id(obj)]
    new = object.__new__(type(obj))
    memo[id(obj)] = new
    d = new.__dict__
    for k, v in obj.__dict__.items():
        d[k] = copy_value(v, memo)
    return new


class Snapshot:
    """An abstract-state value frozen by contract: copy on write for a Drake Context.

    Drake copies a system's abstract state around every unrestricted update (into the scratch
    state before the handler, and back after it). A Snapshot's copy is the Snapshot itself,
    which is sound because no code changes a stored snapshot's value: an update takes
    :meth:`thaw` (a deep copy), changes that, and stores ``Snapshot(new)``.

    Args:
        value: the state; the snapshot owns it from now on.
    """

    __slots__ = ("value",)

    def __init__(self, value) -> None:
        self.value = value

    def __deepcopy__(self, memo) -> Snapshot:
        return self

    def thaw(self):
        """A private deep copy of the value, to change and store in a new Snapshot."""
        return copy.deepcopy(self.value)
