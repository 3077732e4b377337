"""Cross-check of the analytic loop model against the real numeric controller cores.

The admittance core (:class:`drake_fold.control.admittance.AdmittanceCore`) and the MPC core
(:class:`drake_fold.control.mpc_qp.CollaborativeMpcCore`, osqp) are linearised numerically
by central finite differences of their step/solve functions at an operating point away from
every constraint and outside the dead zone:

* admittance: state ``[offset, velocity, filtered force]`` and input force along the fold axis
  → Jacobians ``(A, B)``; the output is the new offset;
* MPC: the first knot velocity ``v₁`` as a function of ``(p₀, v₀, r)`` (reference constant
  over the horizon, edge constraint off) → the gains ``(a_p, a_v, a_r)``.

The loop is then rebuilt from these numeric pieces (same delays, robot lag and cloth) and its
closed-loop poles are compared with the analytic model's.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_fold.analysis.stability.lti import (
    Lti,
    fractional_delay,
    negative_feedback_matrix,
    series,
)
from drake_fold.analysis.stability.models import (
    LoopParameters,
    force_filter_block,
    open_loop,
    robot_block,
)
from drake_fold.analysis.stability.mpc import MpcGains, mpc_follower


@dataclasses.dataclass(frozen=True)
class CrossCheck:
    """Numeric vs analytic poles of one preset's loop."""

    name: str
    max_pole_error: float
    numeric_spectral_radius: float
    analytic_spectral_radius: float
    mpc_gains_numeric: MpcGains | None
    mpc_gains_analytic: MpcGains | None

    def summary(self) -> dict:
        """JSON-ready."""
        out = {"name": self.name, "max_pole_error": self.max_pole_error,
               "numeric_spectral_radius": self.numeric_spectral_radius,
               "analytic_spectral_radius": self.analytic_spectral_radius}
        if self.mpc_gains_numeric is not None:
            out["mpc_gains_numeric"] = dataclasses.asdict(self.mpc_gains_numeric)
            out["mpc_gains_analytic"] = dataclasses.asdict(self.mpc_gains_analytic)
        return out


def admittance_jacobian(adm_preset, period: float, force: float = 8.0,
                        eps: float = 1e-4) -> Lti:
    """Numeric linearisation of ``AdmittanceCore.step`` along the fold axis (x of W).

    Args:
        adm_preset: an :class:`~drake_fold.control.presets.AdmittancePreset`.
        period: tick [s].
        force: operating force along the axis (outside the dead zone) [N].
        eps: perturbation [m, m/s, N].

    Returns:
        Block force [N] → new offset [m] with state ``[offset, velocity, filtered force]``.
    """
    from drake_fold.control.admittance import AdmittanceCore, AdmittanceState

    core = AdmittanceCore(adm_preset, period)
    axis = np.array([-1.0, 0.0, 0.0])  # desired force +pretension along +x
    x0 = np.array([0.0, 0.0, force])

    def step(x: np.ndarray, f: float) -> np.ndarray:
        st = AdmittanceState(np.array([x[0], 0.0]), np.array([x[1], 0.0]),
                             np.array([x[2], 0.0]))
        out = core.step(st, np.array([f, 0.0, 0.0]), axis)
        return np.array([out.offset[0], out.velocity[0], out.force[0]])

    A = np.zeros((3, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = eps
        A[:, j] = (step(x0 + d, force) - step(x0 - d, force)) / (2 * eps)
    B = (step(x0, force + eps) - step(x0, force - eps)) / (2 * eps)
    return Lti.make(A, B, A[0], B[0])


def mpc_gains_numeric(mpc_preset, delta: float = 0.004) -> MpcGains:
    """First-knot gains of the real osqp MPC by central differences (x axis of W).

    The operating point is the middle of the workspace at rest with the reference on it, the
    edge constraint off; perturbations stay well inside the speed/acceleration bounds. The
    core is solved to 1e-8 whatever the preset's ``solver_tolerance``: a difference quotient
    over a few millimetres needs the solution far more exactly than the controller does.
    """
    import dataclasses

    from drake_fold.control.mpc_qp import CollaborativeMpcCore

    core = CollaborativeMpcCore(dataclasses.replace(mpc_preset, solver_tolerance=1e-8,
                                                    max_iterations=10000))
    N = core.N
    centre = 0.5 * (core.box_lo + core.box_hi)

    def v1(p0x: float, v0x: float, rx: float) -> float:
        p0 = centre + np.array([p0x, 0.0, 0.0])
        v0 = np.array([v0x, 0.0, 0.0])
        ref = np.tile(centre + np.array([rx, 0.0, 0.0]), (N, 1))
        v, _, status = core.solve(p0, v0, ref, np.zeros((N, 3)), ref, 0.0)
        if status != 0:
            raise RuntimeError(f"MPC core did not solve (status {status})")
        return float(v[0, 0])

    dv = 0.1 * mpc_preset.max_acceleration * mpc_preset.step
    a_p = (v1(delta, 0, 0) - v1(-delta, 0, 0)) / (2 * delta)
    a_v = (v1(0, dv, 0) - v1(0, -dv, 0)) / (2 * dv)
    a_r = (v1(0, 0, delta) - v1(0, 0, -delta)) / (2 * delta)
    return MpcGains(a_p, a_v, a_r, 0.0, "osqp core")


def _match_error(a: np.ndarray, b: np.ndarray, floor: float = 0.3) -> float:
    """Largest distance of each pole of ``a`` to its nearest pole of ``b`` (both ways).

    Only poles with ``|z| > floor`` are compared: the delay line's repeated poles at the
    origin split by ``ε^{1/n}`` under any ``ε`` perturbation and say nothing about the loop.
    """
    a, b = a[np.abs(a) > floor], b[np.abs(b) > floor]
    if a.size == 0 and b.size == 0:
        return 0.0
    if a.size == 0 or b.size == 0:
        return float("inf")
    d = np.abs(a[:, None] - b[None, :])
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def cross_check(preset, p: LoopParameters) -> CrossCheck:
    """Closed-loop poles from the numerically linearised cores vs the analytic model.

    Args:
        preset: the :class:`~drake_fold.control.presets.ControllerPreset` behind ``p``.
        p: its analytic loop parameters.
    """
    analytic = np.linalg.eigvals(negative_feedback_matrix(open_loop(p)))
    g_num = g_an = None
    if preset.follower == "original" or p.law != "mass_damper":
        from drake_fold.control.admittance import proportional_force_step

        kp_num = (proportional_force_step(np.array([8.0 + 1e-3, 0.0]), p.kp, p.dead_zone)[0]
                  - proportional_force_step(np.array([8.0 - 1e-3, 0.0]), p.kp, p.dead_zone)[0]
                  ) / 2e-3
        law = p.gain_scale * kp_num
        law_block = Lti.make([[1.0]], [law], [1.0], law) if p.law != "off" else Lti.gain(0.0)
        chain = [force_filter_block(p), law_block]
    else:
        chain = [admittance_jacobian(preset.admittance, p.period)]
        if p.sensor_filter is not None:  # the wrench smoother before the admittance
            chain.insert(0, p.sensor_filter)
    if preset.follower == "mpc":
        from drake_fold.analysis.stability.mpc import unconstrained_mpc_gains

        m = preset.mpc
        g_num = mpc_gains_numeric(m)
        g_an = unconstrained_mpc_gains(m.horizon, m.step, m.position_weight, m.velocity_weight,
                                       m.acceleration_weight, m.terminal_weight)
        chain.append(mpc_follower(g_num, p.period, m.step).lti())
    else:
        chain.append(p.follower.lti())
    chain += [fractional_delay(p.loop_delay / p.period), robot_block(p),
              Lti.gain(p.cloth_stiffness)]
    numeric = np.linalg.eigvals(negative_feedback_matrix(series(*chain)))
    return CrossCheck(preset.name, _match_error(numeric, analytic),
                      float(np.max(np.abs(numeric))), float(np.max(np.abs(analytic))),
                      g_num, g_an)
