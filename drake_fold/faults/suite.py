"""The fault suite: cases from ``scenarios.yaml``, one closed-loop run each, one verdict each.

A case is the shipped ``two_folds`` scenario with the case's ``scenario:`` keys merged over it
(usually one :class:`~drake_fold.config.faults.FaultConfig`), an
:class:`~drake_fold.faults.judge.Expectation`, a name and its seeds (default
:data:`DEFAULT_SEEDS`). :func:`run_case` builds the injectors
(:class:`~drake_fold.faults.inject.FaultWiring`), runs
:func:`drake_fold.simulation.run_simulation` and judges the result with
:func:`drake_fold.faults.judge.verdict`; a case judged on its deviation from the fault-free
run gets that run from :func:`reference_run` (same seed, no fault).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import yaml

from drake_fold import ports
from drake_fold.config.validation import ConfigError, load_typed
from drake_fold.faults.judge import ISO_REDUCED_SPEED, Expectation, verdict
from drake_fold.scenario import Scenario, load_scenario

#: The shipped suite.
SUITE_PATH = Path(__file__).with_name("scenarios.yaml")
_CASE_KEYS = {"name", "description", "expect", "scenario", "seeds"}
#: Seeds every case runs with unless it lists its own.
DEFAULT_SEEDS = (0, 1, 2)


@dataclasses.dataclass(frozen=True)
class FaultCase:
    """One fault scenario: its name, what it injects, what it must show."""

    name: str
    description: str
    expect: Expectation
    scenario: Scenario
    seeds: tuple = DEFAULT_SEEDS


def _case(raw: object, base: Scenario, i: int) -> FaultCase:
    key = f"cases[{i}]"
    if not isinstance(raw, dict):
        raise ConfigError(f"{key}: expected a mapping, got {raw!r}")
    unknown = set(raw) - _CASE_KEYS
    if unknown:
        raise ConfigError(f"{key}.{sorted(unknown)[0]}: unknown key (allowed: "
                          f"{', '.join(sorted(_CASE_KEYS))})")
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{key}.name: expected a non-empty string, got {name!r}")
    expect = raw.get("expect")
    if not isinstance(expect, dict):
        raise ConfigError(f"{key}.expect: expected a mapping, got {expect!r}")
    try:
        exp = Expectation(**expect)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{key}.expect: {e}") from None
    overrides = raw.get("scenario") or {}
    try:
        scenario = load_typed(Scenario, text=yaml.safe_dump(overrides),
                              defaults=dataclasses.replace(base, faults=[]))
    except ConfigError as e:
        raise ConfigError(f"{key}.scenario.{e}") from None
    scenario.name = name
    seeds = raw.get("seeds", list(DEFAULT_SEEDS))
    if (not isinstance(seeds, list) or not seeds
            or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in seeds)):
        raise ConfigError(f"{key}.seeds: expected a list of seeds >= 0, got {seeds!r}")
    return FaultCase(name, str(raw.get("description", "")), exp, scenario, tuple(seeds))


def load_cases(path: str | Path = SUITE_PATH, base: Scenario | None = None) -> list[FaultCase]:
    """The suite's cases (each validated; errors name the case and key).

    Args:
        path: the suite YAML.
        base: the scenario every case starts from (default: shipped ``two_folds``).
    """
    base = base or load_scenario("two_folds")
    raw = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(raw, dict) or set(raw) != {"cases"} or not isinstance(raw["cases"], list):
        raise ConfigError("<top>: expected one key 'cases' holding a list")
    cases = [_case(c, base, i) for i, c in enumerate(raw["cases"])]
    names = [c.name for c in cases]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ConfigError(f"cases: duplicate name {sorted(dup)[0]!r}")
    return cases


def select_cases(cases: list[FaultCase], only: str | None) -> list[FaultCase]:
    """The cases named in the comma-separated ``only`` (all when None)."""
    if not only:
        return cases
    wanted = [n.strip() for n in only.split(",") if n.strip()]
    names = {c.name for c in cases}
    missing = [n for n in wanted if n not in names]
    if missing:
        raise ConfigError(f"--only: unknown scenario {missing[0]!r} (known: "
                          f"{', '.join(sorted(names))})")
    return [c for c in cases if c.name in wanted]


def fault_begin(case: FaultCase, windows: list[tuple[float, float]], logs: dict,
                task_events: list[dict]) -> float:
    """When the case's fault began [s] (NaN: never), by ``case.expect.begin``."""
    how = case.expect.begin
    if how == "window":
        starts = [b for b, _ in windows if math.isfinite(b)]
        return min(starts) if starts else math.nan
    if how == "wait":
        waits = [e["t"] for e in task_events if e["to"] == "WaitForOperator"]
        return float(waits[0]) if waits else math.nan
    # hand_opened: the operator's true hand opens while the task is in Collaborate.
    t = np.asarray(logs["t"])
    closed = np.asarray(logs["hand_closed_true"]).reshape(-1) > 0.5
    collab = np.asarray(logs["phase"]).reshape(-1) == 5
    k = np.nonzero(closed[:-1] & ~closed[1:] & collab[:-1])[0]
    return float(t[k[0] + 1]) if k.size else math.nan


def folds_judged(case: FaultCase) -> int:
    """The folds a case's verdict needs: up to the last fold a fault is triggered in (a run
    ends 1 s after it, as after an abort; fold 1 for a time trigger or an operator change)."""
    return max([f.fold for f in case.scenario.faults if f.trigger == "grasped"], default=1)


#: Trunks computed in this process: (fault-free scenario digest, seed) → Branch (or None: the
#: robot never lifted its corner).
_TRUNKS: dict = {}


def trunk_key(case: FaultCase, seed: int) -> tuple[str, int]:
    """Which trunk a case's runs with this seed branch from: its scenario without the faults,
    the time limit and the name (cases that change nothing else share one)."""
    from drake_fold.provenance import config_digest

    plain = dataclasses.replace(case.scenario, faults=[], duration_limit=0.0, name="")
    return config_digest(plain), int(seed)


def trunk(case: FaultCase, seed: int):
    """The fault-free run of the case's scenario with this seed, stopped at the last 0.5 s
    chunk before the robot first holds its corner lifted (every ``grasped`` trigger lies
    after it): a :class:`~drake_fold.branching.Branch`, or None when it never lifts. Cached
    per process."""
    key = trunk_key(case, seed)
    if key in _TRUNKS:
        return _TRUNKS[key]
    from drake_fold.control.presets import load_preset
    from drake_fold.faults.systems import add_lift_trigger
    from drake_fold.simulation import run_simulation

    scenario = dataclasses.replace(case.scenario, faults=[], seed=int(seed))
    scenario.operator = dataclasses.replace(scenario.operator)
    probe = {}

    def add_probe(builder, station, parts) -> None:
        probe["lift"] = add_lift_trigger(
            builder, "trunk.first_lift", station.GetOutputPort(ports.TRUTH_GRASP_HELD),
            station.GetOutputPort(ports.TRUTH_EE_W), scenario.cell.table_top_height)

    def lifted(diagram, root) -> bool:
        p = probe["lift"]
        return math.isfinite(float(p.get_output_port().Eval(p.GetMyContextFromRoot(root))[0]))

    result = run_simulation(scenario, load_preset(scenario.controller), record=False,
                            progress=False, extend=add_probe, branch_before=lifted)
    _TRUNKS[key] = result.branch
    return result.branch


def branch_for(case: FaultCase, seed: int, faults: list):
    """The trunk a run of ``case`` (or of its reference) with ``faults`` may start from, or
    None (run from t = 0): a case without a fault (it differs from the start), no trunk, or a
    ``time`` trigger's window opening before the branch time."""
    if not case.scenario.faults:
        return None
    start = trunk(case, seed)
    if start is None:
        return None
    for f in faults:
        if f.trigger == "time" and f.start < start.time:
            return None
    return start


def reference_faults(case: FaultCase) -> list:
    """The faults of a case's reference run: none, except that for a case judged on
    ``max_toward_cm`` each ``kinect_spike`` becomes a ``kinect_hand_drop`` of the same frames.

    A spike is judged by what its *content* does to the robot: against a run in which those
    frames carry no hand at all (what a perfect outlier rejector makes of them). Against the
    fault-free run the difference would also hold everything the missing frames change, e.g.
    the fault-free tracker confirming a several-frame jump of the simulated Kinect that the
    spikes broke up.
    """
    if not math.isfinite(case.expect.max_toward_cm):
        return []
    return [dataclasses.replace(f, kind="kinect_hand_drop")
            for f in case.scenario.faults if f.kind == "kinect_spike"]


def reference_run(case: FaultCase, seed: int, branched: bool = False
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], grasp point W [m]) of the case's scenario with this seed and its
    :func:`reference_faults` (none for most cases); ``branched``: from the seed's
    :func:`trunk` where it can."""
    from drake_fold.control.presets import load_preset
    from drake_fold.simulation import run_simulation

    scenario = dataclasses.replace(case.scenario, faults=reference_faults(case), seed=int(seed))
    scenario.operator = dataclasses.replace(scenario.operator)
    if scenario.faults:
        from drake_fold.faults.inject import FaultWiring

        wiring = FaultWiring(scenario)
        hooks = {"interpose": wiring.interpose, "extend": wiring.extend}
    else:
        hooks = {}
    start = branch_for(case, seed, scenario.faults) if branched else None
    result = run_simulation(scenario, load_preset(scenario.controller), record=False,
                            progress=False, stop_after_folds=folds_judged(case), start=start,
                            **hooks)
    return np.asarray(result.logs["t"]), np.asarray(result.logs["ee_W"])


def run_case(case: FaultCase, seed: int | None = None, progress: bool = False,
             reference: tuple[np.ndarray, np.ndarray] | None = None,
             branched: bool = False) -> dict:
    """Run one case in closed loop and judge it; returns its faults.json entry.

    Args:
        case: the case.
        seed: the scenario's seed (default: the case's scenario's).
        progress: print the simulation's progress bar.
        reference: :func:`reference_run` of this seed, for a case with ``max_deviation_cm``
            (computed here when not given).
        branched: start from the seed's :func:`trunk` where it can (:func:`branch_for`;
            the entry's ``branched_at_s`` says from when), not from t = 0.
    """
    from drake_fold.control.presets import load_preset
    from drake_fold.control.safety_core import MAX_EVENTS
    from drake_fold.decision.phases import Phase
    from drake_fold.faults.inject import FaultWiring
    from drake_fold.simulation import LOG_PERIOD, run_simulation

    scenario = dataclasses.replace(case.scenario)
    if seed is not None:
        scenario.seed = int(seed)
    preset = load_preset(scenario.controller)
    if reference is None and case.expect.needs_reference:
        reference = reference_run(case, scenario.seed, branched)
    wiring = FaultWiring(scenario)
    start = branch_for(case, scenario.seed, scenario.faults) if branched else None
    result = run_simulation(scenario, preset, record=False, progress=progress,
                            interpose=wiring.interpose, extend=wiring.extend,
                            stop_after_folds=folds_judged(case), start=start)
    windows = wiring.windows()
    begin = fault_begin(case, windows, result.logs, result.task_events)
    final = Phase(result.final_phase).name
    entry = {"name": case.name, "description": case.description}
    entry.update(verdict(case.expect, begin, result.logs, result.task_events,
                         result.safety_events, final, result.sim_time,
                         ee_speed_limit=min(preset.safety.ee_speed_limit, ISO_REDUCED_SPEED),
                         tension_limit=preset.safety.tension_limit, log_period=LOG_PERIOD,
                         max_events=MAX_EVENTS, reference=reference,
                         seen_hands=wiring.seen_hands(), arm=scenario.arm.spec))
    entry.update({"seed": scenario.seed, "sim_time_s": result.sim_time,
                  "branched_at_s": None if start is None else start.time,
                  "wall_time_s": result.wall_time,
                  "fault_windows_s": [[b, e] for b, e in windows],
                  "task_events": result.task_events, "safety_events": result.safety_events})
    return entry
