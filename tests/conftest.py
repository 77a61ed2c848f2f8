"""Shared fixtures: seeded generators and the real-image folder ``../shared/data`` (skipped where absent)."""

from __future__ import annotations

import os

# Small LAPACK calls run far slower with threaded OpenBLAS on a loaded 2-core machine; set before numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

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
