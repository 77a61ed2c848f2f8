"""``selfcal.twoview.radial``: the division model and the configuration of a pair seen through a radial lens."""

from __future__ import annotations

import numpy as np
import pytest

from selfcal import InputError, Intrinsics
from selfcal.records import Configuration
from selfcal.twoview.radial import division_distort, division_undistort, select_model_radial

SIZE = (640, 480)
K = Intrinsics(400.0, 400.0, 319.5, 239.5)


def _rotation_through_division_lens(lam, noise, rng, n=300, angle=0.25):
    c, s = np.cos(angle), np.sin(angle)
    H = K.K @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ K.K_inv
    a = rng.uniform([0, 0], SIZE, (n, 2))
    u, _, _ = division_undistort(a, lam, SIZE)
    y = np.c_[u, np.ones(n)] @ H.T
    b = division_distort(y[:, :2] / y[:, 2:], lam, SIZE)
    seen = np.isfinite(b).all(1) & (b >= 0).all(1) & (b < SIZE).all(1)
    a, b = a[seen], b[seen]
    return a + rng.normal(0, noise, a.shape), b + rng.normal(0, noise, b.shape)


@pytest.mark.parametrize("lam", [-0.6, -0.4, -0.2])
def test_division_model_round_trip(lam):
    x = np.random.default_rng(0).uniform([0, 0], SIZE, (200, 2))
    u, ok, stretch = division_undistort(x, lam, SIZE)
    assert ok.all() and (stretch >= 1.0 - 1e-12).all()  # a barrel lens stretches outwards
    np.testing.assert_allclose(division_distort(u, lam, SIZE), x, atol=1e-9)


def test_noise_free_rotation_recovers_the_coefficient():
    a, b = _rotation_through_division_lens(-0.4, 0.0, np.random.default_rng(0))
    r = select_model_radial(a, b, SIZE, threshold=1.0, rng=0)
    assert r.configuration is not Configuration.GENERAL
    assert r.lam == pytest.approx(-0.4, abs=1e-9) and r.inliers.all() and r.rms < 1e-3


def test_noisy_rotation_is_a_homography_through_the_lens():
    a, b = _rotation_through_division_lens(-0.6, 0.5, np.random.default_rng(1))
    r = select_model_radial(a, b, SIZE, threshold=1.0, rng=0)
    assert r.configuration is not Configuration.GENERAL and r.gric_h < r.gric_f
    # inliers: transfer distance within 1 px, whose noise at 0.5 px per point is ~0.7 px per axis: 63 % expected
    assert abs(r.lam + 0.6) <= 0.05 and 0.5 < r.inliers.mean() and r.rms < 1.0


def test_parallax_stays_general():
    rng = np.random.default_rng(2)
    X = rng.uniform([-2, -2, 4], [2, 2, 9], (300, 3))
    p1, p2 = X @ K.K.T, (X - [0.6, 0.1, 0.0]) @ K.K.T
    a = division_distort(p1[:, :2] / p1[:, 2:], -0.3, SIZE) + rng.normal(0, 0.5, (300, 2))
    b = division_distort(p2[:, :2] / p2[:, 2:], -0.3, SIZE) + rng.normal(0, 0.5, (300, 2))
    r = select_model_radial(a, b, SIZE, threshold=1.0, rng=0)
    assert r.configuration is Configuration.GENERAL and r.gric_f < r.gric_h


def test_bad_input():
    a, b = _rotation_through_division_lens(-0.2, 0.0, np.random.default_rng(0), n=40)
    with pytest.raises(InputError, match="threshold"):
        select_model_radial(a, b, SIZE, threshold=0.0)
    with pytest.raises(InputError, match="image_size"):
        select_model_radial(a, b, (0, 480))
    with pytest.raises((InputError, ValueError)):
        select_model_radial(a[:5], b[:5], SIZE)
