"""The simulation benchmark's per-module shares, on a Diagram whose costs are known."""

from __future__ import annotations

import cProfile
import pstats
import time

import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem

from drake_fold.analysis.benchmark_sim import shares_from_profile


class _Busy(LeafSystem):
    """A periodic update that spins for ``cost`` seconds of wall time."""

    def __init__(self, cost: float):
        super().__init__()
        self._cost = cost
        self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(0.01, 0.0, self._update)

    def _update(self, context, state) -> EventStatus:
        end = time.perf_counter() + self._cost
        while time.perf_counter() < end:
            pass
        return EventStatus.Succeeded()


def test_a_system_that_takes_the_time_gets_the_share():
    builder = DiagramBuilder()
    builder.AddSystem(_Busy(2e-3))  # 100 updates x 2 ms = 0.2 s: all but Drake's own dispatch
    sim = Simulator(builder.Build())
    profile = cProfile.Profile()
    profile.enable()
    sim.AdvanceTo(1.0)
    profile.disable()
    shares = shares_from_profile(pstats.Stats(profile))
    assert sum(shares.values()) == pytest.approx(1.0)
    assert shares["test_bench_simulation.py"] > 0.8
    assert set(shares) <= {"test_bench_simulation.py", "drake"}


def test_a_profile_without_a_simulation_is_refused():
    profile = cProfile.Profile()
    profile.enable()
    sum(range(10))
    profile.disable()
    with pytest.raises(ValueError, match="AdvanceTo"):
        shares_from_profile(pstats.Stats(profile))


def test_the_progress_line_says_the_achieved_rate():
    from drake_fold.decision.phases import Phase
    from drake_fold.simulation import _progress_line

    line = _progress_line(10.0, 40.0, int(Phase.Collaborate), 0, 12.5, rate=0.8)
    assert "t= 10.0s" in line and "fold 1" in line and "Collaborate" in line
    assert "0.80x real time" in line
    assert "real time" not in _progress_line(10.0, 40.0, int(Phase.Collaborate), 0, 12.5)
