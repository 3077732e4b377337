"""Admittance to the cloth tension in the table plane: pure cores and the admittance-only follower.

``force_W`` everywhere is the force the held cloth (and the person through it) exerts on the
gripper, in W [N], bias- and gravity-compensated (the WrenchFilter's output). Only its table-
plane part (W x, y) is used. The desired force is a small pretension: the cloth should pull the
robot back against the fold direction, ``f_des = −pretension · fold_axis``.

Laws (``AdmittancePreset.law``):

* ``mass_damper`` — ``M ẍ + D ẋ + K x = sat(dz(f − f_des))`` with a vector dead zone ``dz`` (the
  error's magnitude is reduced by the dead zone, its direction kept) and saturation; integrated
  semi-implicitly (unconditionally stable in the damping); velocity and offset saturated.
  ``x`` is the offset added to the follower's reference, ``ẋ`` its velocity.
* ``proportional`` — the original's law as the paper meant it: per axis, outside a dead zone,
  position correction ``kp · f`` (the seed code always returned ``−|f|·kp`` and its result was
  overwritten before use, seed-system-facts.md §5.4); as a static offset ``x = kp · dz(f)`` here
  and as a per-command-tick increment in :mod:`drake_fold.control.original`.
* ``off`` — no correction.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.control.follower_kernels import mass_damper_into
from drake_fold.numerics import vec
from drake_fold.numerics.compiled import as_f64


@dataclasses.dataclass(frozen=True)
class AdmittanceState:
    """Offset [m], its velocity [m/s] and the low-passed force [N], each in the table plane (2)."""

    offset: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    velocity: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    force: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))


def low_pass(previous: np.ndarray, sample: np.ndarray, cutoff: float, h: float) -> np.ndarray:
    """First-order low-pass with cut-off ``cutoff`` [Hz] over a step ``h`` [s] (0 = pass)."""
    if cutoff <= 0.0:
        return np.array(sample, dtype=float)
    alpha = h / (h + 1.0 / (2.0 * math.pi * cutoff))
    return previous + alpha * (np.asarray(sample) - previous)


def vector_dead_zone(e: np.ndarray, dead_zone: float) -> np.ndarray:
    """``e`` shortened by ``dead_zone`` along its direction (zero inside) [same unit as e]."""
    n = vec.norm(e)
    if n <= dead_zone:
        return np.zeros_like(e)
    return e * ((n - dead_zone) / n)


def saturate(e: np.ndarray, limit: float) -> np.ndarray:
    """``e`` scaled down to magnitude ``limit`` if longer."""
    n = vec.norm(e)
    return e * (limit / n) if n > limit else e


def axis_dead_zone(f: np.ndarray, dead_zone: float) -> np.ndarray:
    """Per-axis dead zone that keeps the full value outside (the original's rule)."""
    return np.where(np.abs(f) > dead_zone, f, 0.0)


def proportional_force_step(force_xy: np.ndarray, kp: float, dead_zone: float) -> np.ndarray:
    """The original's proportional correction, as intended: ``kp·f`` per axis beyond the dead zone.

    Args:
        force_xy: filtered in-plane force on the gripper (2) [N].
        kp: gain [m/N] (the paper's 1.35 mm/N).
        dead_zone: per-axis dead zone [N] (the paper's 2 N).

    Returns:
        Position correction (2) [m], in the direction the cloth pulls.
    """
    return kp * axis_dead_zone(np.asarray(force_xy, dtype=float), dead_zone)


def desired_force(pretension: float, fold_axis: np.ndarray | None) -> np.ndarray:
    """Desired in-plane force on the gripper (2) [N]: pulled back against the fold."""
    if fold_axis is None:
        return np.zeros(2)
    return -pretension * np.asarray(fold_axis[:2], dtype=float)


class AdmittanceCore:
    """The admittance laws over one tick.

    Args:
        preset: :class:`~drake_fold.control.presets.AdmittancePreset`.
        period: tick [s].
    """

    def __init__(self, preset, period: float) -> None:
        self.preset = preset
        self.h = float(period)
        self._params = np.array([self.h, preset.dead_zone, preset.force_saturation,
                                 preset.stiffness, preset.mass, preset.damping,
                                 preset.max_speed, preset.max_offset], dtype=float)

    def step(self, state: AdmittanceState, force_W: np.ndarray,
             fold_axis: np.ndarray | None) -> AdmittanceState:
        """Advance one tick with the measured force (3 or 2) [N]; NaN forces count as zero."""
        pr, h = self.preset, self.h
        f = np.asarray(force_W, dtype=float)[:2]
        if not vec.all_finite(f):
            f = np.zeros(2)
        f_filt = low_pass(state.force, f, pr.filter_cutoff, h)
        desired = desired_force(pr.pretension, fold_axis)
        e = f_filt - desired
        if pr.law == "off":
            return AdmittanceState(np.zeros(2), np.zeros(2), f_filt)
        if pr.law == "proportional":
            offset = saturate(proportional_force_step(e, pr.kp, pr.dead_zone), pr.max_offset)
            velocity = (offset - state.offset) / h
            return AdmittanceState(offset, saturate(velocity, max(pr.max_speed, 1e-9)), f_filt)
        # The mass–damper (compiled: follower_kernels.mass_damper_into): the force error beyond
        # the dead zone, saturated, drives a semi-implicit mass–damper (damping implicit,
        # spring explicit); its speed and offset are capped, and at the offset cap the
        # outward velocity is removed.
        x_new, v = np.empty(2), np.empty(2)
        mass_damper_into(as_f64(state.offset), as_f64(state.velocity), as_f64(f_filt),
                         as_f64(desired), self._params, x_new, v)
        return AdmittanceState(x_new, v, f_filt)


class AdmittanceFollowerCore:
    """Admittance-only follower: the cloth pulls the robot's corner along the fold.

    The in-plane mass-damper velocity is projected on the fold axis (the held edge only
    translates); the height follows an arc ``lift_height · sin(π s)`` over the progress
    ``s ∈ [0, 1]`` from the robot's start to its end corner; speed, vertical speed and
    acceleration are limited as in the MPC preset, and the workspace box is respected.

    Args:
        preset: :class:`~drake_fold.control.presets.ControllerPreset`.
        period: tick [s].
        table_top_height: table top above the base [m].
    """

    #: :class:`~.mpc.FollowerSystem` passes the task's control mode as ``collaborating``.
    reads_control_mode = True

    def __init__(self, preset, period: float, table_top_height: float = 0.20) -> None:
        self.preset = preset
        self.h = float(period)
        self.admittance = AdmittanceCore(preset.admittance, self.h)
        m = preset.mpc
        self.box_lo = np.array(m.workspace_min, dtype=float)
        self.box_lo[2] = max(self.box_lo[2], table_top_height + m.min_height_over_table)
        self.box_hi = np.array(m.workspace_max, dtype=float)

    def step(self, state, hand_p, hand_v, plan, ee_p, force, ee_yaw=None,
             collaborating: bool | None = None):
        """One tick (hand inputs unused); returns the new FollowerState.

        ``collaborating`` False (the task is not in Collaborate): the follower holds still at
        the measured grasp point ``ee_p`` [m] with its admittance reset, so the fold starts
        from the grasped corner with no force integrated before it. None (no mode input):
        the admittance runs from the first tick.
        """
        import dataclasses as dc

        from drake_fold.control.mpc_core import braking_step, step_plan_and_start, with_outputs
        from drake_fold.control.mpc_qp import MPC_BAD_INPUT, MPC_NO_PLAN, MPC_OK

        m, a = self.preset.mpc, self.preset.mpc.max_acceleration
        try:
            state = step_plan_and_start(state, plan, None, ee_p, ee_yaw,
                                        math.radians(m.yaw_offset_deg))
        except ValueError:
            return braking_step(state, self.h, a, MPC_BAD_INPUT)
        if not state.started:
            return dc.replace(state, status=MPC_BAD_INPUT)
        if collaborating is False:
            p = np.array(ee_p, dtype=float) if ee_p is not None and vec.all_finite(ee_p) \
                else state.p
            return with_outputs(dc.replace(state, p=p, v=np.zeros(3), admittance=None),
                                MPC_NO_PLAN if state.plan is None else MPC_OK)
        if state.plan is None:
            return braking_step(state, self.h, a, MPC_NO_PLAN)
        g = state.plan
        adm = self.admittance.step(state.admittance or AdmittanceState(),
                                   force if force is not None else np.zeros(3), g.fold_axis)
        axis = g.fold_axis
        v_fold = float(adm.velocity @ axis[:2])
        v_des = np.r_[v_fold * axis[:2], 0.0]
        travel = float((g.robot_end - g.robot_start)[:2] @ axis[:2])
        s = float((state.p - g.robot_start)[:2] @ axis[:2]) / travel if travel > 1e-6 else 0.0
        s_next = s + self.h * v_fold / travel if travel > 1e-6 else 0.0
        z_goal = g.robot_start[2] + self.preset.admittance.lift_height * math.sin(
            math.pi * min(max(s_next, 0.0), 1.0))
        v_des[2] = np.clip((z_goal - state.p[2]) / self.h, -m.max_vertical_speed,
                           m.max_vertical_speed)
        v_des[:2] = saturate(v_des[:2], math.sqrt(m.max_speed ** 2 - m.max_vertical_speed ** 2))
        v_new = state.v + np.clip(v_des - state.v, -a * self.h, a * self.h)
        p_new = np.clip(state.p + 0.5 * self.h * (state.v + v_new), self.box_lo, self.box_hi)
        new = dc.replace(state, p=p_new, v=v_new, admittance=adm)
        return with_outputs(new, MPC_OK)
