"""Branching a run: continue many variants of one simulation from a shared prefix.

The fault suite runs 20 cases × 3 seeds whose first ~15 s (the person comes, the robot
approaches and grasps) are the same fault-free simulation; only what follows the fault's
trigger differs. A *trunk* run (:func:`drake_fold.simulation.run_simulation` with
``branch_before``) stops at the last 0.5 s chunk before a condition (the robot's first lift)
and keeps a :class:`Branch`: a clone of its root Context, its logs and its fold labels. A
*branch* run (``run_simulation(..., start=branch)``) builds its own Diagram (the same
station and controller, plus e.g. fault injectors), copies into every leaf system that has a
counterpart of the same path in the trunk (same name, same state layout) that system's state
and parameters, starts at the branch time without initialization events, and prepends the
trunk's logs to its own.

What is not carried over (and so starts fresh at the branch time):

* systems the trunk does not have (the injectors: their triggers see the lift themselves);
* ``SceneGraph``: its geometry state names the trunk's own geometry ids; it is rebuilt from
  the plant's poses, which it reads as inputs;
* Python state a system keeps outside its Context by design: the QP solvers' workspaces (a
  branch's first solve starts cold), memo caches.

A branch is therefore a simulation of the same cell from the same state, not a bit-exact copy
of the run that would have started at t = 0 (the QP's warm start differs at the first solve).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.systems.framework import Context, Diagram, System


@dataclasses.dataclass
class Branch:
    """A trunk run's state at ``time`` [s], for branch runs to start from.

    Attributes:
        time: simulated time of the snapshot [s].
        diagram: the trunk's Diagram (its leaf systems name the snapshot's parts).
        context: a clone of the trunk's root Context at ``time``.
        logs: the trunk's logs up to ``time``: name → (sample times (N,), data (N, n)).
        fold_labels: the run's fold labels so far.
    """

    time: float
    diagram: Diagram
    context: Context
    logs: dict[str, tuple[np.ndarray, np.ndarray]]
    fold_labels: dict


def _auto_named(system: System) -> bool:
    """Drake named the system by its address (``drake/…@0x…``): a different name in every
    Diagram."""
    return "@" in system.get_name()


def leaf_systems(system: System, path: str | None = None) -> dict[str, System]:
    """Every leaf system under ``system`` by its path of names (``::cell::station::plant``).
    A child Drake named by its address is named by its type and its place among its parent's
    children of that type so named (``#DiscreteDerivative:0``), which named systems added
    beside it (injectors) do not change."""
    path = path or f"::{system.get_name()}"
    if not isinstance(system, Diagram):
        return {path: system}
    out: dict[str, System] = {}
    seen: dict[str, int] = {}
    for sub in system.GetSystems():
        name = sub.get_name()
        if _auto_named(sub):
            kind = type(sub).__name__
            name = f"#{kind}:{seen.get(kind, 0)}"
            seen[kind] = seen.get(kind, 0) + 1
        out.update(leaf_systems(sub, f"{path}::{name}"))
    return out


def take(diagram: Diagram, root: Context, loggers: dict, fold_labels: dict) -> Branch:
    """A :class:`Branch` of the run at its current time (``loggers``: name → VectorLogSink)."""
    logs = {}
    for name, logger in loggers.items():
        log = logger.FindLog(root)
        logs[name] = (log.sample_times().copy(), log.data().T.copy())
    return Branch(time=float(root.get_time()), diagram=diagram, context=root.Clone(),
                  logs=logs, fold_labels={k: dict(v) for k, v in fold_labels.items()})


def start_from(branch: Branch, diagram: Diagram, root: Context) -> list[str]:
    """Set ``root`` (a context of ``diagram``) to the branch time and copy the state and
    parameters of every leaf the trunk also has; returns the paths that start fresh.

    Raises:
        ValueError: the two diagrams have different names (not the same cell).
    """
    if diagram.get_name() != branch.diagram.get_name():
        raise ValueError(f"branch of {branch.diagram.get_name()!r} cannot start "
                         f"{diagram.get_name()!r}")
    root.SetTime(branch.time)
    trunk = leaf_systems(branch.diagram)
    fresh = []
    for path, system in leaf_systems(diagram).items():
        source = trunk.get(path)
        if source is None or isinstance(system, SceneGraph) or type(source) is not type(system):
            fresh.append(path)
            continue
        system.GetMyMutableContextFromRoot(root).SetStateAndParametersFrom(
            source.GetMyContextFromRoot(branch.context))
    return fresh


def join_logs(branch: Branch, name: str, times: np.ndarray, data: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The trunk's samples of log ``name`` before the branch time, then the branch run's
    (``times`` (N,), ``data`` (N, n)); a sample at the branch time is kept once."""
    if name not in branch.logs:
        return times, data
    t0, d0 = branch.logs[name]
    keep = t0 < (times[0] - 1e-9 if len(times) else branch.time + 1e-9)
    return np.concatenate([t0[keep], times]), np.concatenate([d0[keep], data])
