"""Wrist F/T processing: tare, tool gravity compensation, Kalman smoothing, rotation to world.

Measured: ``w_S = [f; τ]`` the tool side exerts on the sensor, about the sensor origin,
expressed in the sensor frame S (orientation of the LWR flange, drake_fold.kinematics). For a
static tool of mass m with centre of mass c_S, ``f_S = m·g_S`` and ``τ_S = c_S × f_S`` with
``g_S = R_WSᵀ [0, 0, −g]``. The tare stores ``bias = mean(w_S − gravity(q))`` over the first
samples (or after a request), so ``w_contact = w_S − bias − gravity(q)`` is the wrench due to
everything else (the person pulling the cloth, contact with the table).

Inertial compensation: while the arm accelerates, the sensor also carries the tool's
d'Alembert force, ``f_S = m·R_WSᵀ (g_W − a_W)`` and ``τ_S = c_S × f_S``, with ``a_W`` the
acceleration of the tool's centre of mass. :class:`PointAccelerationEstimator` takes ``a_W`` as
the second difference of the COM's position (forward kinematics of the measured joints) over the
filter's own sample times, through a two-pole low-pass. The angular terms ``I·α + ω × I·ω`` are
neglected: for the ≈ 1 kg gripper (I ≈ 3·10⁻³ kg·m²) at the task's ≲ 3 rad/s² and ≲ 1 rad/s
they are ≲ 0.01 N·m, below the sensor's torque noise, and the task uses only the force.

Smoothing: filterpy's KalmanFilter on a random walk of the six wrench components (F = H = I,
diagonal Q and R, started at the random walk's steady-state posterior).

:class:`WrenchFilterCore` is the pure core; :class:`WrenchFilter` the Drake LeafSystem.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drake_fold import kinematics
from drake_fold.config.estimation import WrenchFilterConfig
from drake_fold.config.validation import validate
from drake_fold.numerics import diagonal_linalg, vec
from drake_fold.numerics.fast_copy import Snapshot, copy_kalman
from drake_fold.port_read import eval_or


def gravity_wrench_S(R_WS: np.ndarray, masses: list[tuple[float, np.ndarray]],
                     g: float) -> np.ndarray:
    """Wrench [f; τ] (6) that point masses hanging beyond the sensor exert on it [N, N·m].

    Args:
        R_WS: sensor orientation in the world (3×3).
        masses: (mass [kg], position in S [m]) pairs.
        g: gravity magnitude [m/s²] (world −z).
    """
    ng = -g
    g0, g1, g2 = (ng * float(x) for x in R_WS[2])  # R_WSᵀ [0, 0, −g]
    w = [0.0] * 6
    for m, c in masses:
        f0, f1, f2 = m * g0, m * g1, m * g2
        c0, c1, c2 = float(c[0]), float(c[1]), float(c[2])
        w[0] += f0
        w[1] += f1
        w[2] += f2
        w[3] += c1 * f2 - c2 * f1
        w[4] += c2 * f0 - c0 * f2
        w[5] += c0 * f1 - c1 * f0
    return np.array(w)


def cross3(a, b) -> np.ndarray:
    """a × b for two 3-vectors (``np.cross`` costs ~10× more for one pair)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def sensor_rotation(q: np.ndarray, arm: kinematics.ArmSpec = kinematics.LWR4) -> np.ndarray:
    """R_WS (3×3): the sensor has the flange orientation."""
    return kinematics.flange_pose(q, arm)[0]


def sensor_pose(q: np.ndarray, arm: kinematics.ArmSpec = kinematics.LWR4
                ) -> tuple[np.ndarray, np.ndarray]:
    """(R_WS (3×3), p_WS (3) [m]) of the sensor frame for joints q [rad] of ``arm``."""
    R, p = kinematics.flange_pose(q, arm)
    return R, p + R @ kinematics.P_F_SENSOR


def inertial_wrench_S(R_WS: np.ndarray, mass: float, com_S: np.ndarray,
                      a_W: np.ndarray) -> np.ndarray:
    """Wrench [f; τ] (6) a rigid tool's COM acceleration adds to the reading [N, N·m].

    The sensor holds the tool with ``m·(a − g)`` minus the other external forces, so the tool
    pushes on it with an extra ``−m·a``: ``f_S = −m·R_WSᵀ a_W``, ``τ_S = c_S × f_S`` (the
    angular terms I·α + ω × I·ω are left out, see the module docstring).

    Args:
        R_WS: sensor orientation in the world (3×3).
        mass: tool mass [kg].
        com_S: tool centre of mass in S [m].
        a_W: acceleration of the centre of mass in W [m/s²].
    """
    f = -float(mass) * (R_WS.T @ np.asarray(a_W, float))
    return np.concatenate([f, cross3(com_S, f)])


def second_difference(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, dt1: float,
                      dt2: float) -> np.ndarray:
    """Acceleration at the middle of three positions spaced dt1, dt2 apart [m/s²].

    Exact for a constant acceleration, also for unequal spacing.
    """
    v1 = (np.asarray(p1, float) - p0) / dt1
    v2 = (np.asarray(p2, float) - p1) / dt2
    return 2.0 * (v2 - v1) / (dt1 + dt2)


class PointAccelerationEstimator:
    """Low-passed acceleration of a point from its sampled positions (pure, no Drake).

    The raw second difference goes through two cascaded first-order lags of cutoff ``cutoff_hz``
    (each ``y += (1 − e^(−2π·fc·dt))·(x − y)``, exact for any sample interval). A raw value
    above ``max_accel`` (a frozen reading that suddenly catches up, a joint glitch) is not fed
    in: the output holds until plausible samples come back.

    Args:
        cutoff_hz: cutoff of each lag [Hz].
        max_accel: largest plausible acceleration magnitude [m/s²].
    """

    def __deepcopy__(self, memo):
        return self.copy()

    def copy(self) -> PointAccelerationEstimator:
        """An independent copy (the sample lists copied; their arrays are never written)."""
        new = object.__new__(PointAccelerationEstimator)
        d = new.__dict__
        d.update(self.__dict__)
        d["_t"], d["_p"] = list(self._t), list(self._p)  # (their entries are tuples)
        d["accel"], d["raw"] = self.accel.copy(), self.raw.copy()
        return new

    def __init__(self, cutoff_hz: float, max_accel: float) -> None:
        if not (cutoff_hz > 0.0 and max_accel > 0.0):
            raise ValueError(f"cutoff_hz and max_accel must be > 0, got {cutoff_hz}, {max_accel}")
        self.cutoff_hz = float(cutoff_hz)
        self.max_accel = float(max_accel)
        self._t: list[float] = []
        self._p: list[tuple[float, float, float]] = []
        self._stage1 = (0.0, 0.0, 0.0)  # the first lag's output (immutable)
        self.accel = np.zeros(3)
        self.raw = np.zeros(3)
        self.held = 0
        self._alpha_dt = float("nan")  # the sample interval of the cached lag factor _alpha
        self._alpha = 0.0

    def reset(self) -> None:
        """Forget the samples; the output restarts at zero."""
        self.__init__(self.cutoff_hz, self.max_accel)

    def update(self, t: float, p: np.ndarray) -> np.ndarray:
        """Add the position p [m] at time t [s] (strictly increasing); returns the estimate."""
        self._t.append(float(t))
        self._p.append(tuple(np.asarray(p, float).reshape(3).tolist()))
        if len(self._t) > 3:
            del self._t[0], self._p[0]
        if len(self._t) < 3:
            return self.accel
        dt1, dt2 = self._t[1] - self._t[0], self._t[2] - self._t[1]
        # second_difference per axis, in float math (the same values)
        span = dt1 + dt2
        self.raw = np.array([2.0 * ((c - b) / dt2 - (b - a) / dt1) / span
                             for a, b, c in zip(*self._p, strict=True)])
        if vec.norm(self.raw) > self.max_accel:
            self.held += 1
            return self.accel
        if dt2 != self._alpha_dt:  # samples come at one period: the lag's factor once
            self._alpha_dt = dt2
            self._alpha = float(1.0 - np.exp(-2.0 * np.pi * self.cutoff_hz * dt2))
        alpha = self._alpha
        s1 = tuple(s + alpha * (r - s) for s, r in zip(self._stage1, self.raw.tolist(), strict=True))
        self._stage1 = s1
        self.accel = np.array([a + alpha * (s - a)
                               for a, s in zip(self.accel.tolist(), s1, strict=True)])
        return self.accel




def _within(w: np.ndarray, config: WrenchFilterConfig) -> bool:
    """True when a finite reading [f; τ] is inside the sensor's range on every axis."""
    f0, f1, f2, t0, t1, t2 = w.tolist()
    fmax, tmax = config.max_abs_force, config.max_abs_torque
    return (abs(f0) <= fmax and abs(f1) <= fmax and abs(f2) <= fmax
            and abs(t0) <= tmax and abs(t1) <= tmax and abs(t2) <= tmax)


#: The array fields of :class:`WrenchFilterCore` (copied by :meth:`WrenchFilterCore.copy`).
_ARRAY_FIELDS = ("bias", "_tare_sum", "wrench_S", "R_WS", "last_force_W")
#: Arrays of :class:`WrenchFilterCore` that are never written after they are bound (shared).
_SHARED_ARRAYS = ("_tool_com_S", "_held_point_S", "_q_matrix")


#: Relative change of the posterior covariance below which the filter counts as converged.
STEADY_COVARIANCE_TOLERANCE = 1e-12
#: Relative difference of sample periods that counts as the same period (clock rounding).
STEADY_PERIOD_TOLERANCE = 1e-9


class WrenchFilterCore:
    """Tare + gravity and inertial compensation + per-axis random-walk Kalman filter.

    Args:
        config: the filter's configuration.
        arm: the arm the sensor is on (its flange kinematics; default the LWR IV+).
    """

    def __deepcopy__(self, memo):
        return self.copy()

    def copy(self) -> WrenchFilterCore:
        """An independent copy, made at every update (the state is copy on write): each
        field copied as what it is, without :func:`copy.deepcopy`'s generic machinery. The
        configuration is shared (never changed); the filterpy filter shares its arrays
        (:func:`~.fast_copy.copy_kalman`: filterpy binds new arrays, never writes into them)."""
        new = object.__new__(WrenchFilterCore)
        d = new.__dict__
        d.update(self.__dict__)
        for name in _ARRAY_FIELDS:
            d[name] = d[name].copy()
        d["kf"] = copy_kalman(self.kf) if self.kf is not None else None
        d["accel"] = self.accel.copy()
        return new

    def __init__(self, config: WrenchFilterConfig,
                 arm: kinematics.ArmSpec = kinematics.LWR4) -> None:
        self.config = config
        self.arm = arm
        self.bias = np.zeros(6)
        self._tare_sum = np.zeros(6)
        self._tare_count = 0
        self.tared = config.tare_samples == 0
        self.time = float("nan")
        self.kf: KalmanFilter | None = None
        self.wrench_S = np.zeros(6)  # compensated, smoothed, sensor frame
        self.R_WS = np.eye(3)
        self.last_force_W = np.zeros(3)
        self.force_step = 0.0
        self.rejected = 0
        self.accel = PointAccelerationEstimator(config.accel_cutoff_hz, config.max_tool_accel)
        # Constants of the configuration, as arrays once (the configuration never changes).
        self._tool_com_S = np.asarray(config.tool_com_S, dtype=float)
        self._held_point_S = np.asarray(config.held_mass_point_S, dtype=float)
        self._q_dt = float("nan")  # the sample period of the cached process noise _q_matrix
        self._steady_dt = float("nan")  # the period at which the filter has converged
        self._q_matrix = np.zeros((6, 6))

    def request_tare(self) -> None:
        """Start a new tare over the next ``tare_samples`` samples."""
        self._tare_sum[:] = 0.0
        self._tare_count = 0
        self.tared = self.config.tare_samples == 0
        self.kf = None

    def _gravity(self, R_WS: np.ndarray, held_mass: float) -> np.ndarray:
        c = self.config
        if not c.gravity_compensation:
            return np.zeros(6)
        masses = [(c.tool_mass, self._tool_com_S)]
        if held_mass > 0.0:
            masses.append((held_mass, self._held_point_S))
        return gravity_wrench_S(R_WS, masses, c.gravity)

    def _process_noise(self, dt: float) -> np.ndarray:
        """Per-axis process variances (6) over dt [s] (N², N²·m²)."""
        c = self.config
        return np.array([c.force_process_std**2 * dt] * 3 + [c.torque_process_std**2 * dt] * 3)

    def _make_filter(self, z: np.ndarray, dt: float) -> KalmanFilter:
        c = self.config
        r = np.array([c.force_measurement_var] * 3 + [c.torque_measurement_var] * 3)
        kf = KalmanFilter(dim_x=6, dim_z=6)
        kf.x = z.reshape(6, 1).copy()
        kf.F = np.eye(6)
        kf.H = np.eye(6)
        kf.R = np.diag(r)
        kf.inv = diagonal_linalg.inverse  # S = P + R is diagonal (F = H = I)
        # Start at the steady-state posterior of the random walk for this sample period, so
        # the filter does not behave like a running mean over its first samples.
        q = self._process_noise(max(dt, 1e-4))
        prior = (q + np.sqrt(q * q + 4.0 * q * r)) / 2.0
        kf.P = np.diag(prior * r / (prior + r))
        return kf

    def step(self, t: float, wrench_measured_S: np.ndarray, q: np.ndarray,
             held_mass: float = 0.0) -> bool:
        """Process one sample at time t [s] with arm joints q [rad].

        Returns:
            False if the sample was rejected (non-finite, beyond the sensor's range, or not newer).
        """
        c = self.config
        w = np.asarray(wrench_measured_S, float).reshape(6)
        q = np.asarray(q, float).reshape(7)
        if (not vec.all_finite(w) or not vec.all_finite(q) or not _within(w, c)
                or (self.time == self.time and not t > self.time)):  # (time is NaN at first)
            self.rejected += 1
            return False
        dt = t - self.time if self.time == self.time else 0.0
        self.time = t
        self.R_WS, p_WS = sensor_pose(q, self.arm)
        raw = w - self._gravity(self.R_WS, max(float(held_mass), 0.0))
        if c.inertial_compensation:
            com_S = self._tool_com_S
            a_W = self.accel.update(t, p_WS + self.R_WS @ com_S)
            raw = raw - inertial_wrench_S(self.R_WS, c.tool_mass, com_S, a_W)
        if not self.tared:
            self._tare_sum += raw
            self._tare_count += 1
            if self._tare_count >= c.tare_samples:
                self.bias = self._tare_sum / self._tare_count
                self.tared = True
            return True
        z = raw - self.bias
        if not c.smoothing:
            self.wrench_S = z
        else:
            if self.kf is None:
                self.kf = self._make_filter(z, dt)
                self._steady_dt = float("nan")
            else:
                self._filter(z, dt)
            self.wrench_S = self.kf.x[:, 0].copy()
        f_W = self.R_WS @ self.wrench_S[:3]
        self.force_step = vec.norm(f_W - self.last_force_W)
        self.last_force_W = f_W
        return True

    def _filter(self, z: np.ndarray, dt: float) -> None:
        """One predict/update of the Kalman filter with sample ``z`` (6) after ``dt`` [s].

        F = H = I and Q, R are constant for a given sample period, so the covariance and gain
        converge to fixed values: once a full update leaves the posterior covariance unchanged
        (to 1e-12 relative), the samples that follow at the same period (to 1e-9, the clock's
        rounding) use filterpy's steady-state predict/update (``x`` only, with the converged
        gain); any other period runs the full filter again until it converges anew.
        """
        kf = self.kf
        if dt != self._q_dt:  # the same period sample after sample: build Q once
            self._q_dt, self._q_matrix = dt, np.diag(self._process_noise(dt))
        if abs(dt - self._steady_dt) <= STEADY_PERIOD_TOLERANCE * dt:
            kf.predict_steadystate()
            kf.update_steadystate(z.reshape(6, 1))
            return
        P_before = kf.P
        kf.Q = self._q_matrix  # (predict's own Q: no per-call argument checks)
        kf.predict()
        kf.update(z.reshape(6, 1))
        change = float(np.abs(kf.P - P_before).max())
        converged = change <= STEADY_COVARIANCE_TOLERANCE * float(np.abs(P_before).max())
        self._steady_dt = dt if converged else float("nan")

    def force_W(self) -> np.ndarray:
        """Compensated, smoothed force [N] in the world frame (``wrench_W()[:3]``)."""
        if not self.tared:
            return np.zeros(3)
        return self.R_WS @ self.wrench_S[:3]

    def wrench_W(self) -> np.ndarray:
        """Compensated, smoothed wrench [f; τ] rotated to the world frame (zero until tared)."""
        if not self.tared:
            return np.zeros(6)
        return np.concatenate([self.force_W(), self.R_WS @ self.wrench_S[3:]])


class WrenchFilter(LeafSystem):
    """LeafSystem over :class:`WrenchFilterCore`.

    Inputs: ``wrench_measured`` (6, [fx fy fz tx ty tz] sensor frame, N / N·m),
    ``lwr_position`` (7, rad), optional ``held_mass`` (1, kg), optional ``tare_request``
    (1: a rising edge above 0.5 starts a new tare).
    Outputs: ``wrench_W`` (6, compensated, world frame), ``force_W`` (3, N),
    ``contact_force_step`` (1, |Δf_W| between the last two samples, N), ``tared`` (1: 0/1).

    Args:
        config: filter configuration (``wrench_preset("tuned")`` by default).
        period: sample period [s] (the F/T rate, e.g. 0.002).
        arm: the arm the sensor is on (default the LWR IV+).
    """

    def __init__(self, config: WrenchFilterConfig | None = None, period: float = 0.002,
                 arm: kinematics.ArmSpec = kinematics.LWR4) -> None:
        super().__init__()
        if not period > 0.0:
            raise ValueError(f"period must be > 0, got {period}")
        self._config = config or WrenchFilterConfig()
        validate(self._config)
        # State: Snapshot((core, last tare request)), copied once per update (copy on write).
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            Snapshot((WrenchFilterCore(self._config, arm), 0.0))))
        self._wrench = self.DeclareVectorInputPort("wrench_measured", 6)
        self._q = self.DeclareVectorInputPort("lwr_position", 7)
        self._held = self.DeclareVectorInputPort("held_mass", 1)
        self._tare = self.DeclareVectorInputPort("tare_request", 1)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        deps = {self.abstract_state_ticket(self._state)}
        self._outputs = {
            "wrench_W": self.DeclareVectorOutputPort(
                "wrench_W", 6, self._calc(lambda c: c.wrench_W()), prerequisites_of_calc=deps),
            "force_W": self.DeclareVectorOutputPort(
                "force_W", 3, self._calc(lambda c: c.force_W()), prerequisites_of_calc=deps),
            "contact_force_step": self.DeclareVectorOutputPort(
                "contact_force_step", 1, self._calc(lambda c: np.array([c.force_step])),
                prerequisites_of_calc=deps),
            "tared": self.DeclareVectorOutputPort(
                "tared", 1, self._calc(lambda c: np.array([float(c.tared)])),
                prerequisites_of_calc=deps),
        }

    def get_output(self, name: str):
        """Output port by name."""
        return self._outputs[name]

    def _calc(self, fn):
        def calc(context, output: BasicVector) -> None:
            core = context.get_abstract_state(self._state).get_value().value[0]
            output.SetFromVector(fn(core))
        return calc

    def _update(self, context, state) -> EventStatus:
        frozen_core, request = context.get_abstract_state(self._state).get_value().value
        core = frozen_core.copy()  # the stored snapshot is never changed
        tare = eval_or(self._tare, context)
        if tare is not None:
            last_request, request = request, float(tare[0])
            if request > 0.5 >= last_request:
                core.request_tare()
        held = eval_or(self._held, context)
        held = 0.0 if held is None else float(held[0])
        core.step(context.get_time(), self._wrench.Eval(context), self._q.Eval(context),
                  held if np.isfinite(held) else 0.0)
        state.get_mutable_abstract_state(self._state).set_value(Snapshot((core, request)))
        return EventStatus.Succeeded()
