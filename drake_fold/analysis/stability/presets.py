"""Controller preset (``controllers/*.yaml``) → :class:`LoopParameters` of its force loop.

Which loop each follower closes:

* ``mpc`` (default): admittance offset → MPC (its unconstrained linear feedback) → diff-IK →
  robot, at the controller tick ``period``;
* ``admittance``: admittance offset → diff-IK → robot (the follower passes the target through);
* ``original``: the proportional law ``kp`` increments the target once per command tick
  ``1 / original.command_rate``; the robot reaches each target within the tick.

Delay budget (assumptions, overridable with ``delay_ms``): the F/T sample and its transport
(one F/T period, 2 ms at 500 Hz), the link to the robot controller (one 2 ms LCM/FRI cycle), the
KRC's interpolation dead time (one 12 ms KRC2 interpolation cycle) and its servo lag (a first-
order 20 ms time constant). For the original the robot is commanded by a blocking move that
finishes inside the 0.89 s tick (lag 0.1 s, no extra dead time: the measurement of a tick sees
the end of the previous move). The Kinect latency (0.06 s) is feed-forward and reported only.
"""

from __future__ import annotations

import dataclasses

from drake_fold.analysis.stability.models import FollowerModel, LoopParameters
from drake_fold.analysis.stability.mpc import mpc_follower_from_preset


@dataclasses.dataclass(frozen=True)
class DelayBudget:
    """Transport delays and robot lag of the force loop [s]."""

    sensor: float = 0.002
    link: float = 0.002
    krc_dead_time: float = 0.012
    krc_time_constant: float = 0.020
    kinect_latency: float = 0.06

    @property
    def total(self) -> float:
        """Sum of the transport delays (sensor + link + KRC dead time) [s]."""
        return self.sensor + self.link + self.krc_dead_time


#: The original cell: blocking RoboDK moves that finish inside the 1.125 Hz tick.
ORIGINAL_BUDGET = DelayBudget(sensor=0.0, link=0.0, krc_dead_time=0.0, krc_time_constant=0.1)


def budget_for(preset) -> DelayBudget:
    """The delay budget this module assumes for a preset's follower."""
    return ORIGINAL_BUDGET if preset.follower == "original" else DelayBudget()


def loop_period(preset) -> float:
    """The force loop's command period [s]: 1/command_rate for the original, else the tick."""
    if preset.follower == "original":
        return 1.0 / float(preset.original.command_rate)
    return float(preset.period)


def parameters_from_preset(preset, cloth_stiffness: float, delay_ms: float | None = None,
                           period: float | None = None, gain_scale: float = 1.0
                           ) -> LoopParameters:
    """The loop parameters of one preset.

    Args:
        preset: a :class:`~drake_fold.control.presets.ControllerPreset`.
        cloth_stiffness: held-edge tension stiffness [N/m].
        delay_ms: total transport delay (sensor + link + KRC dead time) [ms]; None = budget.
        period: command period override [s] (for the rate maps); None = the preset's.
        gain_scale: factor on the force law [-].
    """
    adm = preset.admittance
    T = loop_period(preset) if period is None else float(period)
    budget = budget_for(preset)
    total = budget.total if delay_ms is None else float(delay_ms) * 1e-3
    if preset.follower == "mpc":
        follower = mpc_follower_from_preset(preset.mpc, T)
    else:
        follower = FollowerModel.identity()
    law = adm.law
    step_clamp = 0.0
    if preset.follower == "original":
        law = "proportional" if adm.law != "off" else "off"
        step_clamp = float(preset.original.clamp_horizontal)
    return LoopParameters(
        name=preset.name, period=T, law=law, cloth_stiffness=float(cloth_stiffness),
        mass=float(adm.mass), damping=float(adm.damping), stiffness=float(adm.stiffness),
        kp=float(adm.kp), gain_scale=float(gain_scale),
        filter_cutoff=float(adm.filter_cutoff), sensor_delay=total, link_delay=0.0,
        krc_delay=0.0, krc_time_constant=budget.krc_time_constant,
        kinect_latency=budget.kinect_latency, follower=follower,
        pretension=float(adm.pretension), dead_zone=float(adm.dead_zone),
        force_saturation=float(adm.force_saturation), max_speed=float(adm.max_speed),
        max_offset=float(adm.max_offset) if preset.follower != "original" else 0.0,
        step_clamp=step_clamp, hand_feedforward=preset.follower in ("mpc", "original"))
