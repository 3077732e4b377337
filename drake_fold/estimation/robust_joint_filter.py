"""An outlier-robust constant-velocity filter for one Kinect joint (the default tracker's core).

Model as in :mod:`~.joint_filter` (state ``[p, v]``, white-noise acceleration σ_a, filterpy's
``KalmanFilter``), with three changes to the measurement step:

* **Student-t weighted update.** With innovation ``y = z − p̂``, ``S = P_pp + R`` and
  ``d² = yᵀ S⁻¹ y``, the measurement enters with ``R / w``, ``w = (ν + 3) / (ν + d²)``: the
  one-step variational-Bayes update of a Student-t measurement noise with ν degrees of
  freedom (Roth, Özkan & Gustafsson, "A Student's t filter for heavy tailed process and
  measurement noise", ICASSP 2013; Agamennoni, Nieto & Nebot, "Approximate inference in
  state-space models with heavy-tailed noise", IEEE TSP 2012). Small innovations get w ≈ 1
  (a plain Kalman update); a spike's pull on the state falls as 1/|y| (redescending).
* **Rejection with a bounded coast.** A measurement beyond the χ²(3) gate is an outlier: it is
  not used (ν = ∞ would still give it weight), and the prediction over that frame uses the
  velocity damped by ``coast_velocity_decay`` ρ per frame. While outliers last the estimate
  stays within ``|v|·Δt·ρ/(1 − ρ)`` of the last accepted state: it never free-runs on a
  velocity nothing confirms.
* **M-of-M confirmation.** When ``confirm_frames`` consecutive outliers agree with each other
  (a least-squares constant-velocity line through them has every residual below
  ``confirm_radius``), they are a real shift or move: the filter restarts at the last of them
  with the line's slope as velocity. A shift that three frames agree on is so
  accepted on its third frame, a delay of two frames; a spike of one or two frames, or
  outliers that scatter, never is. The restart takes the last measurement as position.
* **Manoeuvre hypothesis in the output.** While outliers are rejected, the last
  ``confirm_frames − 1`` of them are also scored as a real move from the last accepted state (a
  CV filter with σ_a ``mixture_accel_std``) against being outliers (uniform in a ball of
  ``mixture_spike_radius``); the reported position is the two-hypothesis posterior mean
  ``(1 − w)·coast + w·move``. The state itself still coasts, so nothing is learnt from them.

Inputs and outputs are SI (metres, camera frame), as for :class:`~.joint_filter.JointFilter`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from filterpy.kalman import KalmanFilter

from drake_fold.config.estimation import TrackerConfig
from drake_fold.estimation.joint_filter import MeasurementResult
from drake_fold.estimation.joint_model import gate_threshold, motion_model, process_noise
from drake_fold.kinect_bodies import TrackingState
from drake_fold.numerics import diagonal_linalg, vec
from drake_fold.numerics.fast_copy import copy_kalman, fast_deepcopy

_I3 = np.eye(3)
_H = np.hstack([np.eye(3), np.zeros((3, 3))])

#: :meth:`RobustJointFilter.copy` per attribute ("shared": never changed in place; "own":
#: copied). A new attribute must be added (tested).
COPY_FIELDS = dict.fromkeys(("config", "time", "last_accepted_time", "rejections", "_gate",
                             "weight", "_previous", "_accepted", "_output_offset"), "shared") | {
                                 "kf": "own", "_run": "own"}


def student_t_weight(d2: float, dof: float) -> float:
    """Weight w ∈ (0, 1] of a 3-D measurement with squared Mahalanobis innovation d² [-]
    under Student-t noise of ``dof`` degrees of freedom (``inf``: Gaussian, w = 1)."""
    if not np.isfinite(dof):
        return 1.0
    return (dof + 3.0) / (dof + d2)


def fit_line(times: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares constant-velocity line through (times (m,), points (m, 3)).

    Returns:
        (position at the last time (3,), velocity (3,), largest residual distance).
    """
    tau = times - times[-1]
    A = np.column_stack([np.ones_like(tau), tau])
    coef, *_ = np.linalg.lstsq(A, points, rcond=None)
    residual = points - A @ coef
    return coef[0], coef[1], float(np.sqrt(np.max(np.sum(residual**2, axis=1))))


@dataclasses.dataclass
class RobustJointFilter:
    """One joint's Student-t weighted constant-velocity filter and its book-keeping.

    Attributes:
        config: the tracker configuration (``filter_model = "student_t"``).
        kf: the filterpy filter (None until the first usable measurement).
        time: time of the filter state [s].
        last_accepted_time: timestamp of the last accepted measurement [s].
        rejections: consecutive outliers.
        weight: Student-t weight of the last measurement used (0 when it was rejected).
    """

    config: TrackerConfig
    kf: KalmanFilter | None = None
    time: float = float("nan")
    last_accepted_time: float = float("-inf")
    rejections: int = 0
    weight: float = 0.0
    _gate: float = 0.0
    #: The current run of outliers: (time [s], z (3,) [filter units]).
    _run: list = dataclasses.field(default_factory=list)
    #: The track a confirmation replaced, (x, P, time), while the new one is provisional
    #: (until it accepts a measurement): a measurement back in its gate restores it.
    _previous: tuple | None = None
    #: The last accepted posterior (x, P, time) [filter units, s].
    _accepted: tuple | None = None
    #: Added to the state's position in :meth:`position` (the manoeuvre hypothesis' share of
    #: the output while outliers are rejected) [filter units]; None = nothing.
    _output_offset: np.ndarray | None = None

    def __post_init__(self) -> None:
        self._gate = gate_threshold(self.config.gate_probability)

    def __deepcopy__(self, memo):
        return fast_deepcopy(self, memo)

    def copy(self) -> RobustJointFilter:
        """An independent copy (:data:`COPY_FIELDS`)."""
        new = object.__new__(RobustJointFilter)
        d = new.__dict__
        d.update(self.__dict__)
        if self.kf is not None:
            d["kf"] = copy_kalman(self.kf)
        d["_run"] = list(self._run)
        return new

    @property
    def initialised(self) -> bool:
        return self.kf is not None

    # -- internals -------------------------------------------------------------------------
    def _initialise(self, z: np.ndarray, t: float, v: np.ndarray | None = None,
                    position_var: float | None = None) -> None:
        c = self.config
        kf = KalmanFilter(dim_x=6, dim_z=3)
        kf.x = np.concatenate([z, np.zeros(3) if v is None else v]).reshape(6, 1)
        kf.H = _H.copy()
        kf.R = c.measurement_var * _I3
        kf.inv = diagonal_linalg.inverse
        p_var = c.initial_position_var if position_var is None else position_var
        kf.P = np.diag([p_var] * 3 + [c.initial_velocity_var] * 3)
        kf.F, kf.Q, _ = motion_model(1.0 / 30.0, c.accel_std)
        self.kf = kf
        self.time = t
        self.last_accepted_time = t
        self.rejections = 0
        self.weight = 1.0
        self._run = []
        self._previous = None
        self._accepted = (kf.x, kf.P, t)

    def _predict(self, dt: float) -> None:
        kf = self.kf
        kf.F, kf.Q, _ = motion_model(dt, self.config.accel_std)
        kf.predict()

    def _coasted(self, x0: np.ndarray, P0: np.ndarray, dt: float
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The prediction from (x0, P0) over dt [s] with the velocity damped by ρ."""
        rho = self.config.coast_velocity_decay
        F = np.eye(6)
        F[:3, 3:] = rho * dt * _I3
        F[3:, 3:] = rho * _I3
        Q = process_noise(dt, self.config.accel_std)
        return F @ x0, F @ P0 @ F.T + self.config.coast_noise_scale * Q

    def _coast(self, x0: np.ndarray, P0: np.ndarray, dt: float) -> None:
        """Replace the prediction from (x0, P0) by one with the velocity damped by ρ."""
        self.kf.x, self.kf.P = self._coasted(x0, P0, dt)

    def _run_agrees(self) -> np.ndarray | None:
        """Velocity of the line through the last ``confirm_frames`` outliers when every one lies
        within ``confirm_radius`` of it, else None."""
        c = self.config
        m = c.confirm_frames
        if len(self._run) < m:
            return None
        run = self._run[-m:]
        times = np.array([r[0] for r in run])
        points = np.array([r[1] for r in run])
        _, v, worst = fit_line(times, points)
        if worst > c.confirm_radius * c.unit_scale:
            return None
        return v

    # -- public ----------------------------------------------------------------------------
    def step(self, t: float, p_C: np.ndarray, tracking: int = TrackingState.Tracked,
             suspect: bool = False) -> MeasurementResult:
        """Process one measurement taken at time t.

        Args:
            t: frame timestamp [s]; older or equal frames are ignored.
            p_C: measured joint position [m] (camera frame); NaN entries mean "no measurement".
            tracking: the joint's TrackingState.
            suspect: the caller knows the measurement is wrong (a joint merged onto another):
                it is rejected like an outlier but never confirms a shift or restarts a track.

        Returns:
            What was done with the measurement.
        """
        c = self.config
        self._output_offset = None
        p_C = np.asarray(p_C, dtype=float).reshape(3)
        usable = vec.all_finite(p_C)
        if c.use_tracking_state and tracking == TrackingState.NotTracked:
            usable = False
        tracked = not c.use_tracking_state or tracking == TrackingState.Tracked
        if self.kf is None:
            if not usable or suspect or not tracked:
                return MeasurementResult.SKIPPED
            self._initialise(p_C * c.unit_scale, t)
            return MeasurementResult.INITIALISED
        if not (t > self.time):
            return MeasurementResult.SKIPPED
        stale = c.use_tracking_state and t - self.last_accepted_time > c.tracking_lost_after
        if stale and self.rejections == 0 and usable and tracked and not suspect:
            # Lost for want of measurements (not for rejecting them): restart at once.
            self._initialise(p_C * c.unit_scale, t)
            return MeasurementResult.INITIALISED
        dt = t - self.time
        x0, P0 = self.kf.x, self.kf.P  # filterpy binds new arrays: no copy needed
        self._predict(dt)
        self.time = t
        if not usable:
            # No measurement: coast as for a rejected one; confirmation needs consecutive frames.
            self._run = []
            self._coast(x0, P0, dt)
            return MeasurementResult.SKIPPED
        z = p_C * c.unit_scale
        R = c.measurement_var * _I3
        if c.use_tracking_state and tracking == TrackingState.Inferred:
            R = R * c.inferred_var_scale
        y = z - self.kf.x[:3, 0]
        d2 = float(y @ diagonal_linalg.solve(self.kf.P[:3, :3] + R, y))
        if suspect or stale or (c.gating and d2 > self._gate):
            # Rejected (a stale track lost by rejections restarts only on confirmation).
            self.rejections += 1
            self.weight = 0.0
            manoeuvre = None
            if suspect:
                self._run = []
            else:
                if self._restore_previous(t, z, R):
                    return MeasurementResult.ACCEPTED
                self._run.append((t, z))
                v = self._run_agrees()
                manoeuvre = None if v is not None else self._manoeuvre_hypothesis(R)
                if v is not None:
                    replaced = (x0, P0, t - dt)
                    self._initialise(z, t, v=v, position_var=float(R[0, 0]))
                    self._previous = replaced
                    return MeasurementResult.REACQUIRED
            self._coast(x0, P0, dt)
            if not suspect and manoeuvre is not None:
                w, p_m = manoeuvre
                self._output_offset = w * (p_m - self.kf.x[:3, 0])
            return MeasurementResult.GATED
        w = student_t_weight(d2, c.student_dof)
        self.weight = w
        self.kf.R = R / w
        self.kf.update(z.reshape(3, 1))
        self.rejections = 0
        self._run = []
        self._previous = None
        self.last_accepted_time = t
        self._accepted = (self.kf.x, self.kf.P, t)
        return MeasurementResult.ACCEPTED

    def _manoeuvre_hypothesis(self, R: np.ndarray) -> tuple[float, np.ndarray] | None:
        """The two hypotheses about the last m = ``confirm_frames − 1`` outliers of the run.

        H_move: they are real and the hand accelerated since the last accepted state (a
        constant-velocity Kalman filter with the larger σ_a ``mixture_accel_std`` started at
        the last accepted posterior takes them in turn; each innovation must be inside the χ²
        gate, else None is returned); H_out: they are outliers, each uniform in a ball of
        radius ``mixture_spike_radius``. With prior π = ``mixture_prior`` of H_move, its
        posterior probability is ``w = π L_move / (π L_move + (1 − π) L_out)``.

        Returns:
            (w, position of H_move's posterior [filter units]) or None.
        """
        c = self.config
        m = c.confirm_frames - 1
        if c.mixture_accel_std <= 0.0 or len(self._run) < m or self._accepted is None:
            return None
        x, P, t0 = self._accepted
        log_move = 0.0
        for t, z in self._run[-m:]:
            F, Q, _ = motion_model(t - t0, c.mixture_accel_std)
            x, P = F @ x, F @ P @ F.T + Q
            S = P[:3, :3] + R
            S_inv = np.linalg.inv(S)
            y = z - x[:3, 0]
            d2 = float(y @ S_inv @ y)
            if d2 > self._gate:
                return None
            log_move -= 0.5 * (d2 + np.log(np.linalg.det(2.0 * np.pi * S)))
            K = P[:, :3] @ S_inv
            x = x + K @ y.reshape(3, 1)
            P = P - K @ P[:3, :]
            t0 = t
        volume = 4.0 / 3.0 * np.pi * (c.mixture_spike_radius * c.unit_scale) ** 3
        log_out = -m * np.log(volume)
        prior = c.mixture_prior
        w = 1.0 / (1.0 + np.exp(np.clip(log_out - log_move, -700.0, 700.0))
                   * (1.0 - prior) / prior) if prior > 0.0 else 0.0
        return float(w), x[:3, 0]

    def _restore_previous(self, t: float, z: np.ndarray, R: np.ndarray) -> bool:
        """While a confirmed restart is provisional, an outlier inside the gate of the track
        it replaced (coasted to t) means the confirmed run was a spike held for a few frames:
        go back to that track and update it with z. True if so."""
        if self._previous is None:
            return False
        x, P, t0 = self._previous
        self._previous = None
        x, P = self._coasted(x, P, t - t0)
        y = z - x[:3, 0]
        d2 = float(y @ diagonal_linalg.solve(P[:3, :3] + R, y))
        if d2 > self._gate:
            return False
        self.kf.x, self.kf.P = x, P
        self.kf.R = R / student_t_weight(d2, self.config.student_dof)
        self.kf.update(z.reshape(3, 1))
        self.rejections = 0
        self._run = []
        self.last_accepted_time = t
        self._accepted = (self.kf.x, self.kf.P, t)
        return True

    def position(self) -> np.ndarray:
        """Filtered position [m] (camera frame); NaN before the first measurement."""
        if self.kf is None:
            return np.full(3, np.nan)
        if self._output_offset is not None:
            return (self.kf.x[:3, 0] + self._output_offset) / self.config.unit_scale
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
        """Position [m] extrapolated ``horizon`` seconds past the filter time."""
        return self.position() + horizon * self.velocity()
