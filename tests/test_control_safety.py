"""SafetySupervisor: each cause reacts within one period, smoothly; timeouts abort."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from drake_fold import kinematics as kin
from drake_fold.control import safety_core as sc
from drake_fold.control.diff_ik_core import grasp_kinematics
from drake_fold.control.presets import load_preset
from drake_fold.control.safety_core import (
    STATUS_ABORT,
    STATUS_HOLD,
    STATUS_OK,
    SafetyCore,
    SafetyInputs,
)

H = 0.002
Q0 = np.deg2rad([0.0, -30.0, 0.0, 70.0, 0.0, -80.0, 0.0])  # grasp point (0.58, 0, 0.32)


@pytest.fixture()
def core():
    return SafetyCore(load_preset("default").safety, H)


def nominal(t, q=Q0, **over):
    base = dict(q_command=q.copy(), q_measured=q.copy(), v_estimated=np.zeros(7),
                wrench_measured=np.zeros(6), force_W=np.zeros(3), kinect_timestamp=t,
                ft_timestamp=t, tracking_lost=0.0, task_phase=5.0)
    base.update(over)
    return SafetyInputs(**base)


def moving_state(core, n=50, speed=0.2):
    """Run n ticks passing a command that moves joint 0 at `speed` rad/s."""
    st = core.start(Q0)
    t = 0.0
    for i in range(n):
        t = 1.0 + i * H
        q = Q0 + np.r_[speed * (i + 1) * H, np.zeros(6)]
        st = core.step(st, t, nominal(t, q=q))
        assert st.status == STATUS_OK
    return st, t, q


CASES = {
    "nan": lambda t, q: dict(force_W=np.array([np.nan, 0, 0])),
    "joint_position": lambda t, q: dict(q_command=np.r_[q[:1], kin.Q_MAX[1], q[2:]]),
    "joint_velocity": lambda t, q: dict(v_estimated=np.r_[0.0, 3.0, np.zeros(5)]),
    "joint_step": lambda t, q: dict(q_command=q + np.r_[0.05, np.zeros(6)]),
    "tension": lambda t, q: dict(force_W=np.array([41.0, 0, 0])),
    "ft_overload": lambda t, q: dict(wrench_measured=np.r_[0, 0, 66.0, 0, 0, 0]),
    "kinect_stale": lambda t, q: dict(kinect_timestamp=t - 0.25),
    "ft_stale": lambda t, q: dict(ft_timestamp=t - 0.03),
    "operator_lost": lambda t, q: dict(tracking_lost=1.0),
    "ee_speed": lambda t, q: dict(v_estimated=np.r_[1.5, np.zeros(6)]),
}


@pytest.mark.parametrize("cause", sorted(CASES))
def test_each_cause_holds_within_one_period_and_never_jumps(core, cause):
    st, t, q = moving_state(core)
    t += H
    over = CASES[cause](t, q + np.r_[0.2 * H, np.zeros(6)])
    inputs = dataclasses.replace(nominal(t, q=q + np.r_[0.2 * H, np.zeros(6)]), **over)
    new = core.step(st, t, inputs)
    assert cause in new.active
    assert new.status in (STATUS_HOLD, STATUS_ABORT)
    assert new.events[-1][1] in (cause, "abort") or any(e[1] == cause for e in new.events)
    # smooth: the output moves less than one full-speed step and decelerates
    assert np.all(np.abs(new.q_out - st.q_out) <= kin.V_MAX * H)
    assert abs(new.v_out[0]) < abs(st.v_out[0])
    assert np.all(np.isfinite(new.q_out))


def test_ft_overload_aborts_at_once(core):
    st, t, q = moving_state(core)
    new = core.step(st, t + H, nominal(t + H, q=q, wrench_measured=np.r_[0, 0, 0, 0, 6.0, 0]))
    assert new.status == STATUS_ABORT


def test_hold_brakes_to_rest_then_aborts_after_the_timeout(core):
    st, t, q = moving_state(core)
    for i in range(1, int(3.5 / H)):
        tt = t + i * H
        st = core.step(st, tt, nominal(tt, q=q, tracking_lost=1.0))
    assert st.status == STATUS_ABORT
    assert np.allclose(st.v_out, 0.0)
    assert any(e[1] == "abort" for e in st.events)


def test_hold_clears_and_rejoins_the_command_smoothly(core):
    st, t, q = moving_state(core)
    for i in range(1, 20):
        st = core.step(st, t + i * H, nominal(t + i * H, q=q, tracking_lost=1.0))
    q_target = q + np.r_[0.1, np.zeros(6)]  # the IK kept moving meanwhile
    prev = st.q_out
    for i in range(20, 1500):
        tt = t + i * H
        st = core.step(st, tt, nominal(tt, q=q_target))
        assert np.all(np.abs(st.q_out - prev) <= kin.V_MAX * H + 1e-12)
        prev = st.q_out
        if st.status == STATUS_OK:
            break
    assert st.status == STATUS_OK
    assert any(e[1] == "resume" for e in st.events)


def test_nan_command_holds_at_the_last_safe_output(core):
    st, t, q = moving_state(core, speed=0.0)
    new = core.step(st, t + H, nominal(t + H, q=q, q_command=np.full(7, np.nan)))
    assert new.status == STATUS_HOLD
    np.testing.assert_allclose(new.q_out, st.q_out)


def test_vision_checks_only_in_vision_phases(core):
    st, t, q = moving_state(core, speed=0.0)
    new = core.step(st, t + H, nominal(t + H, q=q, task_phase=1.0, tracking_lost=1.0,
                                       kinect_timestamp=0.0))
    assert new.status == STATUS_OK


def test_system_outputs_and_initialises_from_measurement():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_fold.control.safety import SafetySupervisor

    builder = DiagramBuilder()
    sup = builder.AddSystem(SafetySupervisor(load_preset("default")))
    for name, value in (("q_command", Q0), ("q_measured", Q0)):
        src = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(src.get_output_port(), sup.GetInputPort(name))
    force = builder.AddSystem(ConstantVectorSource(np.array([0.0, 0.0, 45.0])))
    builder.Connect(force.get_output_port(), sup.GetInputPort("force_W"))
    sim = Simulator(builder.Build())
    sim.Initialize()
    ctx = sup.GetMyContextFromRoot(sim.get_context())
    np.testing.assert_allclose(sup.GetOutputPort("lwr.position").Eval(ctx), Q0)
    sim.AdvanceTo(0.01)
    assert sup.GetOutputPort("safety_status").Eval(ctx)[0] == STATUS_HOLD
    events = sup.GetOutputPort("events").Eval(ctx)
    assert events[0][1] == "tension" and events[0][0] == pytest.approx(0.0)
    np.testing.assert_allclose(sup.GetOutputPort("lwr.position").Eval(ctx), Q0)


def test_a_fresh_arm_status_after_a_stale_one_restarts_the_output_where_the_arm_is(core):
    """Link lost: the readings freeze while the arm holds the last command it got, ahead of
    them; the supervisor re-joins the frozen reading (tracking_error). When the status is fresh
    again the output must start from the fresh reading, not send the 2.3° it drifted from the
    arm."""
    st, t, q = moving_state(core)
    frozen = q - np.r_[0.0, 0.0, 0.0, 0.04, np.zeros(3)]  # the arm lagged its command
    arm = q.copy()  # ... and then held that last command during the loss
    for i in range(1, 500):  # 1 s stale
        tt = t + i * H
        st = core.step(st, tt, nominal(tt, q=q, q_measured=frozen, arm_status_stale=1.0))
    assert "arm_stale" in st.active and st.status == STATUS_HOLD
    assert any(e[1] == "tracking_error" for e in st.events)
    assert np.max(np.abs(st.q_out - frozen)) < 0.005  # re-joined the frozen readings
    assert np.max(np.abs(st.q_out - arm)) > 0.03  # ... 2.3° from where the arm holds itself
    tt = t + 500 * H
    st = core.step(st, tt, nominal(tt, q=q, q_measured=arm, arm_status_stale=0.0))
    assert "arm_stale" not in st.active
    assert np.max(np.abs(st.q_out - arm)) <= kin.V_MAX.max() * H * 0.01  # no step to send


def test_a_stopped_task_latches_an_abort_and_the_output_brakes_to_rest():
    """Abort (Phase 9) stops every joint, even while the command still drifts along the arm's
    redundancy (a diff-IK holding the grasp pose)."""
    from drake_fold.control.presets import load_preset
    from drake_fold.control.safety_core import STATUS_ABORT, SafetyCore, SafetyInputs

    preset = load_preset("default")
    core = SafetyCore(preset.safety, preset.period)
    q0 = np.deg2rad([0.0, -35.0, 0.0, 85.0, 0.0, -60.0, 0.0])
    state = core.start(q0)
    h = preset.period
    for k in range(200):
        t = 1.0 + k * h
        drift = q0 + np.array([0.0, 0.0, 0.02 * k * h, 0.0, 0.0, 0.0, 0.0])  # 0.02 rad/s, j3
        phase = 5.0 if k < 50 else 9.0
        state = core.step(state, t, SafetyInputs(q_command=drift, q_measured=state.q_out,
                                                 task_phase=phase))
        if k == 49:
            assert state.status == 0
    assert state.status == STATUS_ABORT
    assert any(c == "abort" and d == "the task stopped" for _, c, d in state.events)
    assert np.all(np.abs(state.v_out) < 1e-9)  # braked to rest and stays
    held = state.q_out.copy()
    state = core.step(state, 1.0 + 200 * h, SafetyInputs(q_command=held + 0.01,
                                                         q_measured=held, task_phase=9.0))
    np.testing.assert_allclose(state.q_out, held)


def _trailing_arm(core, speed, lag, n=200):
    """Joint 7 (the wrist's roll, which hardly moves the grasp point) commanded at ``speed``
    [rad/s]; the measurement is the command ``lag`` [s] old (a moving arm behind a delay line).
    Returns the causes ever raised."""
    st = core.start(Q0)
    raised = set()
    steps = int(round(lag / H))
    for i in range(n):
        t = 1.0 + i * H
        q = Q0 + np.r_[np.zeros(6), speed * (i + 1) * H]
        q_meas = Q0 + np.r_[np.zeros(6), speed * max(0, i + 1 - steps) * H]
        st = core.step(st, t, nominal(t, q=q, q_measured=q_meas))
        raised |= {e[1] for e in st.events}
    return raised


def test_tracking_check_allows_the_declared_arm_lag_and_no_more():
    preset = load_preset("default").safety
    limit = np.deg2rad(preset.tracking_error_deg)
    speed, lag = 0.8, 0.04  # the arm trails by 0.032 rad, above the 0.026 rad limit
    assert speed * lag > limit
    # without a declared lag the trailing arm is "not following"
    assert "tracking_error" in _trailing_arm(SafetyCore(preset, H), speed, lag)
    # declared: speed * lag is allowed (the check's margin is |v| * arm_lag on top of the limit)
    assert "tracking_error" not in _trailing_arm(SafetyCore(preset, H, arm_lag=lag), speed, lag)
    # a frozen arm (link lost) is still caught with the lag declared: its error keeps growing
    core = SafetyCore(preset, H, arm_lag=lag)
    assert "tracking_error" in _trailing_arm(core, speed, lag=10.0)


def _stopping_arm(core, speed, lag, moving=100, n=200, frozen_at=None):
    """Joint 7 commanded at ``speed`` [rad/s] for ``moving`` ticks, then held still; the
    measurement is the command ``lag`` [s] old, or from tick ``frozen_at`` on stays where it
    was (the link lost). Returns the causes ever raised."""
    st = core.start(Q0)
    raised = set()
    steps = int(round(lag / H))

    def commanded(i):
        return Q0 + np.r_[np.zeros(6), speed * min(i + 1, moving) * H]

    for i in range(n):
        t = 1.0 + i * H
        k = i if frozen_at is None else min(i, frozen_at)
        q_meas = commanded(k - steps) if k >= steps else Q0
        st = core.step(st, t, nominal(t, q=commanded(i), q_measured=q_meas))
        raised |= {e[1] for e in st.events}
    return raised


def test_tracking_check_allows_an_arm_still_catching_up_with_a_command_that_stopped():
    preset = load_preset("default").safety
    limit = np.deg2rad(preset.tracking_error_deg)
    speed, lag = 1.0, 0.1  # when the command stops, the delayed arm is 0.1 rad behind it
    assert speed * lag > 3 * limit
    core = SafetyCore(preset, H, arm_lag=lag)
    # the arm is on the commanded path of the last 0.1 s: following, not a fault
    assert "tracking_error" not in _stopping_arm(core, speed, lag)
    # an arm that froze while the command moved is off that path once the command has gone
    # more than the limit past it, moving or stopped
    assert "tracking_error" in _stopping_arm(core, speed, lag, frozen_at=60)
    assert "tracking_error" in _stopping_arm(core, speed, lag, frozen_at=99)


@pytest.mark.parametrize("bad", [-0.01, float("nan"), float("inf")])
def test_arm_lag_must_be_finite_and_non_negative(bad):
    with pytest.raises(ValueError, match="arm_lag"):
        SafetyCore(load_preset("default").safety, H, arm_lag=bad)


def test_safety_state_fast_constructor_sets_every_field():
    names = [f.name for f in dataclasses.fields(sc.SafetyState)]
    values = dict(started=True, q_out=np.ones(7), v_out=np.zeros(7), status=sc.STATUS_OK,
                  active=frozenset({"tension"}), hold_since=1.0, clear_since=math.nan,
                  events=((0.0, "tension", ""),), recent=(np.zeros(7),))
    assert list(values) == names
    fast = sc.new_state(**values)
    assert vars(fast).keys() == vars(sc.SafetyState(**values)).keys()
    assert all(getattr(fast, k) is v for k, v in values.items())


def test_grasp_position_and_outside_equal_the_kinematics():
    core = sc.SafetyCore(load_preset("default").safety, 0.004)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(-2.0, 2.0, 7)
        p, out = core._grasp_position(q)
        _, want, _ = grasp_kinematics(q)
        assert p.tobytes() == want.tobytes()
        assert out == max(0.0, float(np.maximum(core.box_lo - want, want - core.box_hi).max()))
