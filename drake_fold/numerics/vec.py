"""Small-vector helpers for the per-tick cores.

NumPy's general functions spend microseconds in argument handling and dispatch on the 2-, 3-
and 7-vectors of a control period, several times their arithmetic. These give the same values
(bit for bit) without that overhead.
"""

from __future__ import annotations

import math

import numpy as np


def norm(v: np.ndarray) -> float:
    """Euclidean norm of a 1-D vector (array or sequence) [its unit].

    The value of ``float(np.linalg.norm(v))``, which for a real vector is also ``√(v·v)``.
    """
    if type(v) is not np.ndarray:
        v = np.asarray(v, dtype=float)
    return math.sqrt(v.dot(v))


def clip(v: np.ndarray, lo, hi) -> np.ndarray:
    """``np.clip(v, lo, hi)`` (elementwise; NaN stays NaN) as ``minimum(maximum(v, lo), hi)``."""
    return np.minimum(np.maximum(v, lo), hi)


def all_finite(v) -> bool:
    """``bool(np.isfinite(v).all())`` for an array, a sequence of numbers, or a number.

    Fast path: the sum of the entries (as Python floats: no floating-point warnings) is
    finite exactly when every entry is, unless it overflows, which the full test then settles.
    """
    if type(v) is np.ndarray:
        if math.isfinite(sum((v if v.ndim == 1 else v.ravel()).tolist())):
            return True
        return bool(np.isfinite(v).all())
    if type(v) is float:
        return math.isfinite(v)
    if type(v) is tuple or type(v) is list:
        try:
            if math.isfinite(sum(v)):
                return True
        except TypeError:
            pass
    return bool(np.isfinite(v).all())
