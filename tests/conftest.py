"""Shared pytest fixtures and markers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

#: ../shared/data beside the checkout (present for developers and CI, absent on a user's clone).
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
TEST_DATA = Path(__file__).resolve().parent / "data"


def shared_data(relative: str) -> Path:
    """Path into ../shared/data, or skip the test with a reason when it is absent."""
    p = SHARED_DATA / relative
    if not p.exists():
        pytest.skip(f"needs ../shared/data/{relative} (not in a plain clone)")
    return p


def _uses_module_fixture(item) -> bool:
    """Whether the test uses a fixture computed once per module (a simulation run, say)."""
    info = getattr(item, "_fixtureinfo", None)
    defs = info.name2fixturedefs.values() if info is not None else ()
    return any(d[-1].scope in ("module", "package") for d in defs if d)


def pytest_collection_modifyitems(config, items):
    # With pytest-xdist (``-n auto --dist loadgroup``), the tests of a module that shares a
    # module-scoped fixture run on one worker, so the fixture is computed once; all other
    # tests, the long closed-loop runs among them, are spread over the workers one by one.
    for item in items:
        if _uses_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
    # The long cases first (a stable sort: otherwise in file order), so that the workers do
    # not end with one of them running alone.
    items.sort(key=lambda item: 0 if "slow" in item.keywords else 1)
    if os.environ.get("DRAKE_FOLD_HARDWARE") == "1":
        return
    skip = pytest.mark.skip(reason="needs the real cell (set DRAKE_FOLD_HARDWARE=1)")
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)
