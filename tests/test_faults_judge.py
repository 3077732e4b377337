"""Judging a fault run (drake_fold.faults.judge) on synthetic logs and events."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_fold import kinematics as kin
from drake_fold.faults.judge import (
    Expectation,
    first_reaction,
    fold_completed_after,
    log_gaps,
    max_tension,
    phase_at,
    resumed_after,
    speed_figures,
    verdict,
)

Q0 = np.deg2rad([0.0, -35.0, 0.0, 85.0, 0.0, -60.0, 0.0])
PERIOD = 0.02


def _logs(T=10.0, v_joint0=0.0, tension=5.0, phase_switch=(2.0, 5)):
    t = np.arange(0.0, T + 1e-9, PERIOD)
    n = len(t)
    q = np.tile(Q0, (n, 1))
    v = np.zeros((n, 7))
    v[:, 0] = v_joint0
    forces = np.zeros((n, 6))
    forces[:, 2] = tension
    phase = np.where(t >= phase_switch[0], phase_switch[1], 4).astype(float)[:, None]
    return {"t": t, "q": q, "v": v, "q_cmd": q.copy(), "ee_W": np.zeros((n, 3)),
            "phase": phase, "fold_index": np.zeros((n, 1)), "safety_status": np.zeros((n, 1)),
            "attachment_forces": forces, "mpc_status": np.zeros((n, 1)),
            "hand_closed_true": np.ones((n, 1))}


def _ev(t, a, b, reason=""):
    return {"t": t, "from": a, "to": b, "reason": reason}


def test_speed_figures_and_tension():
    logs = _logs(v_joint0=0.5 * kin.V_MAX[0])
    frac, ee = speed_figures(logs["q"], logs["v"])
    assert frac == pytest.approx(0.5)
    assert 0.0 < ee < 0.5 * kin.V_MAX[0] * 1.2  # joint 0 at ≤ 1.2 m radius
    logs["v"][3] = np.nan  # a non-finite sample is skipped, not counted as fast
    assert speed_figures(logs["q"], logs["v"])[0] == pytest.approx(0.5)
    assert max_tension(logs["attachment_forces"]) == pytest.approx(5.0)
    assert max_tension(np.zeros((0, 6))) == 0.0


def test_first_reaction_orders_by_time_and_prefers_abort():
    task = [_ev(1.0, "Collaborate", "Hold"), _ev(3.0, "Hold", "Abort")]
    safety = [{"t": 2.5, "cause": "kinect_stale", "detail": ""}]
    assert first_reaction(2.0, task, safety, np.array([]), None) == ("hold", 2.5)
    assert first_reaction(0.5, task, safety, np.array([]), None) == ("hold", 1.0)
    both = [{"t": 2.0, "cause": "ft_overload", "detail": ""}, {"t": 2.0, "cause": "abort",
                                                                "detail": ""}]
    assert first_reaction(2.0, [], both, np.array([]), None) == ("abort", 2.0)
    t = np.arange(0, 3, 0.02)
    status = np.where(t >= 1.5, 4, 0)
    assert first_reaction(1.0, [], [], t, status)[0] == "hold"
    assert first_reaction(1.0, [], [], t, status)[1] == pytest.approx(1.5)
    retry = [_ev(4.0, "Collaborate", "RobotApproach", "grasp failed: slip; retry 1")]
    assert first_reaction(3.0, retry, [], t, None) == ("retry", 4.0)
    kind, when = first_reaction(5.0, task, safety, t, status)
    assert kind == "none" and math.isnan(when)


def test_resume_and_fold_completion():
    events = [_ev(1.0, "Collaborate", "Hold"), _ev(2.0, "Hold", "Collaborate"),
              _ev(4.0, "Collaborate", "Release"), _ev(6.0, "Release", "Setup", "fold 1 done")]
    assert resumed_after(1.0, events, "Setup", 0)
    assert not resumed_after(1.0, events[:1], "Hold", 0)
    assert not resumed_after(1.0, events, "Abort", 0)
    assert fold_completed_after(events, 0.5, 0)
    assert not fold_completed_after(events, 0.5, 1)
    assert not fold_completed_after(events, 7.0, 0)


def test_phase_from_events_is_exact_at_a_transition():
    from drake_fold.faults.judge import phase_from_events

    assert phase_from_events(EVENTS, 0.0) == "Setup"
    assert phase_from_events(EVENTS, 2.0) == "Collaborate"
    assert phase_from_events(EVENTS, 1.999) == "Grasp"
    assert phase_from_events(EVENTS, 2.0, before=True) == "Grasp"
    assert phase_from_events(EVENTS, 2.001, before=True) == "Collaborate"


def test_a_reaction_at_the_fault_tick_does_not_change_the_fault_phase():
    events = [*EVENTS[:2], _ev(3.0, "Collaborate", "Hold"), _ev(4.0, "Hold", "Collaborate"),
              *EVENTS[3:]]
    v = _verdict(HOLD_RESUME, 3.0, _logs(), events, [])
    assert v["phase_at_fault"] == "Collaborate" and v["reaction_time_ms"] == 0.0
    assert v["passed"], v["reasons"]


def test_log_gaps_and_phase_at():
    t = np.arange(0.0, 10.0 + 1e-9, PERIOD)
    assert log_gaps(t, PERIOD, 10.0) == []
    assert log_gaps(np.delete(t, 100), PERIOD, 10.0)[0].startswith("gap of 0.0400 s")
    assert "before the end" in log_gaps(t[:200], PERIOD, 10.0)[0]
    assert log_gaps(t[1:], PERIOD, 10.0)[0].startswith("first sample")
    phase = np.where(t >= 2.0, 5, 4)
    assert phase_at(t, phase, 1.99) == 4 and phase_at(t, phase, 2.0) == 5


def _verdict(expect, begin, logs, task, safety, final="Setup", sim_time=10.0):
    return verdict(expect, begin, logs, task, safety, final, sim_time, ee_speed_limit=0.4,
                   tension_limit=40.0, log_period=PERIOD, max_events=2000)


HOLD_RESUME = Expectation(reaction="hold", deadline=0.3, outcome="resume")
EVENTS = [_ev(0.5, "RobotApproach", "Grasp"), _ev(2.0, "Grasp", "Collaborate"), _ev(3.2, "Collaborate", "Hold"),
          _ev(4.0, "Hold", "Collaborate"), _ev(5.0, "Collaborate", "Release"),
          _ev(7.0, "Release", "Setup", "fold 1 done")]


def test_verdict_pass():
    v = _verdict(HOLD_RESUME, 3.0, _logs(), EVENTS, [])
    assert v["passed"], v["reasons"]
    assert v["reaction"] == "hold" and v["reaction_time_ms"] == pytest.approx(200.0)
    assert v["resumed"] and v["log_complete"] and v["phase_at_fault"] == "Collaborate"


@pytest.mark.parametrize("change, reason", [
    (dict(begin=2.5, task=[_ev(2.0, "Grasp", "Collaborate"), _ev(3.0, "Collaborate", "Hold")]),
     "after 500 ms"),
    (dict(task=EVENTS[:4]), "fold 1 not completed"),
    (dict(logs=_logs(v_joint0=1.2 * kin.V_MAX[0])), "joint speed"),
    (dict(logs=_logs(tension=55.0)), "cloth tension"),
    (dict(begin=1.0), "fault began in Grasp"),
    (dict(begin=math.nan), "never began"),
    (dict(sim_time=12.0), "before the end"),
    (dict(task=[*EVENTS, _ev(8.0, "Setup", "Abort")], final="Abort"), "fold 1 not completed"),
])
def test_verdict_failures(change, reason):
    args = dict(begin=3.0, logs=_logs(), task=EVENTS, final="Setup", sim_time=10.0)
    args.update(change)
    v = _verdict(HOLD_RESUME, args["begin"], args["logs"], args["task"], [], args["final"],
                 args["sim_time"])
    assert not v["passed"]
    assert any(reason in r for r in v["reasons"]), v["reasons"]


def test_verdict_abort_outcome_needs_rest_and_deadline():
    expect = Expectation(reaction="abort", deadline=0.05, outcome="abort", abort_deadline=0.05)
    events = [_ev(2.0, "Grasp", "Collaborate"), _ev(3.02, "Collaborate", "Abort")]
    v = _verdict(expect, 3.0, _logs(), events, [], final="Abort")
    assert v["passed"], v["reasons"]
    late = [_ev(2.0, "Grasp", "Collaborate"), _ev(3.5, "Collaborate", "Abort")]
    assert not _verdict(expect, 3.0, _logs(), late, [], final="Abort")["passed"]
    # the supervisor's abort event counts as the reaction; the task follows a tick later
    supervisor = [{"t": 3.0, "cause": "ft_overload", "detail": ""},
                  {"t": 3.0, "cause": "abort", "detail": "ft_overload"}]
    v = _verdict(expect, 3.0, _logs(), events, supervisor, final="Abort")
    assert v["passed"] and v["reaction_time_ms"] == pytest.approx(0.0)
    moving = _logs(v_joint0=0.3)
    v = _verdict(expect, 3.0, moving, events, [], final="Abort")
    assert any("not at rest" in r for r in v["reasons"])


def test_verdict_continue_fails_only_on_abort_or_limits():
    expect = Expectation(reaction="continue", deadline=0.0, outcome="resume")
    assert _verdict(expect, 3.0, _logs(), EVENTS, [])["passed"]
    aborted = [*EVENTS[:3], _ev(3.5, "Collaborate", "Abort")]
    v = _verdict(expect, 3.0, _logs(), aborted, [], final="Abort")
    assert not v["passed"] and any("aborted" in r for r in v["reasons"])


def test_expectation_rejects_bad_values():
    with pytest.raises(ValueError):
        Expectation(reaction="dance", deadline=1.0, outcome="resume")
    with pytest.raises(ValueError):
        Expectation(reaction="hold", deadline=1.0, outcome="later")
    with pytest.raises(ValueError):
        Expectation(reaction="hold", deadline=-1.0, outcome="resume")
    with pytest.raises(ValueError):
        Expectation(reaction="hold", deadline=1.0, outcome="resume", begin="whenever")


def test_follower_status_counts_only_while_it_drives():
    expect = Expectation(reaction="hold", deadline=0.5, outcome="resume", phase="")
    events = [_ev(2.0, "Grasp", "Collaborate"), _ev(7.0, "Release", "Setup", "fold 1 done")]
    logs = _logs()
    k = (logs["t"] >= 3.1) & (logs["t"] < 3.3)
    logs["mpc_status"][k] = 4
    v = _verdict(expect, 3.0, logs, events, [])
    assert v["reaction"] == "hold" and v["reaction_time_ms"] == pytest.approx(100.0, abs=1e-6)
    idle = _logs(phase_switch=(9.0, 5))  # the follower's output is not used before 9 s
    idle["mpc_status"][k] = 4
    assert _verdict(expect, 3.0, idle, events, [])["reaction"] == "none"


def test_at_rest_is_judged_over_the_last_half_second():
    expect = Expectation(reaction="abort", deadline=0.05, outcome="abort")
    events = [_ev(2.0, "Grasp", "Collaborate"), _ev(3.02, "Collaborate", "Abort")]
    logs = _logs()
    logs["v"][-20:-1, 3] = 0.05  # moving 0.4 s before the end, still at the last sample
    v = _verdict(expect, 3.0, logs, events, [], final="Abort")
    assert any("last 0.5 s" in r for r in v["reasons"]), v["reasons"]
    logs = _logs()
    logs["v"][-30, 3] = 0.05  # 0.58 s before the end: outside the window
    assert _verdict(expect, 3.0, logs, events, [], final="Abort")["passed"]


def test_required_and_forbidden_causes():
    events = [_ev(2.0, "Grasp", "Collaborate"), _ev(3.02, "Collaborate", "Abort")]
    overload = [{"t": 3.0, "cause": "ft_overload", "detail": ""},
                {"t": 3.0, "cause": "abort", "detail": "ft_overload"}]
    need = Expectation(reaction="abort", deadline=0.05, outcome="abort",
                       require_causes=["ft_overload"])
    assert _verdict(need, 3.0, _logs(), events, overload, final="Abort")["passed"]
    other = [{"t": 3.0, "cause": "tension", "detail": ""}, {"t": 3.0, "cause": "abort",
                                                             "detail": "tension"}]
    v = _verdict(need, 3.0, _logs(), events, other, final="Abort")
    assert "safety cause ft_overload not raised" in v["reasons"]
    # a cause raised before the fault does not count
    early = [{"t": 1.0, "cause": "ft_overload", "detail": ""}]
    v = _verdict(need, 3.0, _logs(), events, early, final="Abort")
    assert "safety cause ft_overload not raised" in v["reasons"]
    forbid = Expectation(reaction="continue", deadline=0.0, outcome="resume",
                         forbid_causes=["ft_overload"])
    v = _verdict(forbid, 3.0, _logs(), EVENTS, [{"t": 3.1, "cause": "ft_overload",
                                                  "detail": ""}])
    assert "safety cause ft_overload raised" in v["reasons"]
    with pytest.raises(ValueError, match="unknown cause"):
        Expectation(reaction="hold", deadline=1.0, outcome="resume", require_causes=["nope"])


def test_deviation_from_the_fault_free_run():
    expect = Expectation(reaction="continue", deadline=0.0, outcome="resume",
                         max_deviation_cm=2.0, deviation_window=1.0)
    logs = _logs()
    t = logs["t"]
    ref = (t.copy(), np.zeros((len(t), 3)))
    logs["ee_W"][(t >= 3.2) & (t < 3.4), 1] = 0.015  # 1.5 cm toward a spike: within 2 cm
    v = _verdict(expect, 3.0, logs, EVENTS, [], )
    assert any("fault-free reference" in r for r in v["reasons"])  # no reference given
    v = verdict(expect, 3.0, logs, EVENTS, [], "Setup", 10.0, ee_speed_limit=0.25,
                tension_limit=40.0, log_period=PERIOD, max_events=2000, reference=ref)
    assert v["passed"] and v["deviation_cm"] == pytest.approx(1.5), v["reasons"]
    logs["ee_W"][(t >= 3.5) & (t < 3.6), 0] = 0.03  # 3 cm, inside the 1 s window
    v = verdict(expect, 3.0, logs, EVENTS, [], "Setup", 10.0, ee_speed_limit=0.25,
                tension_limit=40.0, log_period=PERIOD, max_events=2000, reference=ref)
    assert not v["passed"] and v["deviation_cm"] == pytest.approx(3.0)
    logs = _logs()
    logs["ee_W"][t >= 4.5, 0] = 0.05  # after the window: not judged
    v = verdict(expect, 3.0, logs, EVENTS, [], "Setup", 10.0, ee_speed_limit=0.25,
                tension_limit=40.0, log_period=PERIOD, max_events=2000, reference=ref)
    assert v["passed"] and v["deviation_cm"] == pytest.approx(0.0)
    assert v["limits"]["ee_speed_mps"] == 0.25 and v["limits"]["deadline_ms"] == 0.0


def test_stop_outcome_is_an_abort_or_a_hold_that_ends_in_release():
    expect = Expectation(reaction="hold", deadline=0.3, outcome="stop", abort_deadline=5.0)
    start = [_ev(2.0, "Grasp", "Collaborate"), _ev(3.1, "Collaborate", "Hold")]
    aborted = [*start, _ev(6.0, "Hold", "Abort")]
    v = _verdict(expect, 3.0, _logs(), aborted, [], final="Abort")
    assert v["passed"], v["reasons"]
    released = [*start, _ev(5.0, "Hold", "Release"), _ev(7.0, "Release", "Setup", "fold 1 done")]
    v = _verdict(expect, 3.0, _logs(), released, [], final="WaitForOperator")
    assert v["passed"], v["reasons"]
    # a release that never completes the fold, or a hold that resumes collaborating, fails
    stuck = [*start, _ev(5.0, "Hold", "Release")]
    v = _verdict(expect, 3.0, _logs(), stuck, [], final="Release")
    assert any("not completed" in r for r in v["reasons"]), v["reasons"]
    resumed = [*start, _ev(4.0, "Hold", "Collaborate"), _ev(5.0, "Collaborate", "Release"),
               _ev(7.0, "Release", "Setup", "fold 1 done")]
    v = _verdict(expect, 3.0, _logs(), resumed, [], final="WaitForOperator")
    assert any("expected an abort" in r for r in v["reasons"]), v["reasons"]
    # an abort that leaves the robot moving fails as an abort outcome does
    v = _verdict(expect, 3.0, _logs(v_joint0=0.3), aborted, [], final="Abort")
    assert any("not at rest" in r for r in v["reasons"]), v["reasons"]


def test_moving_toward_a_wrong_hand_is_measured_along_the_direction_to_it():
    from drake_fold.faults.judge import toward_wrong_hand_cm

    t = np.arange(0.0, 3.0 + 1e-9, PERIOD)
    ref = np.tile([0.5, 0.0, 0.3], (len(t), 1))  # the fault-free grasp point holds still
    hand = ref + [0.0, 0.0, 0.05]
    spike_t = np.array([1.0, 1.1])
    spike_p = np.array([[0.5, 0.5, 0.35], [0.5, 0.6, 0.35]])  # 0.5-0.6 m to the side (+y)
    seen = (spike_t, spike_p)
    # 3 cm off along x (a lag along the path) is no closer to hands straight along +y
    lag = ref + [0.03, 0.0, 0.0]
    assert toward_wrong_hand_cm(t, lag, t, ref, hand, seen, 1.0, 1.5) == pytest.approx(0.0)
    # 3 cm toward them (from t = 1.2 s) is 3 cm
    pulled = ref.copy()
    pulled[t >= 1.2, 1] += 0.03
    assert toward_wrong_hand_cm(t, pulled, t, ref, hand, seen, 1.0, 1.5) == pytest.approx(
        3.0 * 0.6 / np.hypot(0.6, 0.05))  # along the direction to the hand at +0.6 m
    # away from them (-y) is 0; after the window it is not counted
    away = ref.copy()
    away[t >= 1.2, 1] -= 0.03
    assert toward_wrong_hand_cm(t, away, t, ref, hand, seen, 1.0, 1.5) == 0.0
    late = ref.copy()
    late[t >= 2.6, 1] += 0.03
    assert toward_wrong_hand_cm(t, late, t, ref, hand, seen, 1.0, 1.5) == 0.0
    # a hand 1 cm from the person's true one is theirs: no wrong hand, no figure
    own = (np.array([1.0]), hand[50:51] + [0.0, 0.01, 0.0])
    assert math.isnan(toward_wrong_hand_cm(t, pulled, t, ref, hand, own, 1.0, 1.5))


def test_deadline_review_counts_a_same_tick_reaction_as_one_tick():
    from drake_fold.commands.faults import deadline_review

    def entry(name, seed, deadline, reaction):
        return {"name": name, "seed": seed, "deadline_ms": deadline,
                "reaction_time_ms": reaction, "passed": True}

    review = deadline_review([entry("spike", 0, 4.0, 7.1e-12), entry("spike", 1, 4.0, 0.0),
                              entry("dropout", 0, 500.0, 100.0),
                              entry("dropout", 1, 500.0, 125.0)], tick_ms=4.0)
    assert review["spike"]["deadline_over_max_reaction"] == 1.0  # 4 ms / one 4 ms tick
    assert review["dropout"]["max_reaction_ms"] == 125.0
    assert review["dropout"]["deadline_over_max_reaction"] == 4.0  # 500 / 125
