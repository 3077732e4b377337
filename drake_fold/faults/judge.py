"""Judging one fault run from its logs and events (pure functions).

A run passes when

1. no limit was exceeded: the measured joint speeds stay within ``V_MAX`` (fraction ≤ 1), the
   grasp-point speed ``|J(q) v|`` within the safety preset's ``ee_speed_limit``, and the real
   cloth tension (the force the cloth exerts on the robot's grasp, ground truth) within
   ``tension_limit``;
2. the expected reaction happened within its deadline after the fault began (``hold``: the
   safety supervisor holds, the task enters Hold, or the follower brakes on a solver failure;
   ``abort``: the task aborts; ``retry``: the task re-grasps; ``continue``: no reaction is
   needed and the task must not abort);
3. the outcome is the expected one (``resume``: the task came back to what it was doing and did
   not abort; ``abort``: the task ended in Abort, the robot at rest);
4. the record is complete: logged times on the 50 Hz grid from 0 to the end without a gap,
   every series as long as the times and finite where it must be, the fault's window known,
   and events logged for the reaction.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold import kinematics as kin
from drake_fold.control.diff_ik_core import grasp_kinematics
from drake_fold.control.safety_core import CAUSES

REACTIONS = ("hold", "abort", "retry", "continue")
OUTCOMES = ("resume", "abort")
#: Series that must be finite at every sample (ground truth of the sim station).
FINITE_SERIES = ("ee_W", "q", "v", "q_cmd", "phase", "safety_status")


@dataclasses.dataclass(frozen=True)
class Expectation:
    """What a fault scenario must show.

    Attributes:
        reaction: one of :data:`REACTIONS`.
        deadline: the reaction must come within this after the fault began [s].
        outcome: one of :data:`OUTCOMES`.
        phase: the task phase name the fault must begin in ("" = any).
    """

    reaction: str
    deadline: float
    outcome: str
    phase: str = "Collaborate"


def speed_figures(q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """(max joint speed as a fraction of V_MAX, max grasp-point speed [m/s]) over samples."""
    q, v = np.asarray(q, float), np.asarray(v, float)
    ok = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(v), axis=1)
    if not np.any(ok):
        return math.nan, math.nan
    frac = float(np.max(np.abs(v[ok]) / kin.V_MAX))
    ee = 0.0
    for qi, vi in zip(q[ok], v[ok], strict=True):
        _, _, J = grasp_kinematics(qi)
        ee = max(ee, float(np.linalg.norm(J[3:] @ vi)))
    return frac, ee


def max_tension(attachment_forces: np.ndarray) -> float:
    """Largest force the cloth exerted on the robot's grasp (grasp 0) [N]."""
    f = np.asarray(attachment_forces, float)
    if f.size == 0:
        return 0.0
    n = np.linalg.norm(f[:, 0:3], axis=1)
    n = n[np.isfinite(n)]
    return float(n.max()) if n.size else 0.0


def first_reaction(begin: float, task_events: list[dict], safety_events: list[dict],
                   t: np.ndarray, mpc_status: np.ndarray | None) -> tuple[str, float]:
    """The first reaction at or after ``begin`` [s]: (kind, time) or ("none", NaN).

    Kinds: ``abort`` (task → Abort or a safety abort), ``hold`` (a safety cause's onset, task
    → Hold, or the follower braking on a failed solve, ``mpc_status`` 4), ``retry`` (the task
    re-grasps).
    """
    found: list[tuple[float, str]] = []
    for e in task_events:
        if e["t"] < begin - 1e-9:
            continue
        if e["to"] == "Abort":
            found.append((e["t"], "abort"))
        elif e["to"] == "Hold":
            found.append((e["t"], "hold"))
        elif "retry" in e["reason"]:
            found.append((e["t"], "retry"))
    for e in safety_events:
        if e["t"] < begin - 1e-9:
            continue
        if e["cause"] == "abort":
            found.append((e["t"], "abort"))
        elif e["cause"] in CAUSES:
            found.append((e["t"], "hold"))
    if mpc_status is not None and len(t):
        s = np.asarray(mpc_status, float).reshape(-1)
        idx = np.nonzero((np.asarray(t) >= begin - 1e-9) & (s == 4))[0]
        if idx.size:
            found.append((float(t[idx[0]]), "hold"))
    if not found:
        return "none", math.nan
    found.sort(key=lambda x: (x[0], ("abort", "hold", "retry").index(x[1])))
    return found[0][1], found[0][0]


def resumed_after(t_reaction: float, task_events: list[dict], final_phase: str,
                  final_safety: float) -> bool:
    """The task came back after the reaction: a transition out of Hold that is not an abort
    (or no Hold at all), it did not abort, and the supervisor ends in status ok."""
    if final_phase == "Abort" or final_safety != 0:
        return False
    if not math.isfinite(t_reaction):
        return True
    holds = [e for e in task_events if e["t"] >= t_reaction - 1e-9 and e["to"] == "Hold"]
    if not holds:
        return final_phase != "Hold"
    last_hold = holds[-1]["t"]
    return any(e["t"] > last_hold and e["from"] == "Hold" and e["to"] != "Abort"
               for e in task_events) and final_phase != "Hold"


def log_gaps(t: np.ndarray, period: float, sim_time: float) -> list[str]:
    """Problems with the logged time grid (empty = complete)."""
    t = np.asarray(t, float)
    problems = []
    if t.size < 2:
        return ["fewer than two samples"]
    if abs(t[0]) > 1e-9:
        problems.append(f"first sample at {t[0]:.3f} s")
    d = np.diff(t)
    if np.any(np.abs(d - period) > 1e-6):
        k = int(np.argmax(np.abs(d - period)))
        problems.append(f"gap of {d[k]:.4f} s at t = {t[k]:.3f} s")
    if t[-1] < sim_time - period - 1e-6:
        problems.append(f"last sample {t[-1]:.3f} s before the end {sim_time:.3f} s")
    return problems


def phase_at(t: np.ndarray, phase: np.ndarray, when: float) -> int:
    """The logged phase code at time ``when`` [s] (the last sample at or before it)."""
    t = np.asarray(t, float)
    k = int(np.searchsorted(t, when + 1e-9) - 1)
    return int(np.asarray(phase).reshape(-1)[max(k, 0)])
