"""Epipoles, epipolar lines and distances against the simulator's geometry and OpenCV."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal.errors import DegenerateError, InputError
from selfcal.reasons import Reason
from selfcal.simulate import two_view
from selfcal.twoview import (
    epipolar_distances,
    epipolar_lines,
    epipoles,
    sampson_distance,
    symmetric_epipolar_rms,
)


@pytest.fixture
def sample():
    return two_view(np.random.default_rng(7), n_points=60)


def test_epipoles_are_the_projected_centres(sample):
    # e1 ~ K C2 with C2 = -R^T t the second centre in the first frame; e2 ~ K t (x2 ~ K (R X + t)).
    e1, e2 = epipoles(sample.F)
    K = sample.K.K
    c1 = K @ (-sample.R.T @ sample.t)
    c2 = K @ sample.t
    np.testing.assert_allclose(np.cross(e1, c1 / np.linalg.norm(c1)), 0, atol=1e-9)
    np.testing.assert_allclose(np.cross(e2, c2 / np.linalg.norm(c2)), 0, atol=1e-9)
    np.testing.assert_allclose(sample.F @ e1, 0, atol=1e-12)
    np.testing.assert_allclose(sample.F.T @ e2, 0, atol=1e-12)


def test_epipolar_lines_match_opencv_and_pass_through_matches(sample):
    l2 = epipolar_lines(sample.F, sample.x1_true, image=2)
    l1 = epipolar_lines(sample.F, sample.x2_true, image=1)
    cv2_l2 = cv2.computeCorrespondEpilines(sample.x1_true.reshape(-1, 1, 2), 1, sample.F).reshape(-1, 3)
    # Same lines up to sign; both normalised to a^2 + b^2 = 1.
    sign = np.sign(np.einsum("ij,ij->i", l2[:, :2], cv2_l2[:, :2]))[:, None]
    np.testing.assert_allclose(l2, sign * cv2_l2, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.einsum("ij,ij->i", l2, np.c_[sample.x2_true, np.ones(60)]), 0, atol=1e-9)
    np.testing.assert_allclose(np.einsum("ij,ij->i", l1, np.c_[sample.x1_true, np.ones(60)]), 0, atol=1e-9)


def test_distances_of_shifted_points(sample):
    # Moving x2 by 3 px along the normal of its epipolar line puts it 3 px away.
    l2 = epipolar_lines(sample.F, sample.x1_true)
    x2 = sample.x2_true + 3.0 * l2[:, :2]
    d = epipolar_distances(sample.F, sample.x1_true, x2)
    np.testing.assert_allclose(d[:, 1], 3.0, rtol=1e-9)
    assert symmetric_epipolar_rms(sample.F, sample.x1_true, sample.x2_true) < 1e-9
    # The Sampson distance is below both one-sided distances (the correction is shared by both points).
    s = sampson_distance(sample.F, sample.x1_true, x2)
    assert np.all(s <= d.min(axis=1) + 1e-9) and np.all(s > 0.5)


def test_bad_input(sample):
    with pytest.raises(InputError, match="shape"):
        epipoles(np.eye(2))
    with pytest.raises(InputError, match="NaN"):
        epipolar_distances(sample.F, [[np.nan, 1.0]], [[1.0, 1.0]])
    with pytest.raises(InputError, match="same number"):
        sampson_distance(sample.F, sample.x1[:5], sample.x2[:4])
    with pytest.raises(InputError, match="image must be"):
        epipolar_lines(sample.F, sample.x1, image=3)
    with pytest.raises(DegenerateError, match="rank") as exc:
        epipoles(np.outer([1.0, 2, 3], [3.0, 1, 2]))
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY


def test_epipole_at_infinity():
    # A translation parallel to the image plane puts both epipoles at infinity (last coordinate zero), in
    # the direction K t = (fx tx, fy ty, 0).
    t = np.array([1.0, 0.5, 0.0])
    s = two_view(np.random.default_rng(8), n_points=30, R=np.eye(3), t=t)
    direction = s.K.K @ t
    direction /= np.linalg.norm(direction)
    for e in epipoles(s.F):
        assert abs(e[2]) < 1e-12
        assert abs(abs(float(e @ direction)) - 1) < 1e-12
