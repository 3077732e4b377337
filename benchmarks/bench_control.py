"""Controller timing benchmark (same as ``drake-fold bench``): diff-IK, MPC, full tick.

Run from the repository root: ``python benchmarks/bench_control.py [--out DIR]``.
"""

from __future__ import annotations

import sys

from drake_fold.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
