"""Shared fixtures: seeded generators and the real-image folder ``../shared/data`` (skipped where absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def shared_data() -> Path:
    """``../shared/data`` next to the project root; tests that need it skip with the reason where it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real-image data not found at {SHARED_DATA} (a user's checkout has no ../shared/data)")
    return SHARED_DATA
