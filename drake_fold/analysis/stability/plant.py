"""The force loop's plant read from a Scenario and a preset (no constants of the analysis').

What the loop model of :mod:`models` needs, each from where the running cell takes it:

* command period: the preset's tick (the original: ``1 / original.command_rate``);
* transport delay: the F/T sample-and-hold (half a sample period on average, ``ft_sensor.rate``)
  plus one plant step (``plant_config.time_step``: the plant first applies a command at the step after the
  tick that computed it) plus the arm's command latency (``arm.command_latency``, rounded to
  the plant step as the station's delay line does) plus any ``added_latency``;
* force smoothing: the wrench filter's Kalman smoother (the preset's wrench configuration,
  run at the controller tick ``T_w``). With ``F = H = I`` and constant ``Q = σ_q² T_w``,
  ``R = r`` its gain converges to ``K = P⁻ / (P⁻ + r)`` with ``P⁻ = (Q + √(Q² + 4 Q r)) / 2``
  (the scalar discrete Riccati equation), i.e. the first-order low-pass
  ``y ← y + K (u − y)`` per tick, ``1 − (1 − K)^{T/T_w}`` per command period ``T``;
  then the admittance's own ``filter_cutoff`` low-pass (in :func:`force_filter_block`);
* servo: the simulated KRC's joint PD with velocity feed-forward (``arm.position_gain``, the
  station's damping ``k_d = 2 ζ √(k_p M_ii)``) on the arm's mass matrix ``M(q₀)`` (gravity
  compensated, linearised at rest): ``M q̈ = K_p (q_d − q) + K_d (v_d − q̇)``, ``q_d = J⁺ e u``
  held over the tick, ``v_d`` the command's difference over the tick; the output is
  ``eᵀ J q`` along the held edge ``e``. Zero-order-hold discretised at the command period;
* cloth: the held edge's tension stiffness of the scenario's cloth (:mod:`cloth`):
  fold 1 single layer, fold 2 the doubled half sheet at its real edge length;
* axis: the held edge, except for the admittance-only follower, which moves along the fold axis
  only (its admittance velocity is projected on it): its loop closes along the fold axis, through
  the edge's *carry* stiffness (:func:`~stability_cloth.carry_stiffness`) at the fold-axis force
  its mass–damper runs on while the person carries at ``operator.fold_speed`` ``v``:
  ``F₀ + δ_dz + D v / s``;
* the follower's acceleration limit (``mpc.max_acceleration``): a cap of the describing
  function (:mod:`describing`).

The original follower commands a blocking move per 1.125 Hz tick that ends well inside the
tick; its robot is a one-tick lag (the station's servo settles in ~0.1 s).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from scipy.linalg import expm

from drake_fold.analysis.stability.cloth import carry_stiffness
from drake_fold.analysis.stability.lti import Lti
from drake_fold.analysis.stability.models import FollowerModel, LoopParameters
from drake_fold.analysis.stability.mpc import mpc_follower_from_preset
from drake_fold.analysis.stability.presets import loop_period

#: The station's arm settles a blocking move of the original follower within ~3 of this [s].
ORIGINAL_SERVO_LAG = 0.1


def smoother_gain(force_process_std: float, measurement_var: float, sample_period: float
                  ) -> float:
    """Steady-state gain of the wrench filter's random-walk Kalman filter [-]."""
    q = force_process_std ** 2 * sample_period
    prior = 0.5 * (q + math.sqrt(q * q + 4.0 * q * measurement_var))
    return prior / (prior + measurement_var)


def smoother_block(gain: float, sample_period: float, period: float) -> Lti:
    """The smoother as a first-order low-pass at the command period (output updated at once)."""
    alpha = 1.0 - (1.0 - gain) ** (period / sample_period)
    return Lti.make([[1.0 - alpha]], [alpha], [1.0 - alpha], alpha)


@functools.lru_cache(maxsize=8)
def _arm_mass_and_jacobian(q0: tuple[float, ...], gripper: bool = True, arm_model: str = "lwr4"):
    from pydrake.multibody.plant import MultibodyPlant

    from drake_fold.control.diff_ik_core import grasp_kinematics
    from drake_fold.plant_models import add_cell_models
    from drake_fold.scenario import Scenario

    sc = Scenario()
    sc.arm.model = arm_model
    sc.arm.initial_q_deg = list(np.rad2deg(q0))
    plant = MultibodyPlant(0.0)
    models = add_cell_models(plant, sc, gripper=gripper, scene=False)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, models.arm, np.asarray(q0))
    M = plant.CalcMassMatrix(ctx)
    idx = [j.velocity_start() for j in models.arm_joints(plant)]
    _, _, J = grasp_kinematics(np.asarray(q0), models.arm_spec)
    return M[np.ix_(idx, idx)], np.asarray(J)[3:6]


def servo_block(scenario, axis_W: np.ndarray, period: float) -> Lti:
    """Commanded grasp-point position along ``axis_W`` → actual, at the command period.

    See the module docstring (joint PD with velocity feed-forward on ``M(q₀)``). Strictly
    proper: the command of tick ``k`` moves the arm from ``kT`` and is seen at tick ``k+1``.
    """
    from drake_fold.plant_models import approximate_arm_inertia_diagonal

    q0 = tuple(float(x) for x in np.deg2rad(scenario.arm.initial_q_deg))
    M, Jv = _arm_mass_and_jacobian(q0, True, scenario.arm.model)
    kp = np.asarray(scenario.arm.position_gain, float)
    kd = 2.0 * scenario.arm.damping_ratio * np.sqrt(kp * approximate_arm_inertia_diagonal(
        scenario))
    e = np.asarray(axis_W, float) / np.linalg.norm(axis_W)
    dq = np.linalg.pinv(Jv) @ e  # joint motion per metre along e
    c_out = e @ Jv  # along-e position per joint angle
    n = 7
    Minv = np.linalg.inv(M)
    Ac = np.zeros((2 * n, 2 * n))
    Ac[:n, n:] = np.eye(n)
    Ac[n:, :n] = -Minv @ np.diag(kp)
    Ac[n:, n:] = -Minv @ np.diag(kd)
    Bc = np.zeros((2 * n, 2))
    Bc[n:, 0] = Minv @ (kp * dq)  # q_d = dq·u
    Bc[n:, 1] = Minv @ (kd * dq)  # v_d = dq·u̇
    big = np.zeros((2 * n + 2, 2 * n + 2))
    big[:2 * n, :2 * n] = Ac * period
    big[:2 * n, 2 * n:] = Bc * period
    E = expm(big)
    Ad, Bd = E[:2 * n, :2 * n], E[:2 * n, 2 * n:]
    interp = max(float(scenario.plant_config.time_step), period)
    # state [q, v, u_prev]; inputs over the tick: q_d = u, v_d = (u − u_prev)/interp
    A = np.zeros((2 * n + 1, 2 * n + 1))
    A[:2 * n, :2 * n] = Ad
    A[:2 * n, 2 * n] = -Bd[:, 1] / interp
    B = np.zeros(2 * n + 1)
    B[:2 * n] = Bd[:, 0] + Bd[:, 1] / interp
    B[2 * n] = 1.0
    C = np.zeros(2 * n + 1)
    C[:n] = c_out
    return Lti.make(A, B, C, 0.0)


def held_edge_axis(along: str) -> np.ndarray:
    """Unit vector in W of a cloth edge along the cloth's ``x`` or ``y`` (cloth yaw ignored
    by the caller when it rotates it)."""
    return np.array([1.0, 0.0, 0.0]) if along == "x" else np.array([0.0, 1.0, 0.0])


@dataclasses.dataclass(frozen=True)
class FoldEdge:
    """The held edge of one fold: axis in W, length [m], layers, stiffness [N/m]."""

    fold: int
    along: str
    axis_W: tuple[float, float, float]
    length: float
    layers: int
    stiffness: float


def fold_edges(scenario) -> list[FoldEdge]:
    """The held edges of fold 1 and fold 2 for the scenario's cloth and fold direction.

    ``fold_direction: along_x|along_y`` names fold 1's held-edge axis; ``random`` gives both
    candidates for each fold. Fold 2 holds the sheet doubled by fold 1 (its extent across
    fold 1's edge halved, two layers in parallel) by its other edge.
    """
    from drake_fold.analysis.stability.cloth import sim_edge_tension_stiffness

    fab = scenario.fabric
    yaw = math.radians(scenario.cell.fabric_yaw_deg)
    rot = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0],
                    [0.0, 0.0, 1.0]])
    d = scenario.operator.fold_direction
    firsts = ["x", "y"] if d == "random" else [d[-1]]
    out = []
    for a in firsts:
        other = "y" if a == "x" else "x"
        k1 = sim_edge_tension_stiffness(fab, a)
        i_o = 0 if other == "x" else 1
        size = list(fab.size)
        res = list(fab.resolution)
        size[i_o] = 0.5 * size[i_o]
        res[i_o] = max(3, (res[i_o] + 1) // 2)
        half = dataclasses.replace(fab, size=size, resolution=res)
        k2 = 2.0 * sim_edge_tension_stiffness(half, other)
        i_a = 0 if a == "x" else 1
        out.append(FoldEdge(1, a, tuple(rot @ held_edge_axis(a)), float(fab.size[i_a]), 1, k1))
        out.append(FoldEdge(2, other, tuple(rot @ held_edge_axis(other)),
                            float(size[i_o]), 2, k2))
    return out


def parameters_from_scenario(scenario, preset, edge: FoldEdge | None = None,
                             gain_scale: float = 1.0, added_latency: float = 0.0,
                             cloth_stiffness: float | None = None,
                             delay: float | None = None, period: float | None = None
                             ) -> LoopParameters:
    """The loop parameters of ``preset`` running in ``scenario`` (module docstring).

    Args:
        scenario: the :class:`~drake_fold.scenario.Scenario`.
        preset: the :class:`~drake_fold.control.presets.ControllerPreset`.
        edge: the held edge (default: the stiffest of :func:`fold_edges`, the worst case).
        gain_scale: factor on the force law [-].
        added_latency: extra arm command latency [s].
        cloth_stiffness: override of the edge's stiffness [N/m].
        delay: override of the whole transport delay [s] (``--delay-ms``).
        period: override of the command period [s] (the rate maps).
    """
    edge = edge or max(fold_edges(scenario), key=lambda e: e.stiffness)
    k_c = edge.stiffness if cloth_stiffness is None else float(cloth_stiffness)
    adm = preset.admittance
    T = loop_period(preset) if period is None else float(period)
    ts = float(scenario.plant_config.time_step)
    latency = ts + round((scenario.arm.command_latency + added_latency) / ts) * ts
    ft_T = 1.0 / float(scenario.ft_sensor.rate)
    if delay is None:
        delay = 0.5 * ft_T + latency
        if preset.follower == "original":
            # A blocking move that ends inside the tick is seen whole at the next tick: the
            # latency delays the loop only once it pushes the move's end (3 τ) past a tick.
            delay = T * math.floor((latency + 3.0 * ORIGINAL_SERVO_LAG) / T)
    wf = _wrench_filter_config(preset)
    sensor = None
    if wf.smoothing:
        tick = float(preset.period)  # the wrench filter runs at the controller tick
        K = smoother_gain(wf.force_process_std, wf.force_measurement_var, tick)
        sensor = smoother_block(K, tick, T)
    law, step_clamp, servo, tau = adm.law, 0.0, None, 0.0
    if preset.follower == "original":
        law = "proportional" if adm.law != "off" else "off"
        step_clamp = float(preset.original.clamp_horizontal)
        tau = ORIGINAL_SERVO_LAG
    axis_W, loop_axis = np.asarray(edge.axis_W, float), "edge"
    if preset.follower == "admittance":
        if cloth_stiffness is None:
            force = adm.pretension + adm.dead_zone + (
                adm.damping / gain_scale * float(scenario.operator.fold_speed)
                if adm.law == "mass_damper" else 0.0)
            k_c = carry_stiffness(edge.stiffness, edge.length, force).stiffness
        axis_W, loop_axis = np.array([-axis_W[1], axis_W[0], 0.0]), "fold"
    if preset.follower != "original":
        servo = servo_block(scenario, axis_W, T)
    follower = (mpc_follower_from_preset(preset.mpc, T) if preset.follower == "mpc"
                else FollowerModel.identity())
    return LoopParameters(
        name=preset.name, period=T, law=law, cloth_stiffness=float(k_c),
        mass=float(adm.mass), damping=float(adm.damping), stiffness=float(adm.stiffness),
        kp=float(adm.kp), gain_scale=float(gain_scale), filter_cutoff=float(adm.filter_cutoff),
        sensor_delay=float(delay), krc_time_constant=tau,
        kinect_latency=float(scenario.kinect.latency), follower=follower,
        pretension=float(adm.pretension), dead_zone=float(adm.dead_zone),
        force_saturation=float(adm.force_saturation), max_speed=float(adm.max_speed),
        max_offset=float(adm.max_offset) if preset.follower != "original" else 0.0,
        step_clamp=step_clamp, hand_feedforward=preset.follower in ("mpc", "original"),
        sensor_filter=sensor, servo=servo,
        max_acceleration=float(preset.mpc.max_acceleration) if preset.follower != "original"
        else 0.0, loop_axis=loop_axis)


def _wrench_filter_config(preset):
    """The wrench filter configuration the controller builds for this preset (as
    :func:`drake_fold.control.diagram.add_controller` picks it)."""
    from drake_fold.config.estimation import wrench_preset

    return wrench_preset("original" if preset.tracker == "original" else "tuned")
