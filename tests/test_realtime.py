"""drake_fold.realtime (garbage-collection slack, SCHED_FIFO thread) and port_read.eval_or."""

from __future__ import annotations

import gc
import os

import pytest

from drake_fold.realtime import SlackCollector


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
