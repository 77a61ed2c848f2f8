"""Results for the writers: the real moving-camera and zooming-camera calibrations (``tests/conftest.py``), the
real moving camera through a webcam's lens (``result.lens`` RADIAL), a minimal one (no optional field) and a
distortion (a RadialModel the real pinhole runs do not estimate)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.distortion.sampling import model_from_samples
from selfcal.records import CalibrationResult, Configuration


@pytest.fixture(scope="session")
def moving_result(real_moving) -> CalibrationResult:
    return real_moving.result


@pytest.fixture(scope="session")
def zoom_result(real_rotating) -> CalibrationResult:
    return real_rotating.result


@pytest.fixture(scope="session")
def webcam_result(real_lens) -> CalibrationResult:
    """The real result whose bundle adjustment refined a radial lens (``result.lens``), fx = fy."""
    return real_lens.result


@pytest.fixture
def minimal_result() -> CalibrationResult:
    return CalibrationResult(
        Intrinsics(700.0, 690.0, 330.0, 250.0, 0.5), (640, 480), "moving", Configuration.GENERAL
    )


def barrel(intr: Intrinsics, k1: float = -0.18, k2: float = 0.02):
    """OpenCV's polynomial lens ``r = fx ru (1 + k1 ru^2 + k2 ru^4)`` about the principal point, as samples."""
    ru = np.linspace(1e-6, 0.75, 300)
    r = intr.fx * ru * (1 + k1 * ru**2 + k2 * ru**4)
    return model_from_samples(np.array([intr.cx, intr.cy]), np.r_[0.0, r], np.r_[intr.fx, r / ru])


@pytest.fixture(scope="session")
def lens_result(real_moving) -> CalibrationResult:
    """The real moving result with a barrel lens about its principal point (what ``--distortion polynomial``
    adds to the record)."""
    r = real_moving.result
    return dataclasses.replace(r, distortion=barrel(r.intrinsics))
