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


def pytest_collection_modifyitems(config, items):
    if os.environ.get("DRAKE_FOLD_HARDWARE") == "1":
        return
    skip = pytest.mark.skip(reason="needs the real cell (set DRAKE_FOLD_HARDWARE=1)")
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)
