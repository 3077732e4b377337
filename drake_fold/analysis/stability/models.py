"""Linear discrete-time model of the human–cloth–robot force loop, one axis (the held edge).

The loop, sampled at the command period ``T`` (every signal is a displacement along the held
edge, positive from the robot towards the person, or the edge tension):

.. code-block:: text

    hand h ──(+)──► cloth spring k_c ──► F ──► F/T + force filter ──► force law ──► a
              ▲(−)                                                               │
              └── r ◄── KRC lag ◄── delays (sensor, link, KRC dead time) ◄── follower (MPC) ◄┘

* cloth: ``F = k_c (h − r − L₀)`` while taut, ``F = 0`` when slack (the loop opens);
* force filter: first-order low-pass (the admittance's ``filter_cutoff``);
* force law: mass–damper(–spring) admittance ``M a'' + D a' + K a = F − F₀`` (semi-implicit
  Euler) or the original proportional law ``a += kp (F − F₀)`` once per command;
* follower: the MPC's unconstrained linear feedback (:mod:`mpc`), or a unit gain;
* robot: ``r[k+1] = β r[k] + (1 − β) u[k]`` (ZOH first-order lag, ``β = exp(−T/τ)``), which
  also carries the one-sample compute-then-act delay of any sampled loop;
* delays: F/T sampling/transport, the link to the robot and the KRC's interpolation dead time
  are one transport delay ``z^-n`` (fractional remainder by linear interpolation).

The hand enters as a reference/disturbance; the Kinect latency and the hand filter sit in the
feed-forward path (hand → MPC reference) and do not change the loop's poles — they are reported,
not modelled in the loop. A person who reacts to the tension adds a passive impedance; the
passivity test in :mod:`stability` covers that case.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.analysis.stability.lti import (
    Lti,
    first_order_lag,
    fractional_delay,
    series,
)

LAWS = ("mass_damper", "proportional", "off")


@dataclasses.dataclass(frozen=True)
class FollowerModel:
    """Linear map from the admittance offset (the follower's reference) to the command.

    ``A, B, C, D`` at the command period: ``x[k+1] = A x + B a``, ``u = C x + D a``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    source: str = "identity"

    def lti(self) -> Lti:
        """As an :class:`Lti` block."""
        return Lti.make(self.A, self.B, self.C, self.D)

    @staticmethod
    def identity() -> FollowerModel:
        """The follower passes the reference through (no MPC)."""
        g = Lti.gain(1.0)
        return FollowerModel(g.A, g.B, g.C, 1.0, "identity")


@dataclasses.dataclass(frozen=True)
class LoopParameters:
    """Everything the linear and the nonlinear loop models need (SI units).

    Attributes:
        name: preset name (for reports).
        period: command period T of the force loop [s].
        law: ``mass_damper``, ``proportional`` or ``off`` (no force feedback).
        mass: virtual mass M [kg].
        damping: virtual damping D [N·s/m].
        stiffness: virtual spring to zero offset K [N/m].
        kp: proportional law, offset per N per command [m/N].
        gain_scale: multiplies the force law (kp, or 1/M, 1/D, 1/K) [-].
        filter_cutoff: first-order force low-pass cut-off, 0 = none [Hz].
        cloth_stiffness: tension stiffness of the held edge k_c [N/m].
        sensor_delay: F/T sampling + transport to the controller [s].
        link_delay: controller → robot controller transport [s].
        krc_delay: robot controller interpolation dead time [s].
        krc_time_constant: first-order tracking lag of the robot's position [s].
        kinect_latency: camera capture → controller, feed-forward path only [s].
        follower: linear follower (MPC) model at ``period``.
        pretension: force set-point F₀ [N].
        dead_zone: force-error dead zone [N].
        force_saturation: force-error clip [N].
        max_speed: admittance velocity clip [m/s] (0 = none).
        max_offset: admittance offset clip [m] (0 = none).
        step_clamp: proportional law per-command step clip [m] (0 = none).
        hand_feedforward: the follower's reference also carries the hand's motion (MPC and
            original followers; affine, it moves the operating point, not the poles).
        sensor_filter: an extra force smoother before the law's low-pass (the wrench filter),
            a block at ``period``; None = none.
        servo: the robot's commanded → actual position at ``period`` (strictly proper), in
            place of the first-order ``krc_time_constant`` lag; None = that lag.
        max_acceleration: the follower's acceleration limit on the commanded grasp point
            [m/s²] (0 = none; the describing function's cap, not the linear model's).
        loop_axis: the axis the loop closes along: ``edge`` (the held edge; ``cloth_stiffness``
            its tension stiffness) or ``fold`` (the fold axis: the admittance-only follower,
            which moves along it only; ``cloth_stiffness`` the carry stiffness).
    """

    name: str
    period: float
    law: str
    cloth_stiffness: float
    mass: float = 3.0
    damping: float = 60.0
    stiffness: float = 0.0
    kp: float = 0.00135
    gain_scale: float = 1.0
    filter_cutoff: float = 0.0
    sensor_delay: float = 0.0
    link_delay: float = 0.0
    krc_delay: float = 0.0
    krc_time_constant: float = 0.0
    kinect_latency: float = 0.06
    follower: FollowerModel = dataclasses.field(default_factory=FollowerModel.identity)
    pretension: float = 0.0
    dead_zone: float = 0.0
    force_saturation: float = 0.0
    max_speed: float = 0.0
    max_offset: float = 0.0
    step_clamp: float = 0.0
    hand_feedforward: bool = False
    sensor_filter: Lti | None = None
    servo: Lti | None = None
    max_acceleration: float = 0.0
    loop_axis: str = "edge"

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ValueError(f"law: must be one of {LAWS}, got {self.law!r}")
        for key in ("period", "mass", "damping"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{key}: must be finite and > 0, got {v!r}")
        for key in ("cloth_stiffness", "stiffness", "kp", "gain_scale", "filter_cutoff",
                    "sensor_delay", "link_delay", "krc_delay", "krc_time_constant",
                    "kinect_latency"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{key}: must be finite and >= 0, got {v!r}")

    @property
    def loop_delay(self) -> float:
        """Total transport delay in the force loop [s] (beyond the one inherent sample)."""
        return self.sensor_delay + self.link_delay + self.krc_delay

    @property
    def velocity_gain(self) -> float:
        """Low-frequency force-to-velocity gain of the force law [m/(N·s)].

        ``kp / T`` for the proportional law, ``1 / D`` for the admittance (scaled).
        """
        if self.law == "proportional":
            return self.gain_scale * self.kp / self.period
        if self.law == "mass_damper":
            return self.gain_scale / self.damping
        return 0.0

    def with_(self, **changes) -> LoopParameters:
        """A copy with some fields replaced."""
        return dataclasses.replace(self, **changes)


def force_filter_block(p: LoopParameters) -> Lti:
    """First-order low-pass ``y ← y + α (u − y)`` with ``α = T / (T + 1/(2π f_c))``.

    The output is the updated value, used in the same tick; a unit gain if the cut-off is 0.
    ``p.sensor_filter`` (the wrench smoother), if any, comes first.
    """
    pre = p.sensor_filter if p.sensor_filter is not None else Lti.gain(1.0)
    if p.filter_cutoff <= 0.0:
        return pre
    alpha = p.period / (p.period + 1.0 / (2.0 * math.pi * p.filter_cutoff))
    return series(pre, Lti.make([[1.0 - alpha]], [alpha], [1.0 - alpha], alpha))


def force_law_block(p: LoopParameters) -> Lti:
    """Force error [N] → admittance offset [m] at the command period.

    Mass–damper–spring by semi-implicit Euler (velocity first, then offset with the new
    velocity): ``v⁺ = (M v + T (e − K a)) / (M + T D)``, ``a⁺ = a + T v⁺``; output ``a⁺``
    (used in the same tick). Proportional: ``a⁺ = a + kp e``. ``off``: zero.
    """
    T, s = p.period, p.gain_scale
    if p.law == "off" or s == 0.0:
        return Lti.gain(0.0)
    if p.law == "proportional":
        g = s * p.kp
        return Lti.make([[1.0]], [g], [1.0], g)
    M, D, K = p.mass / s, p.damping / s, p.stiffness / s
    den = M + T * D
    # state [a, v]; v⁺ = (M v − T K a + T e)/den ; a⁺ = a + T v⁺
    Av = np.array([-T * K / den, M / den])
    bv = T / den
    A = np.array([[1.0 + T * Av[0], T * Av[1]], Av])
    B = np.array([T * bv, bv])
    return Lti.make(A, B, A[0], B[0])


def robot_block(p: LoopParameters) -> Lti:
    """Commanded → actual position: ``p.servo`` if given, else a ZOH first-order lag; strictly
    proper (one sample)."""
    if p.servo is not None:
        return p.servo
    tau = p.krc_time_constant
    beta = math.exp(-p.period / tau) if tau > 0 else 0.0
    return first_order_lag(1.0 - beta)


def open_loop(p: LoopParameters, include_delay: bool = True) -> Lti:
    """Loop transfer ``L(z)`` from the tension to the tension (negative feedback, k_c included).

    Args:
        p: loop parameters.
        include_delay: include the transport delay line; ``False`` gives the rational part
            (the delay is then ``p.loop_delay / p.period`` samples to apply separately).
    """
    blocks = [force_filter_block(p), force_law_block(p), p.follower.lti()]
    if include_delay:
        blocks.append(fractional_delay(p.loop_delay / p.period))
    blocks += [robot_block(p), Lti.gain(p.cloth_stiffness)]
    return series(*blocks)
