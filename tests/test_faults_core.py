"""Fault injection: the pure functions (drake_fold.faults.core) and their LeafSystem shells."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_fold.config.faults import FaultConfig
from drake_fold.drivers.safety import MotionLimits
from drake_fold.faults import core
from drake_fold.faults.systems import (
    BodyFrameDelivery,
    BodyFrameTransform,
    CommandLinkFault,
    FaultTrigger,
    GripperSlip,
    VectorFault,
    trigger_time,
)
from drake_fold.kinect_bodies import NUM_JOINTS, Body, BodyFrame, HandState, TrackingState


def _frame(t: float, x: float = 0.0, body_id: int = 1) -> BodyFrame:
    p = np.zeros((NUM_JOINTS, 3))
    p[:, 0] = x
    return BodyFrame(timestamp=t, bodies=[Body(body_id=body_id, positions=p,
                                                tracking=np.full(NUM_JOINTS, 2),
                                                hand_right=int(HandState.Closed))])


def test_window_and_in_window():
    assert all(math.isnan(v) for v in core.window(math.nan, 1.0, 2.0))
    assert core.window(10.0, 1.0, 2.0) == (11.0, 13.0)
    assert not core.in_window(10.99, 10.0, 1.0, 2.0)
    assert core.in_window(11.0, 10.0, 1.0, 2.0) and core.in_window(12.99, 10.0, 1.0, 2.0)
    assert not core.in_window(13.0, 10.0, 1.0, 2.0)
    assert not core.in_window(11.0, math.nan, 1.0, 2.0)


def test_frame_rng_is_reproducible_per_frame():
    a = core.frame_rng(3, 1.25).random(4)
    assert np.array_equal(a, core.frame_rng(3, 1.25).random(4))
    assert not np.array_equal(a, core.frame_rng(3, 1.2834).random(4))
    assert not np.array_equal(a, core.frame_rng(4, 1.25).random(4))


def test_corrupt_joints_nan_then_inf():
    q = np.arange(7.0)
    assert np.array_equal(core.corrupt_joints(q, 0.99, 1.0, 2.0), q)
    assert np.all(np.isnan(core.corrupt_joints(q, 1.2, 1.0, 2.0)))
    late = core.corrupt_joints(q, 1.7, 1.0, 2.0)
    assert np.all(np.isinf(late)) and late[0] > 0 and late[1] < 0
    assert np.all(np.isinf(core.corrupt_joints(q, 1.2, 1.0, 2.0, inf_only=True)))
    assert np.array_equal(core.corrupt_joints(q, 2.0, 1.0, 2.0), q)


def test_ft_spike_and_drift():
    w = np.ones(6)
    assert np.array_equal(core.ft_spike(w, False, 200.0), w)
    assert core.ft_spike(w, True, 200.0)[2] == pytest.approx(201.0)
    assert core.drift_bias(0.5, 1.0, 3.0, 4.0) == 0.0
    assert core.drift_bias(2.0, 1.0, 3.0, 4.0) == pytest.approx(4.0)
    assert core.drift_bias(10.0, 1.0, 3.0, 4.0) == pytest.approx(8.0)  # kept after the window
    assert core.drift_bias(10.0, math.nan, math.nan, 4.0) == 0.0
    assert core.ft_drift(w, 8.0)[0] == pytest.approx(9.0)


def test_slip_latch_fires_once_and_ends_when_the_gripper_opens():
    latched, fired = core.slip_latch(False, False, 0.5, 1.0, 1.5, True)
    assert (latched, fired) == (False, False)
    latched, fired = core.slip_latch(latched, fired, 1.0, 1.0, 1.5, True)
    assert (latched, fired) == (True, True)
    assert core.slip_latch(latched, fired, 5.0, 1.0, 1.5, True) == (True, True)  # still closed
    latched, fired = core.slip_latch(latched, fired, 6.0, 1.0, 1.5, False)  # opened
    assert (latched, fired) == (False, True)
    assert core.slip_latch(latched, fired, 1.2, 1.0, 1.5, True) == (False, True)  # never again


def test_spike_frame_moves_the_right_hand_by_the_magnitude():
    f = _frame(1.0)
    hits = 0
    for k in range(200):
        f = _frame(1.0 + k / 30.0)
        out = core.spike_frame(f, 0.5, 0.3, seed=1)
        d = out.bodies[0].positions - f.bodies[0].positions
        moved = np.linalg.norm(d, axis=1)
        if np.any(moved > 0):
            hits += 1
            assert np.allclose(moved[list(core.HAND_JOINTS)], 0.5)
            others = [j for j in range(NUM_JOINTS) if j not in core.HAND_JOINTS]
            assert np.all(moved[others] == 0.0)
    assert 40 <= hits <= 80  # rate 0.3 of 200 frames
    walker = _frame(1.0, body_id=core.WALKER_ID)
    assert core.spike_frame(walker, 0.5, 1.0, seed=1).bodies[0] is walker.bodies[0]


def test_hand_drop_removes_the_hand_on_exactly_the_spiked_frames():
    """The spike case's reference: the frames a spike would jump carry no right hand."""
    dropped = 0
    for k in range(200):
        f = _frame(1.0 + k / 30.0)
        spiked = core.spike_frame(f, 0.5, 0.3, seed=1).bodies[0] is not f.bodies[0]
        out = core.drop_hand_frame(f, 0.3, seed=1).bodies[0]
        assert (out is not f.bodies[0]) == spiked
        if spiked:
            dropped += 1
            hand = list(core.HAND_JOINTS)
            assert np.all(np.isnan(out.positions[hand]))
            assert np.all(out.tracking[hand] == int(TrackingState.NotTracked))
            others = [j for j in range(NUM_JOINTS) if j not in core.HAND_JOINTS]
            assert np.array_equal(out.positions[others], f.bodies[0].positions[others])
            assert np.all(out.tracking[others] == 2)
    assert 40 <= dropped <= 80
    walker = _frame(1.0, body_id=core.WALKER_ID)
    assert core.drop_hand_frame(walker, 1.0, seed=1).bodies[0] is walker.bodies[0]


def test_flip_state_and_flip_frame():
    assert core.flip_state(HandState.Open) == HandState.Closed
    assert core.flip_state(HandState.Closed) == HandState.Open
    assert core.flip_state(HandState.Unknown) == HandState.Unknown
    flips = sum(core.flip_frame(_frame(k / 30.0), 0.3, seed=3).bodies[0].hand_right
                == HandState.Open for k in range(300))
    assert 60 <= flips <= 120


def test_walker_walks_then_stands_and_is_the_first_body():
    start, goal = np.zeros(3), np.array([0.0, 2.0, 0.0])
    assert np.allclose(core.walker_feet_W(0.0, 1.0, 1.0, start, goal), start)
    assert np.allclose(core.walker_feet_W(2.0, 1.0, 1.0, start, goal), [0, 1, 0])
    assert np.allclose(core.walker_feet_W(9.0, 1.0, 1.0, start, goal), goal)
    out = core.add_walker(_frame(1.0), np.ones((NUM_JOINTS, 3)))
    assert [b.body_id for b in out.bodies] == [core.WALKER_ID, 1]
    assert [b.body_id for b in core.add_walker(out, np.zeros((NUM_JOINTS, 3))).bodies] == [
        core.WALKER_ID, 1]


def _deliver(kind, frames, active, us, rate=1.0):
    s = core.DeliveryState()
    outs = []
    for f, a, u in zip(frames, active, us, strict=True):
        for _ in range(3):  # several updates per frame, as at 240 Hz for 30 Hz frames
            s = core.delivery_update(s, f, kind, a, u, rate)
            outs.append(None if s.out is None else s.out.timestamp)
    return s, outs


def test_dropout_keeps_the_last_frame_then_delivers_again():
    frames = [_frame(k / 30.0) for k in range(6)]
    s, outs = _deliver("kinect_dropout", frames, [False, False, True, True, False, False],
                       [0.5] * 6)
    assert outs[3:9] == [frames[1].timestamp] * 6  # nothing new in the window
    assert outs[-1] == frames[5].timestamp


def test_reorder_swaps_and_duplicates():
    frames = [_frame(k / 30.0) for k in range(5)]
    # u < rate / 2: frame 1 is held back and delivered after frame 2 (a swap)
    _, outs = _deliver("kinect_reorder", frames, [True] * 5, [0.9, 0.1, 0.9, 0.9, 0.9], rate=0.5)
    delivered = [t for i, t in enumerate(outs) if i == 0 or t != outs[i - 1]]
    assert delivered == [frames[0].timestamp, frames[2].timestamp, frames[1].timestamp,
                         frames[3].timestamp, frames[4].timestamp]
    # rate / 2 <= u < rate: frame 2 then the previous frame 1 again (a duplicate)
    _, outs = _deliver("kinect_reorder", frames, [True] * 5, [0.9, 0.9, 0.3, 0.9, 0.9], rate=0.5)
    delivered = [t for i, t in enumerate(outs) if i == 0 or t != outs[i - 1]]
    assert delivered == [frames[0].timestamp, frames[1].timestamp, frames[2].timestamp,
                         frames[1].timestamp, frames[3].timestamp, frames[4].timestamp]
    # a held frame is flushed when the window closes; nothing is lost
    _, outs = _deliver("kinect_reorder", frames, [True, True, False, False, False],
                       [0.9, 0.1, 0.9, 0.9, 0.9], rate=0.5)
    assert set(frames[k].timestamp for k in range(5)) <= set(outs)
    # the first frame ever cannot be duplicated (there is no previous one)
    s, outs = _deliver("kinect_reorder", frames[:1], [True], [0.3], rate=0.5)
    assert outs[-1] == frames[0].timestamp and s.queue == ()


def test_trigger_time_latches_the_first_holding_time():
    assert math.isnan(trigger_time(math.nan, 1.0, False))
    assert trigger_time(math.nan, 2.0, True) == 2.0
    assert trigger_time(2.0, 5.0, True) == 2.0


# ---- LeafSystem shells ---------------------------------------------------------------------

def _run_vector_fault(fault, inputs, times, size):
    b = DiagramBuilder()
    src = b.AddSystem(ConstantVectorSource(np.asarray(inputs, float)))
    t0 = b.AddSystem(ConstantVectorSource([0.0]))
    sys = b.AddSystem(VectorFault(fault, size, 0.002))
    b.Connect(src.get_output_port(), sys.GetInputPort("value"))
    b.Connect(t0.get_output_port(), sys.GetInputPort("t0"))
    d = b.Build()
    sim = Simulator(d)
    out = []
    for t in times:
        sim.AdvanceTo(t)
        ctx = sys.GetMyContextFromRoot(sim.get_context())
        out.append((np.array(sys.GetOutputPort("value").Eval(ctx)),
                    sys.GetOutputPort("active").Eval(ctx)[0]))
    return out


def test_vector_fault_spike_and_nan():
    spike = FaultConfig(kind="ft_spike", trigger="time", start=0.1, duration=0.05,
                        magnitude=200.0)
    (before, a0), (during, a1), (after, a2) = _run_vector_fault(spike, np.ones(6),
                                                                [0.05, 0.12, 0.2], 6)
    assert before[2] == 1.0 and during[2] == 201.0 and after[2] == 1.0
    assert (a0, a1, a2) == (0.0, 1.0, 0.0)
    nan = FaultConfig(kind="joint_nan", trigger="time", start=0.1, duration=0.1)
    outs = _run_vector_fault(nan, np.ones(7), [0.05, 0.12, 0.18, 0.25], 7)
    assert np.all(np.isfinite(outs[0][0])) and np.all(np.isnan(outs[1][0]))
    assert np.all(np.isinf(outs[2][0])) and np.all(outs[3][0] == 1.0)


def test_command_link_fault_holds_then_limits_steps():
    fault = FaultConfig(kind="robot_link_lost", trigger="time", start=0.1, duration=0.2)
    b = DiagramBuilder()
    src = b.AddSystem(ConstantVectorSource(np.zeros(7)))
    t0 = b.AddSystem(ConstantVectorSource([0.0]))
    limits = MotionLimits.lwr()
    sys = b.AddSystem(CommandLinkFault(fault, 0.002, limits))
    b.Connect(src.get_output_port(), sys.GetInputPort("value"))
    b.Connect(t0.get_output_port(), sys.GetInputPort("t0"))
    d = b.Build()
    sim = Simulator(d)
    root = sim.get_mutable_context()
    ctx = sys.GetMyContextFromRoot(root)
    src_ctx = src.GetMyContextFromRoot(root)
    out = sys.GetOutputPort("value")
    sim.AdvanceTo(0.09)
    assert np.allclose(out.Eval(ctx), 0.0)  # pass-through before the window
    sim.AdvanceTo(0.15)
    src.get_mutable_source_value(src_ctx).SetFromVector(np.full(7, 0.5))  # sent, not delivered
    sim.AdvanceTo(0.2)
    assert np.allclose(out.Eval(ctx), 0.0)  # held in the window
    sim.AdvanceTo(0.31)
    q = out.Eval(ctx)
    assert np.all(q > 0.0) and np.all(q < 0.5)  # limited steps towards the new command
    assert np.all(q <= limits.v_max * 0.012 + 1e-9)
    sim.AdvanceTo(2.0)
    assert np.allclose(out.Eval(ctx), 0.5)


def test_gripper_slip_opens_the_grasp_until_the_gripper_opens():
    fault = FaultConfig(kind="gripper_slip", trigger="time", start=0.1, duration=0.5)
    b = DiagramBuilder()
    closed = b.AddSystem(ConstantVectorSource([1.0]))
    t0 = b.AddSystem(ConstantVectorSource([0.0]))
    slip = b.AddSystem(GripperSlip(fault))
    b.Connect(closed.get_output_port(), slip.GetInputPort("closed"))
    b.Connect(t0.get_output_port(), slip.GetInputPort("t0"))
    sim = Simulator(b.Build())
    root = sim.get_mutable_context()
    ctx = slip.GetMyContextFromRoot(root)
    out = slip.GetOutputPort("closed")
    sim.AdvanceTo(0.05)
    assert out.Eval(ctx)[0] == 1.0
    sim.AdvanceTo(1.0)
    assert out.Eval(ctx)[0] == 0.0  # still closed, but the cloth is no longer held
    closed.get_mutable_source_value(closed.GetMyContextFromRoot(root)).SetFromVector([0.0])
    sim.AdvanceTo(1.1)
    closed.get_mutable_source_value(closed.GetMyContextFromRoot(root)).SetFromVector([1.0])
    sim.AdvanceTo(1.2)
    assert out.Eval(ctx)[0] == 1.0  # a new grasp holds again


def test_fault_trigger_and_frame_systems():
    b = DiagramBuilder()
    held = b.AddSystem(ConstantVectorSource([0.0, -1.0]))
    point = b.AddSystem(ConstantVectorSource([0.6, 0.0, 0.3]))
    trig = b.AddSystem(FaultTrigger(2, 0.2))
    b.Connect(held.get_output_port(), trig.GetInputPort("grasp_held"))
    b.Connect(point.get_output_port(), trig.GetInputPort("grasp_point_W"))
    sim = Simulator(b.Build())
    sim.AdvanceTo(0.055)
    assert trig.get_output_port().Eval(trig.GetMyContextFromRoot(sim.get_context()))[0] == (
        pytest.approx(0.0))
    for cls, kind in ((BodyFrameDelivery, "ft_spike"), (BodyFrameTransform, "kinect_dropout"),
                      (VectorFault, "kinect_spike"), (GripperSlip, "ft_stale"),
                      (CommandLinkFault, "joint_nan")):
        with pytest.raises(ValueError):
            cls(FaultConfig(kind=kind), *((7,) if cls is VectorFault else
                                          (0.002,) if cls is CommandLinkFault else ()))


def test_body_frame_transform_flips_only_in_the_window():
    fault = FaultConfig(kind="hand_flip_storm", trigger="time", start=1.0, duration=1.0, rate=1.0)
    sys = BodyFrameTransform(fault)
    ctx = sys.CreateDefaultContext()
    sys.GetInputPort("t0").FixValue(ctx, [0.0])
    port = sys.GetInputPort("body_frames")
    for ts, expected in ((0.5, HandState.Closed), (1.5, HandState.Open), (2.5, HandState.Closed)):
        port.FixValue(ctx, AbstractValue.Make(_frame(ts)))
        ctx.SetTime(ts)
        assert sys.GetOutputPort("body_frames").Eval(ctx).bodies[0].hand_right == expected


def test_ft_level_sets_one_axis_and_spike_takes_an_axis():
    w = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    assert core.ft_level(w, True, 61.75, 2).tolist() == [1.0, 2.0, 61.75, 0.1, 0.2, 0.3]
    assert core.ft_level(w, False, 61.75, 2).tolist() == w.tolist()
    assert core.ft_spike(w, True, 5.0, 3)[3] == pytest.approx(5.1)


def test_nth_lift_counts_lifts_separated_by_a_release():
    state = (math.nan, 0.0, math.nan, math.nan)
    holding = [(t, 1.0 <= t < 3.0 or 3.1 <= t < 4.0 or 6.0 <= t < 8.0)
               for t in np.arange(0.0, 9.0, 0.01)]
    first = second = None
    s1, s2 = state, state
    for t, h in holding:
        s1 = core.nth_lift_update(*s1, float(t), h, 1)
        s2 = core.nth_lift_update(*s2, float(t), h, 2)
    first, second = s1[0], s2[0]
    assert first == pytest.approx(1.0)
    # the 0.1 s drop at 3.0 s is within one fold (< 0.5 s): the second lift is at 6.0 s
    assert second == pytest.approx(6.0)
    # A trigger started at 0.8 s (a branch run's), 0.2 s before the first lift, counts it.
    s1 = state
    for t, h in holding[80:]:
        s1 = core.nth_lift_update(*s1, float(t), h, 1)
    assert s1[0] == pytest.approx(1.0)


def test_arm_status_reads_stale_after_the_expiry_inside_the_link_loss():
    from drake_fold.faults.systems import ArmStatusStale

    fault = FaultConfig(kind="robot_link_lost", trigger="time", start=1.0, duration=1.0)
    system = ArmStatusStale(fault, expiry=0.1)
    ctx = system.CreateDefaultContext()
    system.GetInputPort("t0").FixValue(ctx, [0.0])
    out = []
    for t in (0.5, 1.05, 1.11, 1.9, 2.0, 2.5):
        ctx.SetTime(t)
        out.append(system.GetOutputPort("value").Eval(ctx)[0])
    assert out == [0.0, 0.0, 1.0, 1.0, 0.0, 0.0]
