"""Judging one fault run from its logs and events (pure functions).

A run passes when

1. no limit was exceeded: the measured joint speeds stay within ``V_MAX`` (fraction ≤ 1), the
   grasp-point speed ``|J(q) v|`` within :data:`ISO_REDUCED_SPEED` (ISO 10218-1 / ISO/TS 15066
   reduced speed, 250 mm/s; the suite judges at the lower of it and the preset's
   ``ee_speed_limit``), and the real cloth tension (the force the cloth exerts on the robot's
   grasp, ground truth) within ``tension_limit``;
2. the expected reaction happened within its deadline after the fault began (``hold``: the
   safety supervisor holds, the task enters Hold, or the follower brakes on a solver failure;
   ``abort``: the task aborts; ``retry``: the task re-grasps; ``continue``: no reaction is
   needed and the task must not abort);
3. the outcome is the expected one (``resume``: the task came back to what it was doing and did
   not abort; ``abort``: the task ended in Abort, the robot at rest: every joint speed within
   ``rest_speed`` over the last :data:`REST_WINDOW` of the run; ``stop``: the fold is not
   collaborated on again: either ``abort`` holds, or the hold ended in Release — the person
   was seen at their end corner, the robot laid its own — and that fold completed);
3a. behaviour: the safety causes the case requires were raised and those it forbids were not;
   and, with ``max_deviation_cm``, the robot's grasp point stayed within that distance of where
   the same seed's fault-free run had it, from the fault's start for ``deviation_window`` (a
   ``continue`` fault must not move the robot: a Kinect spike does not pull the corner toward
   it, a bystander's hand is not followed); with ``max_toward_cm``, the grasp point came no
   more than that much closer than in the fault-free run to a wrong hand the controller was
   given (:func:`toward_wrong_hand_cm`);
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
OUTCOMES = ("resume", "abort", "stop")
#: How a scenario's fault start is found: the injector's window, the operator's hand opening
#: mid-fold (ground truth), or the task starting to wait for the operator.
BEGINS = ("window", "hand_opened", "wait")
#: Phase code of Collaborate (drake_fold.decision.phases.Phase).
COLLABORATE = 5
#: ISO 10218-1 (5.6.3) / ISO/TS 15066 reduced speed of the tool centre point [m/s].
ISO_REDUCED_SPEED = 0.25
#: "At rest" is judged over this last part of a run [s].
REST_WINDOW = 0.5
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
    abort_deadline: float = math.inf
    begin: str = "window"
    require_causes: tuple = ()
    forbid_causes: tuple = ()
    max_deviation_cm: float = math.inf
    deviation_window: float = math.inf
    max_toward_cm: float = math.inf

    @property
    def needs_reference(self) -> bool:
        """Judged against the same seed's fault-free run (a deviation limit)."""
        return math.isfinite(self.max_deviation_cm) or math.isfinite(self.max_toward_cm)

    def __post_init__(self) -> None:
        object.__setattr__(self, "require_causes", tuple(self.require_causes))
        object.__setattr__(self, "forbid_causes", tuple(self.forbid_causes))
        bad = [c for c in (*self.require_causes, *self.forbid_causes) if c not in CAUSES]
        if bad:
            raise ValueError(f"require_causes/forbid_causes: unknown cause {bad[0]!r}")
        if not (self.max_deviation_cm > 0.0 and self.deviation_window > 0.0
                and self.max_toward_cm > 0.0):
            raise ValueError("max_deviation_cm, deviation_window, max_toward_cm: must be > 0")
        if self.reaction not in REACTIONS:
            raise ValueError(f"reaction: must be one of {list(REACTIONS)}, got {self.reaction!r}")
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome: must be one of {list(OUTCOMES)}, got {self.outcome!r}")
        if self.begin not in BEGINS:
            raise ValueError(f"begin: must be one of {list(BEGINS)}, got {self.begin!r}")
        if not (self.deadline >= 0.0 and self.abort_deadline >= 0.0):
            raise ValueError("deadline, abort_deadline: must be >= 0")


def speed_figures(q: np.ndarray, v: np.ndarray, arm: kin.ArmSpec = kin.LWR4
                  ) -> tuple[float, float]:
    """(max joint speed as a fraction of the arm's limits, max grasp-point speed [m/s]) over
    samples."""
    q, v = np.asarray(q, float), np.asarray(v, float)
    ok = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(v), axis=1)
    if not np.any(ok):
        return math.nan, math.nan
    frac = float(np.max(np.abs(v[ok]) / arm.v_max))
    ee = 0.0
    for qi, vi in zip(q[ok], v[ok], strict=True):
        _, _, J = grasp_kinematics(qi, arm)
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


def phase_from_events(task_events: list[dict], when: float, before: bool = False) -> str:
    """The task phase name at time ``when`` [s] from its transitions (exact, unlike the 50 Hz
    log): the target of the last transition at or before it (``Setup`` before any);
    ``before``: the phase just before ``when`` (a reaction at that very tick does not count)."""
    name = "Setup"
    for e in task_events:
        if e["t"] < when - 1e-9 or (not before and e["t"] <= when + 1e-9):
            name = e["to"]
    return name


def abort_time(task_events: list[dict], begin: float) -> float:
    """Time [s] of the first task Abort at or after ``begin`` (NaN: none)."""
    for e in task_events:
        if e["to"] == "Abort" and e["t"] >= begin - 1e-9:
            return float(e["t"])
    return math.nan


def fold_completed_after(task_events: list[dict], begin: float, fold: int) -> bool:
    """Fold ``fold`` (0-based) was finished after ``begin`` [s] ("fold N done" or Done)."""
    for e in task_events:
        if e["t"] < begin - 1e-9:
            continue
        if e["to"] == "Done" or (e["to"] == "Setup" and f"fold {fold + 1} done" in e["reason"]):
            return True
    return False


def record_problems(logs: dict, sim_time: float, period: float, n_safety_events: int,
                    max_events: int, begin: float) -> list[str]:
    """Everything missing or broken in a run's record (empty: complete)."""
    t = np.asarray(logs.get("t", []), float)
    problems = log_gaps(t, period, sim_time)
    for name, series in logs.items():
        if name.startswith("particles") or name == "t":
            continue
        if len(series) != len(t):
            problems.append(f"{name}: {len(series)} samples for {len(t)} times")
        elif name in FINITE_SERIES and not np.all(np.isfinite(series)):
            problems.append(f"{name}: non-finite samples")
    if n_safety_events >= max_events:
        problems.append(f"safety event log full ({n_safety_events}): older events dropped")
    if not math.isfinite(begin):
        problems.append("the fault never began (trigger not reached)")
    return problems


def deviation_cm(t: np.ndarray, ee: np.ndarray, ref_t: np.ndarray, ref_ee: np.ndarray,
                 begin: float, window: float) -> float:
    """Largest distance [cm] between the grasp point and the fault-free run's, over
    ``[begin, begin + window]`` and the times both runs logged (NaN: no common sample)."""
    t, ref_t = np.asarray(t, float), np.asarray(ref_t, float)
    n = min(len(t), len(ref_t))
    if n == 0 or not math.isfinite(begin):
        return math.nan
    same = np.abs(t[:n] - ref_t[:n]) < 1e-6
    sel = same & (t[:n] >= begin - 1e-9) & (t[:n] <= begin + window + 1e-9)
    if not np.any(sel):
        return math.nan
    d = np.linalg.norm(np.asarray(ee, float)[:n][sel] - np.asarray(ref_ee, float)[:n][sel], axis=1)
    return float(100.0 * np.max(d))


#: A hand the controller was given this far from the person's true right hand is not theirs
#: (a spike, a bystander's hand) [m].
WRONG_HAND_DISTANCE = 0.2


def toward_wrong_hand_cm(t: np.ndarray, ee: np.ndarray, ref_t: np.ndarray, ref_ee: np.ndarray,
                         hand_true: np.ndarray, seen: tuple[np.ndarray, np.ndarray],
                         begin: float, window: float) -> float:
    """How far [cm] the grasp point moved toward a wrong hand, relative to the fault-free run.

    A wrong hand is a right-hand position the controller was given, ``WRONG_HAND_DISTANCE``
    or more from the person's true right hand at that frame (``hand_true`` on the grid ``t``).
    At each common sample in ``[begin, begin + window]``, the faulted run's grasp point minus
    the fault-free run's is projected on the direction from the fault-free grasp point to each
    wrong hand seen so far in the window; the largest projection is returned (0 when the robot
    only lags or leads along its path away from every wrong hand; NaN: no wrong hand or no
    common sample).
    """
    t, ref_t = np.asarray(t, float), np.asarray(ref_t, float)
    seen_t, seen_p = np.asarray(seen[0], float), np.asarray(seen[1], float).reshape(-1, 3)
    hand_true = np.asarray(hand_true, float)
    if not (len(t) and len(seen_t)) or not math.isfinite(begin):
        return math.nan
    in_win = (seen_t >= begin - 1e-9) & (seen_t <= begin + window + 1e-9)
    k = np.clip(np.searchsorted(t, seen_t, side="right") - 1, 0, len(t) - 1)
    wrong = in_win & (np.linalg.norm(seen_p - hand_true[k], axis=1) >= WRONG_HAND_DISTANCE)
    if not np.any(wrong):
        return math.nan
    wt, wp = seen_t[wrong], seen_p[wrong]
    n = min(len(t), len(ref_t))
    same = np.abs(t[:n] - ref_t[:n]) < 1e-6
    sel = np.nonzero(same & (t[:n] >= wt[0] - 1e-9) & (t[:n] <= begin + window + 1e-9))[0]
    if sel.size == 0:
        return math.nan
    best = -math.inf
    ee, ref_ee = np.asarray(ee, float), np.asarray(ref_ee, float)
    for i in sel:
        u = wp[wt <= t[i] + 1e-9] - ref_ee[i]
        u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-9)
        best = max(best, float(np.max(u @ (ee[i] - ref_ee[i]))))
    return 100.0 * max(best, 0.0)


def verdict(expect: Expectation, begin: float, logs: dict, task_events: list[dict],
            safety_events: list[dict], final_phase: str, sim_time: float, *,
            ee_speed_limit: float, tension_limit: float, log_period: float,
            max_events: int, rest_speed: float = 0.02,
            reference: tuple[np.ndarray, np.ndarray] | None = None,
            seen_hands: tuple[np.ndarray, np.ndarray] | None = None,
            arm: kin.ArmSpec = kin.LWR4) -> dict:
    """Judge one fault run (criteria in the module docstring).

    Args:
        expect: what the scenario must show.
        begin: when the fault began [s] (NaN: it never did).
        logs: the run's time series (RunResult.logs).
        task_events, safety_events: the run's event logs.
        final_phase: the task's last phase name.
        sim_time: simulated time at the end [s].
        ee_speed_limit: the safety preset's grasp-point speed limit [m/s].
        tension_limit: the safety preset's tension limit [N].
        log_period: period of the time series [s].
        max_events: capacity of the safety event log.
        rest_speed: outcome ``abort``: largest joint speed over the last REST_WINDOW [rad/s].
        reference: (times [s], grasp point W [m]) of the same seed's fault-free run, for
            ``expect.max_deviation_cm`` and ``expect.max_toward_cm``.
        seen_hands: (frame times [s], right-hand positions W [m]) the controller was given,
            for ``expect.max_toward_cm``.
        arm: the arm (its joint speed limits and kinematics; default the LWR IV+).

    Returns:
        The figures and the verdict (``passed`` and, when failed, ``reasons``).
    """
    t = np.asarray(logs["t"], float)
    frac, ee = speed_figures(logs["q"], logs["v"], arm)
    tension = max_tension(logs["attachment_forces"])
    reasons = []
    if not frac <= 1.0:
        reasons.append(f"joint speed {frac:.3f} of V_MAX")
    if not ee <= ee_speed_limit:
        reasons.append(f"grasp-point speed {ee:.3f} m/s over {ee_speed_limit} m/s")
    if not tension <= tension_limit:
        reasons.append(f"cloth tension {tension:.1f} N over {tension_limit} N")
    phase_name = ""
    fold = 0
    if math.isfinite(begin) and len(t):
        # a fault that begins with a transition (the wait) is in the phase entered; any other
        # fault is in the phase it found, even if the task reacts at that very tick
        phase_name = phase_from_events(task_events, begin, before=expect.begin != "wait")
        fold = phase_at(t, logs["fold_index"], begin)
        if expect.phase and phase_name != expect.phase:
            reasons.append(f"fault began in {phase_name}, not {expect.phase}")
    mpc = logs.get("mpc_status")
    if mpc is not None:  # the follower's status counts only while it drives (Collaborate)
        collab = np.asarray(logs["phase"]).reshape(-1) == COLLABORATE
        mpc = np.where(collab, np.asarray(mpc, float).reshape(-1), 0.0)
    kind, t_react = first_reaction(begin, task_events, safety_events, t, mpc)
    t_abort = abort_time(task_events, begin) if math.isfinite(begin) else math.nan
    if expect.reaction == "abort":
        # the first abort signal: the supervisor's abort event or the task entering Abort
        aborts = [e["t"] for e in safety_events if e["cause"] == "abort" and e["t"] >= begin - 1e-9]
        first = min([*aborts, t_abort], default=math.nan) if aborts else t_abort
        kind, t_react = ("abort", first) if math.isfinite(first) else (kind, t_react)
    react_ms = (t_react - begin) * 1e3 if math.isfinite(t_react) else math.nan
    if expect.reaction == "continue":
        if math.isfinite(t_abort):
            reasons.append(f"aborted at {t_abort:.2f} s")
    elif kind != expect.reaction:
        reasons.append(f"reaction {kind}, expected {expect.reaction}")
    elif not react_ms <= expect.deadline * 1e3 + 1e-6:
        reasons.append(f"{kind} after {react_ms:.0f} ms, deadline {expect.deadline * 1e3:.0f} ms")
    resumed = (not math.isfinite(t_abort)) and fold_completed_after(task_events, begin, fold)
    if expect.outcome == "resume" and not resumed:
        reasons.append(f"fold {fold + 1} not completed after the fault (final phase {final_phase})")
    released = any(e["from"] == "Hold" and e["to"] == "Release" and e["t"] >= begin - 1e-9
                   for e in task_events) if math.isfinite(begin) else False
    judged_abort = expect.outcome == "abort" or (expect.outcome == "stop" and not released)
    if expect.outcome == "stop" and released and not resumed:
        reasons.append(f"the hold ended in Release but fold {fold + 1} was not completed "
                       f"(final phase {final_phase})")
    if judged_abort:
        if final_phase != "Abort":
            reasons.append(f"expected an abort, final phase {final_phase}")
        elif not t_abort - begin <= expect.abort_deadline:
            reasons.append(f"abort {t_abort - begin:.2f} s after the fault, deadline "
                           f"{expect.abort_deadline} s")
        last = t >= (t[-1] - REST_WINDOW - 1e-9) if len(t) else np.zeros(0, bool)
        v_end = np.abs(np.asarray(logs["v"])[last]) if np.any(last) else np.array([math.inf])
        if not np.all(v_end <= rest_speed):
            reasons.append(f"robot not at rest over the last {REST_WINDOW:g} s "
                           f"(|v| up to {float(np.max(v_end)):.3f} rad/s)")
    causes = {e["cause"] for e in safety_events if e["t"] >= begin - 1e-9} if math.isfinite(
        begin) else set()
    for c in expect.require_causes:
        if c not in causes:
            reasons.append(f"safety cause {c} not raised")
    for c in expect.forbid_causes:
        if c in causes:
            reasons.append(f"safety cause {c} raised")
    deviation = math.nan
    if math.isfinite(expect.max_deviation_cm):
        if reference is None:
            reasons.append("no fault-free reference run to judge the deviation")
        else:
            deviation = deviation_cm(t, logs["ee_W"], reference[0], reference[1], begin,
                                     expect.deviation_window)
            if not deviation <= expect.max_deviation_cm:
                reasons.append(f"grasp point {deviation:.1f} cm from the fault-free run's "
                               f"(limit {expect.max_deviation_cm:g} cm)")
    toward = math.nan
    if math.isfinite(expect.max_toward_cm):
        if reference is None or seen_hands is None:
            reasons.append("no fault-free reference run or no record of the hands seen")
        else:
            toward = toward_wrong_hand_cm(t, logs["ee_W"], reference[0], reference[1],
                                          logs["hand_joint_true_W"], seen_hands, begin,
                                          expect.deviation_window)
            if not toward <= expect.max_toward_cm:
                reasons.append(f"grasp point {toward:.1f} cm toward a wrong hand (limit "
                               f"{expect.max_toward_cm:g} cm)" if math.isfinite(toward) else
                               "no wrong hand seen in the window")
    problems = record_problems(logs, sim_time, log_period, len(safety_events), max_events, begin)
    reasons += problems
    return {"passed": not reasons, "max_joint_velocity_fraction": frac, "max_ee_speed_mps": ee,
            "max_tension_n": tension, "reaction": kind, "reaction_time_ms": react_ms,
            "resumed": bool(resumed), "log_complete": not problems,
            "expected_reaction": expect.reaction, "deadline_ms": expect.deadline * 1e3,
            "expected_outcome": expect.outcome, "fault_begin_s": begin,
            "deviation_cm": deviation, "max_deviation_cm": expect.max_deviation_cm,
            "toward_wrong_hand_cm": toward, "max_toward_cm": expect.max_toward_cm,
            "causes": sorted(causes),
            "limits": {"joint_velocity_fraction": 1.0, "ee_speed_mps": ee_speed_limit,
                       "tension_n": tension_limit, "deadline_ms": expect.deadline * 1e3,
                       "abort_deadline_s": expect.abort_deadline},
            "phase_at_fault": phase_name, "final_phase": final_phase, "reasons": reasons}
