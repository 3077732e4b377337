"""Real-time factor of the closed loop, side by side across checkouts of drake_fold.

Runs the same stretch of a shipped scenario (seed 0, no Meshcat, no recording: the timing of
``drake-fold bench --sections simulation``) once per checkout per round, the checkouts
interleaved so that a change in the host's load falls on all of them alike, each in a fresh
process with that checkout first on ``PYTHONPATH``. Prints every run and, per checkout, the
median real-time factor and its ratio to the first checkout's, by the wall clock and by the
process's CPU time (on a shared or virtual host the wall clock also counts time given to
others; the CPU figure does not).

Usage (the commit before a change against the working tree)::

    git worktree add /tmp/before <commit>
    python benchmarks/bench_closed_loop_ab.py /tmp/before . --rounds 3

Only ``load_scenario`` and ``run_simulation(..., record=False, progress=False)`` are used, so
older checkouts run too. The first run of a checkout compiles its numba kernels (outside the
timed ``Simulator.AdvanceTo``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

_RUN = """
import dataclasses, sys, time
import pydrake.systems.analysis as analysis
from drake_fold.scenario import load_scenario
from drake_fold.simulation import run_simulation
cpu = [0.0]
advance = analysis.Simulator.AdvanceTo
def timed(self, t):
    c0 = time.process_time()
    try:
        return advance(self, t)
    finally:
        cpu[0] += time.process_time() - c0
analysis.Simulator.AdvanceTo = timed
sc = dataclasses.replace(load_scenario(sys.argv[1]), duration_limit=float(sys.argv[2]), seed=0)
r = run_simulation(sc, record=False, progress=False)
print(r.sim_time / r.wall_time, r.sim_time / cpu[0])
"""


def time_checkout(checkout: Path, scenario: str, seconds: float) -> tuple[float, float]:
    """Real-time factors [-] of one run of ``checkout``: simulated time over the wall time and
    over the process's CPU time of ``Simulator.AdvanceTo`` (the CPU figure leaves out time the
    host gave to other processes or virtual machines)."""
    env = dict(os.environ, PYTHONPATH=str(checkout.resolve()))
    out = subprocess.run([sys.executable, "-c", _RUN, scenario, str(seconds)], env=env,
                         capture_output=True, text=True, cwd="/", check=False)
    if out.returncode != 0:
        raise RuntimeError(f"{checkout}: the run failed:\n{out.stderr[-2000:]}")
    wall, cpu = out.stdout.strip().splitlines()[-1].split()
    return float(wall), float(cpu)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkouts", nargs="+", type=Path, help="drake_fold source trees")
    ap.add_argument("--scenario", default="two_folds")
    ap.add_argument("--seconds", type=float, default=24.0, help="simulated stretch [s]")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    for c in args.checkouts:
        if not (c / "drake_fold" / "__init__.py").is_file():
            ap.error(f"{c}: not a drake_fold checkout (no drake_fold/__init__.py)")
    rates: dict[Path, list[tuple[float, float]]] = {c: [] for c in args.checkouts}
    for k in range(args.rounds):
        for c in args.checkouts:
            rates[c].append(time_checkout(c, args.scenario, args.seconds))
            wall, cpu = rates[c][-1]
            print(f"round {k + 1}  {c}: {wall:.3f}x real time (wall), {cpu:.3f}x (CPU)",
                  flush=True)
    print(f"load average (1/5/15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for i, clock in enumerate(("wall", "CPU")):
        first = statistics.median(r[i] for r in rates[args.checkouts[0]])
        for c in args.checkouts:
            med = statistics.median(r[i] for r in rates[c])
            print(f"{clock:4s} {c}: median {med:.3f}x real time, {med / first:.2f}x the first "
                  f"checkout (runs {', '.join(f'{r[i]:.3f}' for r in rates[c])})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
