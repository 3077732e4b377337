"""Branch runs (drake_fold.branching): a run continued from another diagram's snapshot."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from drake_fold import branching

PERIOD = 0.1


class Counter(LeafSystem):
    """x ← x + step every PERIOD; output x."""

    def __init__(self, step: float = 1.0) -> None:
        super().__init__()
        self._step = step
        self._x = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(PERIOD, 0.0, self._update)
        self.DeclareStateOutputPort("x", self._x)

    def _update(self, context, state) -> EventStatus:
        x = context.get_discrete_state(self._x).get_value()
        state.get_mutable_vector(self._x).SetFromVector(x + self._step)
        return EventStatus.Succeeded()


def _cell(extra: bool = False):
    b = DiagramBuilder()
    counter = b.AddNamedSystem("counter", Counter())
    log = LogVectorOutput(counter.get_output_port(), b, PERIOD)
    log.set_name("logger.x")
    if extra:
        b.AddNamedSystem("injector", Counter(step=10.0))
    d = b.Build()
    d.set_name("cell")
    return d, log


def test_a_branch_continues_the_trunk_and_joins_its_log_without_a_gap():
    # The second method: one run from t = 0 to 2 s.
    whole, whole_log = _cell()
    sim = Simulator(whole)
    sim.AdvanceTo(2.0)
    expected = whole_log.FindLog(sim.get_context())

    trunk, trunk_log = _cell()
    sim = Simulator(trunk)
    sim.AdvanceTo(1.0)
    snap = branching.take(trunk, sim.get_context(), {"x": trunk_log}, {0: {"a": "b"}})
    sim.AdvanceTo(1.5)  # the trunk goes on: the snapshot is a copy

    branch, branch_log = _cell(extra=True)
    sim = Simulator(branch)
    fresh = branching.start_from(snap, branch, sim.get_mutable_context())
    assert fresh == ["::cell::injector"]
    sim.Initialize(InitializeParams(suppress_initialization_events=True))
    sim.AdvanceTo(2.0)
    log = branch_log.FindLog(sim.get_context())
    t, x = branching.join_logs(snap, "x", log.sample_times(), log.data().T)
    np.testing.assert_allclose(t, expected.sample_times())
    np.testing.assert_allclose(x, expected.data().T)
    assert np.allclose(np.diff(t), PERIOD)
    assert snap.fold_labels == {0: {"a": "b"}}


def test_a_branch_of_another_cell_is_refused():
    trunk, log = _cell()
    sim = Simulator(trunk)
    sim.AdvanceTo(0.5)
    snap = branching.take(trunk, sim.get_context(), {"x": log}, {})
    other, _ = _cell()
    other.set_name("other")
    with pytest.raises(ValueError, match="cannot start"):
        branching.start_from(snap, other, other.CreateDefaultContext())


@pytest.mark.slow
def test_a_fault_case_branched_from_its_trunk_is_judged_as_from_the_start():
    """joint_nan_inf, seed 0, from the seed's trunk: the same verdict as the suite's run from
    t = 0 (hold within one tick, the fold completed), a complete log from t = 0."""
    from drake_fold.faults.suite import load_cases, run_case, trunk

    case = {c.name: c for c in load_cases()}["joint_nan_inf"]
    start = trunk(case, 0)
    assert start is not None and start.time > 5.0
    entry = run_case(case, 0, branched=True)
    assert entry["branched_at_s"] == start.time
    assert entry["fault_windows_s"][0][0] > start.time
    assert entry["passed"], entry["reasons"]
    assert entry["log_complete"] and entry["reaction"] == "hold"
    assert entry["reaction_time_ms"] <= 4.0


def test_an_unnamed_system_is_found_by_its_type_and_place_whatever_is_added_before_it():
    def cell(injector_first: bool):
        b = DiagramBuilder()
        if injector_first:
            b.AddNamedSystem("injector", Counter(step=10.0))
        counter = b.AddSystem(Counter(step=2.0))  # Drake names it by its address
        d = b.Build()
        d.set_name("cell")
        return d, counter

    trunk, counter = cell(False)
    sim = Simulator(trunk)
    sim.AdvanceTo(1.0)
    snap = branching.take(trunk, sim.get_context(), {}, {})
    branch, twin = cell(True)
    root = branch.CreateDefaultContext()
    assert branching.start_from(snap, branch, root) == ["::cell::injector"]
    x = twin.GetMyContextFromRoot(root).get_discrete_state(0).get_value()
    assert x[0] == pytest.approx(2.0 * 10)  # ten updates of +2 (t = 0, 0.1, …, 0.9)
