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


def _rotation_through_equisolid_lens(noise, rng, n=1500, pan=0.35, tilt=0.15):
    """A camera turning about its centre through an equisolid lens (r = 2 f sin(theta / 2)) of 120 degrees
    across the diagonal: a lens one division coefficient does not hold to the noise."""
    f = 0.5 * np.hypot(*SIZE) / (2 * np.sin(np.deg2rad(30)))
    c = np.array([319.5, 239.5])
    cp, sp, ct, st = np.cos(pan), np.sin(pan), np.cos(tilt), np.sin(tilt)
    R = np.array([[1, 0, 0], [0, ct, -st], [0, st, ct]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)

    def project(rays):
        theta = np.arccos(np.clip(rays[:, 2], -1, 1))
        phi = np.arctan2(rays[:, 1], rays[:, 0])
        r = 2 * f * np.sin(theta / 2)
        x = c + r[:, None] * np.c_[np.cos(phi), np.sin(phi)]
        return x, (theta < np.deg2rad(75)) & (x >= 0).all(1) & (x < SIZE).all(1)

    a, ok1 = project(d)
    b, ok2 = project(d @ R.T)
    ok = ok1 & ok2
    return a[ok] + rng.normal(0, noise, (ok.sum(), 2)), b[ok] + rng.normal(0, noise, (ok.sum(), 2))


def test_rotation_through_an_equisolid_lens_needs_the_second_coefficient(monkeypatch):
    a, b = _rotation_through_equisolid_lens(0.5, np.random.default_rng(3))
    r = select_model_radial(a, b, SIZE, threshold=1.0, rng=0)
    assert r.configuration is not Configuration.GENERAL and r.lam2 != 0.0
    # the noise allows 63 % of the matches within 1 px of the transfer (test above)
    assert r.inliers.mean() > 0.55 and r.rms < 0.8
    # one coefficient (the grid alone) leaves a misfit that calls the pair GENERAL
    from selfcal.twoview import radial

    monkeypatch.setattr(radial, "_refine_lens_homography", lambda *args: None)
    one = select_model_radial(a, b, SIZE, threshold=1.0, rng=0)
    assert one.lam2 == 0.0 and one.inliers.mean() < r.inliers.mean() - 0.05
