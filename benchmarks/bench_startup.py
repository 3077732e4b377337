"""Start-up time of the CLI: ``drake-fold --help``, ``drake-fold simulate --help`` and the
seconds from launching ``drake-fold simulate`` to its first ``Simulator.AdvanceTo``.

Each figure is the median over ``--runs`` fresh processes, timed from the parent (interpreter
start included). For the first step, the child replaces ``Simulator.AdvanceTo`` with a hook that
reports the time and exits, then runs ``drake_fold.cli.main`` as the console script does, so
the imports, the Scenario and preset loading and the Diagram build are all counted.

Usage::

    python benchmarks/bench_startup.py --runs 5
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time

_FIRST_STEP = r"""
import os, sys, time
import pydrake.systems.analysis as analysis
def first_step(self, t):
    print("FIRST_STEP", time.time(), flush=True)
    os._exit(0)
analysis.Simulator.AdvanceTo = first_step
from drake_fold.cli import main
sys.argv = ["drake-fold", "simulate", "--no-replay", "--force", "--out", sys.argv[1]]
main()
"""


def time_help(args: list[str]) -> float:
    """Wall time [s] of ``drake-fold ARGS`` in a fresh process."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "drake_fold.cli", *args], check=True,
                   capture_output=True)
    return time.perf_counter() - t0


def time_first_step(out_dir: str) -> float:
    """Seconds [s] from launching ``drake-fold simulate`` to its first ``AdvanceTo``."""
    t0 = time.time()
    p = subprocess.run([sys.executable, "-c", _FIRST_STEP, out_dir], capture_output=True,
                       text=True, check=False)
    marks = [line for line in p.stdout.splitlines() if line.startswith("FIRST_STEP")]
    if not marks:
        raise RuntimeError(f"simulate never reached its first step:\n{p.stderr[-2000:]}")
    return float(marks[0].split()[1]) - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="fresh processes per figure")
    a = ap.parse_args()
    if a.runs < 1:
        ap.error("--runs must be >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        rows = [("drake-fold --help", [time_help(["--help"]) for _ in range(a.runs)]),
                ("drake-fold simulate --help",
                 [time_help(["simulate", "--help"]) for _ in range(a.runs)]),
                ("simulate: first AdvanceTo", [time_first_step(tmp) for _ in range(a.runs)])]
    for name, v in rows:
        print(f"{name:28s} median {statistics.median(v):.2f} s  (runs: "
              + ", ".join(f"{x:.2f}" for x in v) + ")")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
