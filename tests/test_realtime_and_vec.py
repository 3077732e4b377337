"""The slack collector (garbage collection between loop steps) and the small-vector helpers."""

from __future__ import annotations

import gc
import os

import numpy as np
import pytest

from drake_fold.numerics import vec
from drake_fold.realtime import SlackCollector


def test_norm_and_clip_equal_numpy_bit_for_bit():
    rng = np.random.default_rng(11)
    for n in (2, 3, 6, 7):
        for _ in range(200):
            v = rng.normal(0.0, 10.0 ** rng.uniform(-6, 3), n)
            assert vec.norm(v) == float(np.linalg.norm(v))
            lo, hi = -abs(rng.normal()), abs(rng.normal())
            np.testing.assert_array_equal(vec.clip(v, lo, hi), np.clip(v, lo, hi))
    assert vec.norm([3.0, 4.0]) == 5.0  # a sequence works too
    assert np.isnan(vec.norm(np.array([1.0, np.nan])))
    assert np.isnan(vec.clip(np.array([np.nan]), -1.0, 1.0)[0])


def test_all_finite_equals_numpy_on_every_kind_of_input():
    cases = [np.random.default_rng(2).normal(size=7), np.array([1.0, np.nan]), np.array([np.inf]),
             np.array([1e308, 1e308]), np.array([np.inf, -np.inf]), np.array([]), np.eye(3),
             np.array([[1.0, np.nan]]), np.array(2.0), np.array([1, 2]), (1.0, 2.0),
             (1e308, 1e308), (np.float64(1.0), np.nan), [1.0, float("nan")], [[1.0, np.inf]],
             (), 3.0, float("inf"), 3, np.float64(np.nan)]
    for v in cases:
        assert vec.all_finite(v) == bool(np.isfinite(v).all()), v


def test_slack_collector_turns_automatic_collection_off_and_collects_cycles():
    assert gc.isenabled()
    collector = SlackCollector(middle_every=3, full_every=0)
    with collector:
        assert not gc.isenabled()
        for _ in range(6):
            a, b = [], []
            a.append(b)
            b.append(a)  # a reference cycle: only the collector frees it
            del a, b
            collector.after_step()
        assert collector.steps == 6
        assert collector.collected >= 6  # each cycle (two lists) was found
    assert gc.isenabled()  # restored


def test_slack_collector_monitor_and_arguments():
    from pydrake.systems.framework import EventStatus

    collector = SlackCollector()
    status = collector.monitor(None)
    assert isinstance(status, EventStatus) and collector.steps == 1
    with pytest.raises(ValueError):
        SlackCollector(middle_every=0)
    with pytest.raises(ValueError):
        SlackCollector(full_every=-1)


def test_realtime_thread_pins_and_restores_the_scheduling():
    from drake_fold.realtime import RealtimeThread, default_cpu

    if not hasattr(os, "sched_setaffinity"):
        pytest.skip("no CPU affinity on this platform")
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    with RealtimeThread() as rt:
        s = rt.scheduling
        assert s.cpu == default_cpu() == max(before[1])
        assert os.sched_getaffinity(0) == {s.cpu}
        if s.policy == "SCHED_FIFO":  # granted (root or an rtprio limit)
            assert os.sched_getscheduler(0) == os.SCHED_FIFO and s.priority == 50
        else:  # refused: said why, and the thread kept its policy
            assert "SCHED_FIFO" in s.detail and os.sched_getscheduler(0) == before[0]
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before
    with RealtimeThread(priority=0, cpu=-1) as rt:  # neither: a no-op
        assert rt.scheduling.as_dict() == {"cpu": None, "policy": "SCHED_OTHER", "priority": 0,
                                           "detail": ""}
        assert os.sched_getaffinity(0) == before[1]


def test_realtime_thread_rejects_an_impossible_priority():
    from drake_fold.realtime import RealtimeThread

    with pytest.raises(ValueError, match="0..99"):
        RealtimeThread(priority=120)


def test_eval_or_reads_a_value_a_default_or_reraises_an_upstream_error():
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    from drake_fold.port_read import eval_or

    class Reader(LeafSystem):
        def __init__(self):
            super().__init__()
            self.u = self.DeclareVectorInputPort("u", 2)

    class Broken(LeafSystem):
        def __init__(self):
            super().__init__()

            def calc(context, output):
                raise RuntimeError("upstream failed")
            self.DeclareVectorOutputPort("y", 2, calc)

    reader = Reader()
    ctx = reader.CreateDefaultContext()
    assert eval_or(reader.u, ctx, "absent") == "absent"  # neither connected nor fixed
    reader.u.FixValue(ctx, [1.0, 2.0])
    assert eval_or(reader.u, ctx).tolist() == [1.0, 2.0]
    b = DiagramBuilder()
    r2, broken = b.AddSystem(Reader()), b.AddSystem(Broken())
    b.Connect(broken.get_output_port(), r2.u)
    diagram = b.Build()
    root = diagram.CreateDefaultContext()
    with pytest.raises(RuntimeError, match="upstream failed"):
        eval_or(r2.u, r2.GetMyContextFromRoot(root), "absent")
