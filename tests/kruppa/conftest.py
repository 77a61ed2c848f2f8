"""Shared fixtures for the Kruppa tests: random cameras (with skew, off-centre) and their fundamental matrices."""

from __future__ import annotations

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.simulate import fundamental_from_motion, random_displacement


def _random_camera(rng, *, zero_skew=False) -> Intrinsics:
    fx, fy = rng.uniform(450, 1100, size=2)
    cx, cy = rng.uniform(120, 400, size=2)
    skew = 0.0 if zero_skew else rng.uniform(-40, 40)
    return Intrinsics(fx, fy, cx, cy, skew)


def _random_fundamentals(rng, cam: Intrinsics, n: int) -> list[np.ndarray]:
    out = []
    for _ in range(n):
        R, t = random_displacement(rng)
        out.append(fundamental_from_motion(cam, cam, R, t))
    return out


@pytest.fixture
def random_camera():
    """``random_camera(rng, zero_skew=False) -> Intrinsics``."""
    return _random_camera


@pytest.fixture
def random_fundamentals():
    """``random_fundamentals(rng, cam, n) -> list of F`` (noise-free, random displacements)."""
    return _random_fundamentals


@pytest.fixture
def camera_and_Fs(rng):
    cam = _random_camera(rng)
    return cam, _random_fundamentals(rng, cam, 4)
