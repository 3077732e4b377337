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
