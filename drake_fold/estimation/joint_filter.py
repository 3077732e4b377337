"""A constant-velocity Kalman filter for one Kinect joint (pure numeric core, filterpy inside).

State ``x = [p_x, p_y, p_z, v_x, v_y, v_z]`` in filter units (metres × ``unit_scale``), model
``p⁺ = p + dt·v + dt²/2·u``, ``v⁺ = v + dt·u`` with white-noise acceleration of std σ_a:
``Q = σ_a² [[dt⁴/4 I, dt³/2 I], [dt³/2 I, dt² I]]``. Measurements are joint positions.

Inputs and outputs of :class:`JointFilter` are SI (metres, camera frame); the unit scale is
applied at the boundary so the ``original`` preset runs the seed's millimetre matrices as is.
"""

from __future__ import annotations

import dataclasses
from enum import IntEnum

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

from drake_fold.body import TrackingState
from drake_fold.config.estimation import TrackerConfig


class MeasurementResult(IntEnum):
    """What the filter did with a measurement."""

    ACCEPTED = 0
    INITIALISED = 1
    GATED = 2
    SKIPPED = 3  # NotTracked or NaN: predict only
    REACQUIRED = 4


def transition_matrix(dt: float) -> np.ndarray:
    """F (6×6) of the constant-velocity model for a step dt [s]."""
    F = np.eye(6)
    F[:3, 3:] = dt * np.eye(3)
    return F


def process_noise(dt: float, accel_std: float) -> np.ndarray:
    """Q (6×6) of the discrete white-noise-acceleration model (σ_a in filter units/s²)."""
    q = accel_std**2
    Q = np.zeros((6, 6))
    Q[:3, :3] = q * dt**4 / 4.0 * np.eye(3)
    Q[:3, 3:] = Q[3:, :3] = q * dt**3 / 2.0 * np.eye(3)
    Q[3:, 3:] = q * dt**2 * np.eye(3)
    return Q


def input_matrix(dt: float) -> np.ndarray:
    """B (6×1): the constant input acts as an acceleration on every axis."""
    return np.array([[dt**2 / 2.0]] * 3 + [[dt]] * 3)


def gate_threshold(probability: float, dof: int = 3) -> float:
    """χ² quantile used as the squared-Mahalanobis gate [-]."""
    return float(chi2.ppf(probability, dof))


@dataclasses.dataclass
class JointFilter:
    """One joint's filter plus its book-keeping (timestamps, rejections).

    Attributes:
        config: the tracker configuration (presets in drake_fold.config.estimation).
        kf: the filterpy filter (None until the first usable measurement).
        time: time of the filter state [s] (timestamp of the last processed frame).
        last_accepted_time: timestamp of the last accepted measurement [s].
        rejections: consecutive gated measurements.
    """

    config: TrackerConfig
    kf: KalmanFilter | None = None
    time: float = float("nan")
    last_accepted_time: float = float("-inf")
    rejections: int = 0
    _gate: float = 0.0

    def __post_init__(self) -> None:
        self._gate = gate_threshold(self.config.gate_probability)

    @property
    def initialised(self) -> bool:
        return self.kf is not None

    # -- internals -------------------------------------------------------------------------
    def _step_dt(self, t: float) -> float:
        if self.config.fixed_dt > 0.0:
            return self.config.fixed_dt
        return t - self.time

    def _initialise(self, z: np.ndarray, t: float) -> None:
        c = self.config
        kf = KalmanFilter(dim_x=6, dim_z=3, dim_u=1)
        kf.x = np.concatenate([z, np.zeros(3)]).reshape(6, 1)
        kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
        kf.R = c.measurement_var * np.eye(3)
        dt0 = c.fixed_dt if c.fixed_dt > 0.0 else 1.0 / 30.0
        if c.initial_covariance == "process_noise":
            kf.P = process_noise(dt0, c.accel_std)
        else:
            kf.P = np.diag([c.initial_position_var] * 3 + [c.initial_velocity_var] * 3)
        kf.F = transition_matrix(dt0)
        kf.Q = process_noise(dt0, c.accel_std)
        kf.B = input_matrix(dt0)
        self.kf = kf
        self.time = t
        self.last_accepted_time = t
        self.rejections = 0

    def _predict_to(self, t: float) -> None:
        dt = self._step_dt(t)
        if dt > 0.0:
            c = self.config
            u = np.array([[c.constant_input]]) if c.constant_input != 0.0 else None
            self.kf.predict(u=u, B=input_matrix(dt), F=transition_matrix(dt),
                            Q=process_noise(dt, c.accel_std))
        self.time = t

    # -- public ----------------------------------------------------------------------------
    def step(self, t: float, p_C: np.ndarray, tracking: int = TrackingState.Tracked) -> MeasurementResult:
        """Process one measurement taken at time t.

        Args:
            t: frame timestamp [s]; must increase (older or equal frames are ignored).
            p_C: measured joint position [m] (camera frame); NaN entries mean "no measurement".
            tracking: the joint's TrackingState.

        Returns:
            What was done with the measurement.
        """
        c = self.config
        p_C = np.asarray(p_C, dtype=float).reshape(3)
        usable = bool(np.all(np.isfinite(p_C)))
        if c.use_tracking_state and tracking == TrackingState.NotTracked:
            usable = False
        if self.kf is not None and not (t > self.time):
            return MeasurementResult.SKIPPED
        if self.kf is None or (c.use_tracking_state
                               and t - self.last_accepted_time > c.tracking_lost_after):
            # First measurement, or the track went stale: restart at the measurement.
            if not usable or (c.use_tracking_state and tracking != TrackingState.Tracked):
                if self.kf is not None:
                    self._predict_to(t)
                return MeasurementResult.SKIPPED
            self._initialise(p_C * c.unit_scale, t)
            return MeasurementResult.INITIALISED
        self._predict_to(t)
        if not usable:
            return MeasurementResult.SKIPPED
        z = (p_C * c.unit_scale).reshape(3, 1)
        R = c.measurement_var * np.eye(3)
        if c.use_tracking_state and tracking == TrackingState.Inferred:
            R = R * c.inferred_var_scale
        if c.gating:
            y = z - self.kf.H @ self.kf.x
            S = self.kf.H @ self.kf.P @ self.kf.H.T + R
            d2 = float((y.T @ np.linalg.solve(S, y)).item())
            if d2 > self._gate:
                self.rejections += 1
                if self.rejections >= c.reacquire_after:
                    self._initialise(z.ravel(), t)
                    return MeasurementResult.REACQUIRED
                return MeasurementResult.GATED
        self.kf.update(z, R=R)
        self.rejections = 0
        self.last_accepted_time = t
        return MeasurementResult.ACCEPTED

    def position(self) -> np.ndarray:
        """Filtered position [m] (camera frame); NaN before the first measurement."""
        if self.kf is None:
            return np.full(3, np.nan)
        return self.kf.x[:3, 0] / self.config.unit_scale

    def velocity(self) -> np.ndarray:
        """Filtered velocity [m/s] (camera frame); NaN before the first measurement."""
        if self.kf is None:
            return np.full(3, np.nan)
        return self.kf.x[3:, 0] / self.config.unit_scale

    def position_covariance(self) -> np.ndarray:
        """Position covariance (3×3) [m²]; NaN before the first measurement."""
        if self.kf is None:
            return np.full((3, 3), np.nan)
        return self.kf.P[:3, :3] / self.config.unit_scale**2

    def predict_position(self, horizon: float) -> np.ndarray:
        """Position [m] extrapolated ``horizon`` seconds past the filter time (constant velocity)."""
        return self.position() + horizon * self.velocity()
