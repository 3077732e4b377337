"""The simulated cell's speed (`drake-fold bench`, section ``simulation``).

Two runs of the same stretch of a shipped scenario (the controller Diagram and the sim
station, no Meshcat, seed 0):

* timed: ``real_time_factor`` = simulated time / wall time of ``Simulator.AdvanceTo`` (the
  build and the report excluded);
* profiled (cProfile): the share of ``AdvanceTo``'s time spent in each module's system
  callbacks (``sim.fabric``, ``control.mpc``, …) and in Drake itself (``drake``: the plant
  step, event dispatch and port evaluation done in C++). The profiler slows Python code more
  than C++, so the shares say where the time goes, not how long each part takes unprofiled.
"""

from __future__ import annotations

import cProfile
import dataclasses
import pstats
import time

#: The stretch benchmarked by default [s]: from t = 0 through fold 1's grasp into its
#: collaboration (two_folds: the lift is at ≈ 17 s).
DEFAULT_STRETCH = 24.0


def _run(scenario_name: str, duration: float, profile: cProfile.Profile | None):
    from drake_fold.scenario import load_scenario
    from drake_fold.simulation import run_simulation

    scenario = dataclasses.replace(load_scenario(scenario_name), duration_limit=duration, seed=0)
    if profile is not None:
        profile.enable()
    try:
        return run_simulation(scenario, record=False, progress=False)
    finally:
        if profile is not None:
            profile.disable()


def _system_of(filename: str) -> str:
    """``.../drake_fold/sim/cloth/fabric.py`` → ``sim.fabric``; anything else → its file name."""
    marker = "drake_fold/"
    if marker in filename:
        return filename.split(marker, 1)[1].removesuffix(".py").replace("/", ".")
    return filename.rsplit("/", 1)[-1]


def shares_from_profile(stats: pstats.Stats) -> dict[str, float]:
    """Share of ``AdvanceTo``'s time by module of the callbacks it called [-], largest first.

    ``drake`` is ``AdvanceTo``'s own time (C++: plant, events, ports); the shares sum to 1.
    """
    raw = stats.stats  # {(file, line, name): (cc, nc, tottime, cumtime, callers)}
    advance = [k for k in raw if k[2].endswith("AdvanceTo>")]
    if not advance:
        raise ValueError("the profile holds no Simulator.AdvanceTo call")
    total = sum(raw[k][3] for k in advance)
    if total <= 0.0:
        raise ValueError("the profile's AdvanceTo took no time")
    by_system: dict[str, float] = {"drake": sum(raw[k][2] for k in advance)}
    for key, (_, _, _, _, callers) in raw.items():
        for a in advance:
            if a in callers:
                name = _system_of(key[0])
                by_system[name] = by_system.get(name, 0.0) + callers[a][3]
    norm = sum(by_system.values())
    return dict(sorted(((k, v / norm) for k, v in by_system.items()), key=lambda kv: -kv[1]))


def bench_simulation(scenario_name: str = "two_folds", duration: float = DEFAULT_STRETCH
                     ) -> dict:
    """Real-time factor and per-module shares of a stretch of ``scenario_name``.

    Args:
        scenario_name: a shipped scenario or a YAML path.
        duration: simulated stretch from t = 0 [s].

    Returns:
        ``{"scenario", "stretch_s", "wall_s", "real_time_factor", "profiled_wall_s",
        "shares"}`` (shares: module → fraction of AdvanceTo's profiled time).
    """
    result = _run(scenario_name, duration, None)
    profile = cProfile.Profile()
    t0 = time.perf_counter()
    _run(scenario_name, duration, profile)
    profiled = time.perf_counter() - t0
    shares = shares_from_profile(pstats.Stats(profile))
    return {"scenario": scenario_name, "stretch_s": float(result.sim_time),
            "wall_s": float(result.wall_time),
            "real_time_factor": float(result.sim_time / result.wall_time),
            "profiled_wall_s": profiled, "shares": shares}
