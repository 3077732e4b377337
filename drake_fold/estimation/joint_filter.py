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

from drake_fold.config.estimation import TrackerConfig
from drake_fold.estimation.joint_model import (
    gate_threshold,
    input_matrix,
    motion_model,
    process_noise,
    transition_matrix,
)
from drake_fold.kinect_bodies import TrackingState
from drake_fold.numerics import diagonal_linalg, vec
from drake_fold.numerics.fast_copy import copy_kalman, fast_deepcopy

#: The measurement covariance's shape (3×3 identity, scaled by the variance).
_I3 = np.eye(3)


class MeasurementResult(IntEnum):
    """What the filter did with a measurement."""

    ACCEPTED = 0
    INITIALISED = 1
    GATED = 2
    SKIPPED = 3  # NotTracked or NaN: predict only
    REACQUIRED = 4
    MANOEUVRE = 5  # gated measurements re-validated as real motion and replayed


#: :meth:`JointFilter.copy` per attribute ("shared": never changed in place, e.g. the anchor's
#: and output shift's arrays; "own": copied). A new attribute must be added (tested).
COPY_FIELDS = dict.fromkeys(("config", "time", "last_accepted_time", "rejections", "manoeuvring",
                             "manoeuvre_start", "_gate", "_confirm", "_anchor", "onset_weight",
                             "_output_shift"), "shared") | {"kf": "own", "_pending": "own"}


@dataclasses.dataclass
class JointFilter:
    """One joint's filter plus its book-keeping (timestamps, rejections).

    Attributes:
        config: the tracker configuration (presets in drake_fold.config.estimation).
        kf: the filterpy filter (None until the first usable measurement).
        time: time of the filter state [s] (timestamp of the last processed frame).
        last_accepted_time: timestamp of the last accepted measurement [s].
        rejections: consecutive gated measurements.
        manoeuvring: True while a re-validated fast motion is tracked (σ_a = manoeuvre_accel_std).
    """

    config: TrackerConfig
    kf: KalmanFilter | None = None
    time: float = float("nan")
    last_accepted_time: float = float("-inf")
    rejections: int = 0
    manoeuvring: bool = False
    manoeuvre_start: float = float("nan")
    _gate: float = 0.0
    _confirm: float = 0.0
    #: (x, P, time) of the filter before the first of the current run of gated measurements.
    _anchor: tuple[np.ndarray, np.ndarray, float] | None = None
    #: The current run of gated measurements: (time, z (3×1), R (3×3), innovation (3,)).
    _pending: list = dataclasses.field(default_factory=list)
    #: Weight w of the last frame's measurement in the output (onset mixture), 0 otherwise.
    onset_weight: float = 0.0
    #: Output offset w·y from the filter state and the mixture's extra position covariance
    #: (filter units); None when the output is the filter state.
    _output_shift: tuple[np.ndarray, np.ndarray] | None = None

    def __deepcopy__(self, memo):
        # Drake copies the state at every update: skip copy.deepcopy's generic machinery.
        return fast_deepcopy(self, memo)

    def copy(self) -> JointFilter:
        """An independent copy (:data:`COPY_FIELDS`): the filterpy filter by
        :func:`~.fast_copy.copy_kalman`, the pending run (it grows in place) as a new list."""
        new = object.__new__(JointFilter)
        d = new.__dict__
        d.update(self.__dict__)
        if self.kf is not None:
            d["kf"] = copy_kalman(self.kf)
        d["_pending"] = list(self._pending)
        return new

    def __post_init__(self) -> None:
        self._gate = gate_threshold(self.config.gate_probability)
        self._confirm = gate_threshold(self.config.manoeuvre_confirm_probability)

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
        kf.inv = diagonal_linalg.inverse  # S is diagonal: uncoupled axes, isotropic R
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
        self.manoeuvring = False
        self._pending = []

    def _accel_std(self) -> float:
        c = self.config
        return c.manoeuvre_accel_std if self.manoeuvring else c.accel_std

    def _predict_to(self, t: float) -> None:
        dt = self._step_dt(t)
        if dt > 0.0:
            c = self.config
            u = np.array([[c.constant_input]]) if c.constant_input != 0.0 else None
            kf = self.kf
            # The model as the filter's own F, Q, B (predict then takes them without argument
            # checks); frames come at one rate, so they are usually the remembered ones.
            kf.F, kf.Q, kf.B = motion_model(dt, self._accel_std())
            kf.predict(u=u)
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
        self.onset_weight, self._output_shift = 0.0, None
        usable = vec.all_finite(p_C)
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
        if self.rejections == 0 and c.manoeuvre_detection:
            self._anchor = (self.kf.x.copy(), self.kf.P.copy(), self.time)
        self._predict_to(t)
        if not usable:
            return MeasurementResult.SKIPPED
        z = (p_C * c.unit_scale).reshape(3, 1)
        R = c.measurement_var * _I3
        if c.use_tracking_state and tracking == TrackingState.Inferred:
            R = R * c.inferred_var_scale
        if c.gating:
            # H = [I 0]: the innovation and its covariance without the matrix products.
            y = z - self.kf.x[:3]
            S = self.kf.P[:3, :3] + R
            d2 = float((y.T @ diagonal_linalg.solve(S, y)).item())
            outside = d2 > self._gate
            # A measurement inside the gate that continues a gated run is gated with it (never
            # soft-gated: its d² says nothing about how far it is from the truth).
            in_run = not outside and self._continues_gated_run(z)
            if outside and self.manoeuvring and c.manoeuvre_soft_gate:
                # While manoeuvring a miss is as likely a sharp turn as a spike: instead of
                # coasting at the manoeuvre's speed, update with R inflated so that the
                # normalised innovation sits on the gate (a bounded, Huber-like pull).
                R = R * (d2 / self._gate) ** c.manoeuvre_soft_power
            elif outside or in_run:
                self.rejections += 1
                if c.manoeuvre_detection and self._anchor is not None:
                    self._pending.append((t, z, R, y.ravel()))
                    if self._is_manoeuvre():
                        self._replay_pending()
                        return MeasurementResult.MANOEUVRE
                if self.rejections >= c.reacquire_after:
                    self._initialise(z.ravel(), t)
                    return MeasurementResult.REACQUIRED
                if c.onset_prior > 0.0 and len(self._pending) == 1:
                    self._mix_output(y.ravel(), S, R)
                return MeasurementResult.GATED
        self.kf.R = R  # (update then takes it without argument checks)
        self.kf.update(z)
        self._accepted(t)
        return MeasurementResult.ACCEPTED

    def _continues_gated_run(self, z: np.ndarray) -> bool:
        """Does a measurement inside the gate belong to the current run of gated ones?

        True when ``spike_plateau_gating`` is on, a run is pending and ``z`` lies nearer the
        run's last measurement than the coasting prediction: a spike still held (the
        gate widened while the filter coasted), or a move onset going on, which the onset
        test then confirms. A measurement back near the prediction ends the run as before.
        """
        if not (self.config.spike_plateau_gating and self._pending):
            return False
        z_last = self._pending[-1][1]
        return float(np.sum((z - z_last) ** 2)) < float(np.sum((z - self.kf.x[:3]) ** 2))

    def _accepted(self, t: float) -> None:
        self.rejections = 0
        self.last_accepted_time = t
        self._pending = []
        c = self.config
        if self.manoeuvring and (np.linalg.norm(self.kf.x[3:, 0]) < c.manoeuvre_exit_speed
                                 or t - self.manoeuvre_start > c.manoeuvre_max_duration):
            self.manoeuvring = False

    def onset_mixture_weight(self, y: np.ndarray, S: np.ndarray) -> float:
        """Posterior probability w [-] that a first gated innovation is a real move onset.

        Two hypotheses for a measurement outside the gate whose jump is physically plausible
        (``|y| / Δt ≤ onset_max_speed``, Δt the time since the state before it):

        * move (prior ``onset_prior`` = p): the hand accelerated; the innovation is Gaussian with
          the covariance the prediction would have had under the manoeuvre process noise,
          ``S_move = S + H (Q(Δt, manoeuvre_accel_std) − Q(Δt, accel_std)) Hᵀ``;
        * spike (prior 1 − p): the Kinect put the joint somewhere wrong; the innovation is
          uniform over the ball of plausible jumps, radius ``onset_max_speed·Δt``.

        ``onset_mixture = "likelihood"`` gives ``w = p·L_move / (p·L_move + (1 − p)·L_spike)``;
        ``"constant"`` gives ``w = p`` (the likelihoods ignored). An implausible jump gives 0.

        Args:
            y: innovation against the coasting prediction (3,) [filter units].
            S: innovation covariance of the coasting prediction (3×3) [filter units²].
        """
        c = self.config
        elapsed = self.time - self._anchor[2]
        radius = c.onset_max_speed * elapsed
        if elapsed <= 0.0 or float(np.linalg.norm(y)) > radius:
            return 0.0
        p = c.onset_prior
        if c.onset_mixture == "constant":
            return p
        dQ = process_noise(elapsed, c.manoeuvre_accel_std) - process_noise(elapsed, c.accel_std)
        S_move = S + dQ[:3, :3]
        d2 = float(y @ np.linalg.solve(S_move, y))
        log_move = -0.5 * (d2 + np.log(np.linalg.det(2.0 * np.pi * S_move)))
        log_spike = -np.log(4.0 / 3.0 * np.pi * radius**3)
        # w = 1 / (1 + (1 − p)/p · L_spike/L_move), in logs (L_move underflows for big jumps).
        if p >= 1.0:
            return 1.0
        log_odds = np.log(p / (1.0 - p)) + log_move - log_spike
        return float(1.0 / (1.0 + np.exp(-np.clip(log_odds, -700.0, 700.0))))

    def _mix_output(self, y: np.ndarray, S: np.ndarray, R: np.ndarray) -> None:
        """Output the two-hypothesis posterior mean on a first gated frame (state untouched).

        Under "move" the position is the measurement (covariance R), under "spike" the
        prediction (covariance P): the mean is ``prediction + w·y`` and the covariance
        ``(1 − w) P + w R + w (1 − w) y yᵀ``. The filter state stays the prediction; if the
        next frames confirm the onset, the run is replayed from the state before it.
        """
        w = self.onset_mixture_weight(y, S)
        if w <= 0.0:
            return
        P = self.kf.P[:3, :3]
        self.onset_weight = w
        self._output_shift = (w * y, -w * P + w * R + w * (1.0 - w) * np.outer(y, y))

    def _is_manoeuvre(self) -> bool:
        """Is the current run of gated measurements a real move rather than a spike?"""
        if self.config.onset_confirmation:
            return self._is_onset()
        return self._is_growing()

    def _is_onset(self) -> bool:
        """Did the measurement keep going in the direction of the first gated jump?

        The decision is made from the second gated frame on (a one-frame delay; the run is then
        replayed from the state before it, so the estimate catches up at once). With y₁ the
        innovation of the first gated frame and y_k the latest one, both against the coasting
        prediction, a move onset advances: ``(y_k − y₁)·ŷ₁ ≥ onset_min_advance`` (the hand went
        on beyond the first gated position). A spike does not: a plateau (jump, stay, return)
        leaves y_k − y₁ at the noise of two frames, and a spike that returns makes it point
        back. A first jump faster than ``onset_max_speed`` is a spike whatever follows.
        """
        if len(self._pending) < 2:
            return False
        c = self.config
        t1, y1 = self._pending[0][0], self._pending[0][3]
        n1 = float(np.linalg.norm(y1))
        elapsed = t1 - self._anchor[2]
        if n1 <= 0.0 or elapsed <= 0.0 or n1 / elapsed > c.onset_max_speed:
            return False
        advance = float((self._pending[-1][3] - y1) @ y1) / n1
        return advance >= c.onset_min_advance

    def _is_growing(self) -> bool:
        """Do the gated measurements so far keep moving away from the coasting prediction?

        A spike (a joint jumping to a wrong place for 1–3 frames) leaves the innovation of the
        following frames about equal to the first one (a plateau) or sends it back (the joint
        returns); a real fast motion the filter did not expect makes it grow along the same
        direction (≈ 2× after one more frame for a velocity step, more when accelerating).
        """
        if len(self._pending) < 2:
            return False
        y1, yk = self._pending[0][3], self._pending[-1][3]
        n1 = float(y1 @ y1)
        if n1 <= 0.0:
            return False
        c = self.config
        growth = float(yk @ y1) / n1
        across = float(np.linalg.norm(yk - growth * y1))
        if growth < c.manoeuvre_growth or across > c.manoeuvre_spread * np.linalg.norm(yk):
            return False
        # The change must be beyond the measurement noise of the two frames (a plateau spike
        # changes only by that noise).
        dy = (yk - y1).reshape(3, 1)
        d2 = float((dy.T @ np.linalg.solve(self._pending[0][2] + self._pending[-1][2], dy)).item())
        return d2 > self._confirm

    def _replay_pending(self) -> None:
        """Re-anchor: restart from the state before the gated run and re-run its measurements
        with the manoeuvre process noise, ungated."""
        x, P, t0 = self._anchor
        self.kf.x, self.kf.P, self.time = x.copy(), P.copy(), t0
        if not self.manoeuvring:
            self.manoeuvring, self.manoeuvre_start = True, self._pending[0][0]
        pending, self._pending = self._pending, []
        for tk, zk, Rk, _ in pending:
            self._predict_to(tk)
            self.kf.update(zk, R=Rk)
        self._accepted(pending[-1][0])

    def position(self) -> np.ndarray:
        """Filtered position [m] (camera frame); NaN before the first measurement."""
        if self.kf is None:
            return np.full(3, np.nan)
        p = self.kf.x[:3, 0]
        if self._output_shift is not None:
            p = p + self._output_shift[0]
        return p / self.config.unit_scale

    def velocity(self) -> np.ndarray:
        """Filtered velocity [m/s] (camera frame); NaN before the first measurement."""
        if self.kf is None:
            return np.full(3, np.nan)
        return self.kf.x[3:, 0] / self.config.unit_scale

    def position_covariance(self) -> np.ndarray:
        """Position covariance (3×3) [m²]; NaN before the first measurement."""
        if self.kf is None:
            return np.full((3, 3), np.nan)
        P = self.kf.P[:3, :3]
        if self._output_shift is not None:
            P = P + self._output_shift[1]
        return P / self.config.unit_scale**2

    def predict_position(self, horizon: float) -> np.ndarray:
        """Position [m] extrapolated ``horizon`` seconds past the filter time (constant velocity)."""
        return self.position() + horizon * self.velocity()
