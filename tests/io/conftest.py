"""Results for the writers: a full moving-camera one, a zooming one and a minimal one (no optional field)."""

from __future__ import annotations

import pytest

from selfcal import Intrinsics
from selfcal.pipeline import CalibrationResult
from selfcal.report.example import example_result


@pytest.fixture(scope="session")
def moving_result() -> CalibrationResult:
    return example_result("moving", 7, noise=0.0)


@pytest.fixture(scope="session")
def zoom_result() -> CalibrationResult:
    return example_result("zoom", 7)


@pytest.fixture
def minimal_result() -> CalibrationResult:
    return CalibrationResult(
        Intrinsics(700.0, 690.0, 330.0, 250.0, 0.5), (640, 480), "moving: kruppa", "GENERAL"
    )
