"""SHA-256 of the controller's command trace on the bench cell: a behaviour fingerprint.

Runs the real controller Diagram on the synthetic bench cell (``drake_fold.analysis.bench_rig``,
seeded, kinematic) for ``--ticks`` control periods from the start of Collaborate and hashes the
joint commands (``lwr.position``) and gripper commands of every tick as float64 bytes. Two
checkouts that print the same hash drove the arm with bit-identical commands. Used to show that
a refactoring changed no behaviour.

    python benchmarks/trace_hash.py [--ticks 1500] [--preset default]
"""

from __future__ import annotations

import argparse
import hashlib

import numpy as np

from drake_fold.analysis.bench_rig import make_bench_rig, step
from drake_fold.control.presets import load_preset
from drake_fold.scenario import load_scenario


def trace_hash(ticks: int, preset_name: str) -> tuple[str, np.ndarray]:
    """(hex digest, last joint command [rad]) of ``ticks`` bench-cell periods."""
    preset = load_preset(preset_name)
    cell = make_bench_rig(load_scenario(), preset)
    h = hashlib.sha256()
    out = cell.parts.diagram
    for _ in range(ticks):
        step(cell)
        h.update(np.asarray(out.GetOutputPort("lwr.position").Eval(cell.context), float).tobytes())
        h.update(np.asarray(out.GetOutputPort("gripper.command").Eval(cell.context),
                            float).tobytes())
    return h.hexdigest(), cell.q


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=1500, help="control periods to hash")
    ap.add_argument("--preset", default="default", help="controller preset")
    a = ap.parse_args()
    digest, q = trace_hash(a.ticks, a.preset)
    print(f"{a.preset} {a.ticks} ticks: {digest}  (last q {np.round(q, 6).tolist()})")


if __name__ == "__main__":
    main()
