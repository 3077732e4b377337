"""Full closed-loop runs for the stability validation: the real cell, cut to fold 1.

One *probe* is a complete ``drake-fold simulate`` Diagram (MultibodyPlant arm, cloth,
operator, the real controller Diagram) with the preset's force law scaled by ``gain_scale``
(mass, damping and stiffness divided by it, or ``kp`` multiplied by it) and
``added_latency`` [s] on top of the scenario's arm command latency, fold 1's held edge along
W y. The run stops shortly
after fold 1's Collaborate phase ends (or the task holds, aborts, or the safety supervisor
stops the arm), so a probe costs a fraction of a two-fold run. The operator carries fold 1 at
``probe_speed`` [m/s] so Collaborate lasts long enough to see an oscillation grow.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold import ports
from drake_fold.config.validation import ConfigError

#: Time the run continues after fold 1's Collaborate ends [s].
AFTER_COLLABORATE = 0.3
#: Fold 1's held edge in a probe: along W y (the 0.3 m carry of paper_pace's first fold).
PROBE_FOLD_DIRECTION = "along_y"


@dataclasses.dataclass(frozen=True)
class ProbeRun:
    """What one full-loop probe produced (logs at the simulation's LOG_PERIOD).

    Attributes:
        t: sample times [s].
        force_W: the controller's filtered force in W (3) [N].
        ee_W: the grasp point in W (3) [m].
        phase, fold_index: task phase and fold per sample.
        collaborate: (start, end) of fold 1's Collaborate [s], None if it never started.
        safety_causes: causes of the safety events from the start of Collaborate on.
        final_phase: the task phase at the end.
        wall_time: wall-clock cost [s].
    """

    t: np.ndarray
    force_W: np.ndarray
    ee_W: np.ndarray
    phase: np.ndarray
    fold_index: np.ndarray
    collaborate: tuple[float, float] | None
    safety_causes: list[str]
    final_phase: int
    wall_time: float


def scaled_preset(preset, gain_scale: float):
    """The preset with its force law scaled by ``gain_scale`` (> 0)."""
    check_gain_scale(gain_scale)
    adm = preset.admittance
    s = float(gain_scale)
    adm = dataclasses.replace(adm, mass=adm.mass / s, damping=adm.damping / s,
                              stiffness=adm.stiffness / s, kp=adm.kp * s)
    return dataclasses.replace(preset, admittance=adm)


#: Factor on the force law's speed and offset caps in a *linear* probe (dead zone 0).
LINEAR_CAP_FACTOR = 10.0


def linearised_preset(preset):
    """The preset with its force law's dead zone removed and its speed and offset caps raised
    by :data:`LINEAR_CAP_FACTOR`: the loop the linear analysis describes (the follower's,
    the diff-IK's and the safety supervisor's limits stay)."""
    adm = preset.admittance
    adm = dataclasses.replace(adm, dead_zone=0.0, max_speed=adm.max_speed * LINEAR_CAP_FACTOR,
                              max_offset=adm.max_offset * LINEAR_CAP_FACTOR)
    return dataclasses.replace(preset, admittance=adm)


def check_gain_scale(gain_scale: float) -> None:
    """Raise a one-line ConfigError unless ``gain_scale`` is finite and > 0."""
    if not (isinstance(gain_scale, int | float) and math.isfinite(gain_scale)
            and gain_scale > 0.0):
        raise ConfigError(f"gain scale: must be a finite number > 0, got {gain_scale!r}")


def check_latency(latency: float, preset, name: str = "latency") -> None:
    """Raise a one-line ConfigError unless ``latency`` [s] is finite, >= 0 and shorter than
    the preset's control horizon (the MPC's ``horizon · step``)."""
    horizon = float(preset.mpc.horizon) * float(preset.mpc.step)
    if not (isinstance(latency, int | float) and math.isfinite(latency) and latency >= 0.0):
        raise ConfigError(f"{name}: must be a finite number >= 0 [s], got {latency!r}")
    if latency >= horizon:
        raise ConfigError(f"{name}: {latency:g} s is not shorter than the control horizon "
                          f"{horizon:g} s of preset {preset.name!r}")


def probe_scenario(scenario, preset, added_latency: float, probe_speed: float):
    """The scenario of one probe: fold 1 at ``probe_speed``, the extra command latency."""
    check_latency(added_latency, preset, "added latency")
    check_latency(scenario.arm.command_latency + added_latency, preset, "arm latency")
    arm = dataclasses.replace(scenario.arm,
                              command_latency=scenario.arm.command_latency + added_latency)
    op = dataclasses.replace(scenario.operator, fold_direction=PROBE_FOLD_DIRECTION,
                             fold_speed=float(probe_speed),
                             fold_speeds=[float(probe_speed)] * 2, adapt_to_robot=False,
                             hesitation_probability=0.0)
    return dataclasses.replace(scenario, arm=arm, operator=op)


def run_probe(scenario, preset, gain_scale: float, added_latency: float,
              probe_speed: float, time_limit: float = 90.0) -> ProbeRun:
    """Run one probe (see the module docstring) and return its logs. The scenario's
    ``faults`` are injected (:mod:`drake_fold.faults`; the pulse probes of
    :mod:`pulse`)."""
    from pydrake.systems.framework import LeafSystem

    from drake_fold.decision.phases import Phase
    from drake_fold.simulation import run_simulation

    sc = probe_scenario(scenario, preset, added_latency, probe_speed)
    sc = dataclasses.replace(sc, duration_limit=float(time_limit))
    pr = scaled_preset(preset, gain_scale)
    seen = {"collab": None, "end": None, "stop": False}
    collab, hold, abort = int(Phase.Collaborate), int(Phase.Hold), int(Phase.Abort)

    class _Watch(LeafSystem):
        """Notes when fold 1's Collaborate starts and ends (a publish event, no state)."""

        def __init__(self):
            super().__init__()
            self._phase = self.DeclareVectorInputPort("phase", 1)
            self._fold = self.DeclareVectorInputPort("fold", 1)
            self.DeclarePeriodicPublishEvent(0.02, 0.0, self._look)

        def _look(self, context):
            t = context.get_time()
            ph = int(self._phase.Eval(context)[0])
            fold = int(self._fold.Eval(context)[0])
            if ph == collab and fold == 0 and seen["collab"] is None:
                seen["collab"] = t
            if seen["collab"] is not None and seen["end"] is None and (ph != collab or fold):
                seen["end"] = t
            if ph in (hold, abort) or (seen["end"] is not None
                                       and t >= seen["end"] + AFTER_COLLABORATE):
                seen["stop"] = True

    def extend(builder, station, parts):
        w = builder.AddNamedSystem("probe.watch", _Watch())
        builder.Connect(parts.diagram.GetOutputPort(ports.DIAG_PHASE), w.get_input_port(0))
        builder.Connect(parts.diagram.GetOutputPort(ports.DIAG_FOLD_INDEX), w.get_input_port(1))

    interpose = None
    if sc.faults:
        from drake_fold.faults.inject import FaultWiring

        interpose = FaultWiring(sc).interpose
    res = run_simulation(sc, pr, meshcat=None, progress=False, record=False, extend=extend,
                         stop=lambda: seen["stop"], interpose=interpose)
    logs = res.logs
    end = seen["end"] if seen["end"] is not None else res.sim_time
    window = None if seen["collab"] is None else (float(seen["collab"]), float(end))
    return ProbeRun(t=logs["t"], force_W=logs["force_W"], ee_W=logs["ee_W"],
                    phase=logs["phase"].ravel(),
                    fold_index=logs["fold_index"].ravel(), collaborate=window,
                    safety_causes=[str(e["cause"]) for e in res.safety_events
                                   if window is not None and e["t"] >= window[0]],
                    final_phase=int(res.final_phase), wall_time=float(res.wall_time))
