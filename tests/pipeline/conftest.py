"""Rendered sequences shared by the pipeline tests (rendered once per session: rendering costs ~1 s each)."""

from __future__ import annotations

import pytest

from selfcal.simulate import moving_sequence, rotating_sequence, translation_sequence


@pytest.fixture(scope="session")
def moving_seq():
    return moving_sequence(3, n_views=5, n_points=200)


@pytest.fixture(scope="session")
def rotating_seq():
    return rotating_sequence(4, n_views=6, n_points=200, zoom=(1.0, 1.5))


@pytest.fixture(scope="session")
def translation_seq():
    return translation_sequence(5, n_views=4, n_points=100)


@pytest.fixture(scope="session")
def moving_small():
    """Smaller images keep the end-to-end calibration tests within the time budget."""
    return moving_sequence(3, n_views=4, n_points=200, image_size=(400, 300))


@pytest.fixture(scope="session")
def moving_small_result(moving_small):
    from selfcal import calibrate

    return calibrate(list(moving_small.images), progress=False)


@pytest.fixture(scope="session")
def rotating_small():
    return rotating_sequence(4, n_views=5, n_points=200, image_size=(400, 300), zoom=(1.0, 1.5))


@pytest.fixture(scope="session")
def rotating_small_result(rotating_small):
    from selfcal import calibrate

    return calibrate(list(rotating_small.images), progress=False)
