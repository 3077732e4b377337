"""What a run was made from: digests of its configuration and the code version.

Recorded in every ``metrics.json`` (``provenance``) so that a reused run can be checked
against what would be run now (``drake-fold compare --resume``).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import subprocess
from pathlib import Path

from drake_fold import __version__

_REPO = Path(__file__).resolve().parents[1]


def config_digest(obj) -> str:
    """SHA-256 (hex) of a config dataclass's values (field order and float repr fixed)."""
    data = dataclasses.asdict(obj) if dataclasses.is_dataclass(obj) else obj
    text = json.dumps(data, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``<package version>+g<commit>`` of a git checkout (``+dirty`` with uncommitted changes
    to the package), else the package version."""
    try:
        head = subprocess.run(["git", "-C", str(_REPO), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(_REPO), "status", "--porcelain", "--",
                                "drake_fold", "controllers", "models"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return __version__
    return f"{__version__}+g{head}" + ("+dirty" if dirty else "")


# The version of the code this process imported (a long-lived worker keeps reporting it even
# if the checkout moves on meanwhile); drake_fold.simulation imports this module.
code_version()


def run_provenance(scenario, preset) -> dict:
    """The ``provenance`` block of a run's metrics (the simulated Scenario and preset)."""
    return {"scenario_sha256": config_digest(scenario), "preset_sha256": config_digest(preset),
            "code_version": code_version()}
