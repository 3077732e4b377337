"""The constant-velocity motion model of a Kinect joint's Kalman filter (pure functions).

State ``x = [p_x, p_y, p_z, v_x, v_y, v_z]``; ``p⁺ = p + dt·v + dt²/2·u``, ``v⁺ = v + dt·u``
with white-noise acceleration of std σ_a (see :mod:`~.joint_filter`).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from drake_fold.kinematics import memoized

# Constant block patterns of F and Q (built once: a frame needs several F/Q per joint).
_I6 = np.eye(6)
_VEL_TO_POS = np.zeros((6, 6))
_VEL_TO_POS[:3, 3:] = np.eye(3)
_POS_POS, _POS_VEL, _VEL_VEL = np.zeros((6, 6)), np.zeros((6, 6)), np.zeros((6, 6))
_POS_POS[:3, :3] = np.eye(3)
_POS_VEL[:3, 3:] = _POS_VEL[3:, :3] = np.eye(3)
_VEL_VEL[3:, 3:] = np.eye(3)


def transition_matrix(dt: float) -> np.ndarray:
    """F (6×6) of the constant-velocity model for a step dt [s]."""
    return _I6 + dt * _VEL_TO_POS


def process_noise(dt: float, accel_std: float) -> np.ndarray:
    """Q (6×6) of the discrete white-noise-acceleration model (σ_a in filter units/s²)."""
    q = accel_std**2
    return (q * dt**4 / 4.0) * _POS_POS + (q * dt**3 / 2.0) * _POS_VEL + (q * dt**2) * _VEL_VEL


def input_matrix(dt: float) -> np.ndarray:
    """B (6×1): the constant input acts as an acceleration on every axis."""
    return np.array([[dt**2 / 2.0]] * 3 + [[dt]] * 3)


#: The last few (F, Q, B) of :func:`motion_model` by (dt, σ_a): a memo of a pure function.
_MODEL_MEMO: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
_MODEL_MEMO_SIZE = 4


def motion_model(dt: float, accel_std: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(transition_matrix(dt), process_noise(dt, accel_std), input_matrix(dt))`` for a step
    dt [s], read-only and remembered for the last few (dt, σ_a) (a frame stream's steps repeat).
    """
    return memoized(_MODEL_MEMO, _MODEL_MEMO_SIZE, (dt, accel_std), _read_only_model)


def _read_only_model(key: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dt, accel_std = key
    model = (transition_matrix(dt), process_noise(dt, accel_std), input_matrix(dt))
    for a in model:  # shared by every filter that takes it from the memo: never written
        a.flags.writeable = False
    return model


def gate_threshold(probability: float, dof: int = 3) -> float:
    """χ² quantile used as the squared-Mahalanobis gate [-]."""
    return float(chi2.ppf(probability, dof))
