"""The seed cell's follower, reproduced for side-by-side comparison (``original`` preset).

Once per command tick (1.125 Hz, the original's effective robot rate) the hand's displacement
since the previous tick is added to the grasp-point target (seed-system-facts.md §5.2):

* per axis, a displacement within the dead zone (0.5 mm) is dropped;
* clamps per tick: horizontal ±47 mm, vertical +7 mm / −3.5 mm (the original clamped camera
  x/z to ±47 mm and camera y — vertical — asymmetrically; here the same limits act on W's
  horizontal and vertical axes, which is what the camera axes meant in its setup);
* optionally each step is truncated toward zero to whole millimetres (the original's ``int()``);
* the force correction the paper intended: ``kp · f`` per axis (W x, y) beyond a 2 N dead zone,
  ``kp = 1.35 mm/N``, added the same tick (the seed computed it and then overwrote it).

The orientation is kept (the original never used the hand angles). No feed-forward twist; the
IK moves to each new target at its Cartesian speed cap (the original's MoveJ at ≈ 0.53 m/s).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.control.admittance import low_pass, proportional_force_step
from drake_fold.control.mpc import FollowerSystem
from drake_fold.control.mpc_core import FollowerState, finite, step_plan_and_start, with_outputs
from drake_fold.control.mpc_qp import MPC_BAD_INPUT, MPC_NO_PLAN, MPC_OK


def original_displacement_step(delta: np.ndarray, preset) -> np.ndarray:
    """The original's per-tick hand displacement rule in W (3) [m].

    Args:
        delta: hand displacement since the previous command tick (3) [m].
        preset: :class:`~drake_fold.control.presets.OriginalPreset`.
    """
    d = np.where(np.abs(delta) <= preset.dead_zone, 0.0, np.asarray(delta, dtype=float))
    c = preset.clamp_horizontal
    d = np.array([min(max(d[0], -c), c), min(max(d[1], -c), c),
                  min(max(d[2], -preset.clamp_down), preset.clamp_up)])
    if preset.truncate_to_mm:
        d = np.trunc(d * 1000.0) / 1000.0
    return d


class OriginalFollowerCore:
    """Pure per-command-tick update of the original follower.

    Args:
        preset: :class:`~drake_fold.control.presets.ControllerPreset`.
    """

    def __init__(self, preset) -> None:
        self.preset = preset
        self.h = 1.0 / preset.original.command_rate

    def step(self, state: FollowerState, hand_p, hand_v, plan, ee_p, force, ee_yaw=None
             ) -> FollowerState:
        """One command tick; returns the new state with outputs filled."""
        try:
            state = step_plan_and_start(state, plan, hand_p, ee_p, ee_yaw, 0.0)
        except ValueError:
            return with_outputs(dataclasses.replace(state, v=np.zeros(3)), MPC_BAD_INPUT)
        if not state.started:
            return dataclasses.replace(state, status=MPC_BAD_INPUT)
        hand = np.array(hand_p, dtype=float) if finite(hand_p) else None
        if state.plan is None or hand is None:
            status = MPC_NO_PLAN if state.plan is None else MPC_BAD_INPUT
            return with_outputs(dataclasses.replace(state, v=np.zeros(3), last_hand=hand),
                                status)
        step = np.zeros(3)
        if state.last_hand is not None:
            step = original_displacement_step(hand - state.last_hand, self.preset.original)
        adm = self.preset.admittance
        f = np.asarray(force, dtype=float)[:2] if finite(force) else np.zeros(2)
        f_prev = state.admittance if isinstance(state.admittance, np.ndarray) else f
        f_filt = low_pass(f_prev, f, adm.filter_cutoff, self.h)
        if adm.law != "off":
            step[:2] += proportional_force_step(f_filt, adm.kp, adm.dead_zone)
        new = dataclasses.replace(state, p=state.p + step, v=np.zeros(3), last_hand=hand,
                                  admittance=f_filt, yaw_rate=0.0)
        return with_outputs(new, MPC_OK)


class OriginalFollower(FollowerSystem):
    """The original's follower, same ports as :class:`~.mpc.CollaborativeMpc`.

    Args:
        preset: :class:`~drake_fold.control.presets.ControllerPreset` (``original`` section).
        period: ignored unless given: the update period is ``1 / original.command_rate``.
    """

    def __init__(self, preset, period: float | None = None, table_top_height: float = 0.20
                 ) -> None:
        core = OriginalFollowerCore(preset)
        super().__init__(core, core.h if period is None else period)
        self.table_top_height = table_top_height


def command_period(preset) -> float:
    """The original follower's command period [s] (≈ 0.889 s at 1.125 Hz)."""
    return 1.0 / preset.original.command_rate if math.isfinite(
        preset.original.command_rate) else 1.0
