"""The public estimators ``fundamental`` and ``homography``: robust fits, results, configuration, errors."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from selfcal.errors import DegenerateError, InputError
from selfcal.reasons import Reason
from selfcal.simulate import two_view
from selfcal.twoview import Configuration, epipolar_distances, fundamental, homography, transfer_errors


def _held_out_f(F, s):
    return float(np.sqrt(np.mean(epipolar_distances(F, s.x1_true, s.x2_true) ** 2)))


def _held_out_h(H, s):
    return float(np.sqrt(np.mean(transfer_errors(H, s.x1_true, s.x2_true) ** 2)))


def test_fundamental_noise_free_exact():
    s = two_view(0, n_points=50)
    for method in ("8point", "min-lin", "min-dist", "gold"):
        r = fundamental(s.x1, s.x2, method=method, robust=False)
        assert 1 - abs((r.F * s.F).sum()) < 1e-12
        assert r.rms < 1e-8 and r.inliers.all() and r.method == method
        assert r.configuration is Configuration.GENERAL


def test_fundamental_robust_with_outliers():
    s = two_view(1, n_points=300, noise=0.5, outliers=0.3)
    r = fundamental(s.x1, s.x2, rng=0)
    F = r.F
    assert abs(np.linalg.norm(F) - 1) < 1e-12 and np.linalg.svd(F, compute_uv=False)[2] < 1e-14
    assert F.flat[np.argmax(np.abs(F))] > 0
    assert r.configuration is Configuration.GENERAL
    # Inliers: nearly all true inliers (a 2-sigma gate keeps ~95 %), almost no outlier.
    assert (r.inliers & ~s.outlier).sum() > 0.9 * (~s.outlier).sum()
    assert (r.inliers & s.outlier).sum() <= 3
    assert 0.3 < r.rms < 0.7  # the inliers' symmetric distance is about the 0.5 px noise
    assert _held_out_f(F, s) < 0.2
    Fcv, _ = cv2.findFundamentalMat(s.x1, s.x2, cv2.USAC_MAGSAC, 1.0, 0.999, 10000)
    assert _held_out_f(F, s) < 1.5 * _held_out_f(Fcv, s)
    # Covariance: 9x9 symmetric PSD of rank 7, nothing along F itself.
    C = r.covariance
    assert C.shape == (9, 9) and np.allclose(C, C.T)
    w = np.linalg.eigvalsh(C)
    assert w.min() > -1e-12 * w.max() and np.sum(w > 1e-12 * w.max()) == 7
    # Frozen result, reproducible with the same seed.
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.F = None
    r2 = fundamental(s.x1, s.x2, rng=0)
    np.testing.assert_array_equal(r2.F, r.F)
    np.testing.assert_array_equal(r2.inliers, r.inliers)


def test_fundamental_configurations():
    rot = two_view(2, n_points=150, noise=0.5, outliers=0.2, motion="rotation")
    r = fundamental(rot.x1, rot.x2)
    assert r.configuration is Configuration.PANORAMIC and r.covariance is None
    plane = two_view(2, n_points=150, noise=0.5, outliers=0.2, planar=True)
    r = fundamental(plane.x1, plane.x2)
    assert r.configuration is Configuration.PLANAR
    with pytest.raises(DegenerateError, match="PLANAR") as exc:
        fundamental(plane.x1, plane.x2, require_general=True)
    assert exc.value.code is Reason.PLANAR_SCENE
    # Pure translation: general, and F = [t]_x-like is antisymmetric (Luong-Faugeras 2.5, K1 = K2, R = I).
    tr = two_view(2, n_points=100, noise=0.5, motion="translation")
    assert fundamental(tr.x1, tr.x2).configuration is Configuration.GENERAL
    tr = two_view(2, n_points=30, motion="translation")
    assert np.abs(fundamental(tr.x1, tr.x2).F + fundamental(tr.x1, tr.x2).F.T).max() < 1e-9


def test_fundamental_no_motion_is_degenerate():
    rng = np.random.default_rng(3)
    x1 = rng.uniform(0, 500, (100, 2))
    x2 = x1 + rng.normal(scale=0.2, size=x1.shape)
    r = fundamental(x1, x2)
    assert r.configuration is Configuration.DEGENERATE
    with pytest.raises(DegenerateError, match="did not move") as exc:
        fundamental(x1, x2, require_general=True)
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY


def test_rotation_refused_with_require_general():
    s = two_view(rng=1, n_points=150, noise=0.5, motion="rotation")
    with pytest.raises(DegenerateError, match="PANORAMIC.*only rotated") as exc:
        fundamental(s.x1, s.x2, rng=1, require_general=True)
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY


def test_random_matches_are_degenerate_not_a_model():
    """USAC always returns a model; on unrelated matches its support is what chance gives, and we say so."""
    flagged_f = flagged_h = 0
    for seed in range(6):
        rng = np.random.default_rng(seed)
        x1, x2 = rng.uniform(0, 500, (100, 2)), rng.uniform(0, 500, (100, 2))
        r = fundamental(x1, x2, rng=seed)
        flagged_f += r.configuration is Configuration.DEGENERATE and r.covariance is None
        flagged_h += homography(x1, x2, rng=seed).configuration is Configuration.DEGENERATE
        if r.configuration is Configuration.DEGENERATE:
            with pytest.raises(DegenerateError, match="DEGENERATE") as exc:
                fundamental(x1, x2, rng=seed, require_general=True)
            assert exc.value.code is Reason.RANDOM_MATCHES
    assert flagged_f >= 5 and flagged_h == 6
    # Few but real matches stay GENERAL: 15 matches, 30 % outliers.
    s = two_view(15, n_points=15, noise=0.5, outliers=0.3)
    assert fundamental(s.x1, s.x2, rng=0).configuration is Configuration.GENERAL


def test_fundamental_bad_input():
    s = two_view(4, n_points=20)
    with pytest.raises(InputError, match="at least 8"):
        fundamental(s.x1[:7], s.x2[:7])
    with pytest.raises(InputError, match="NaN"):
        fundamental(np.where(np.arange(20)[:, None] == 3, np.nan, s.x1), s.x2)
    with pytest.raises(InputError, match="same number"):
        fundamental(s.x1, s.x2[:-2])
    with pytest.raises(InputError, match="method"):
        fundamental(s.x1, s.x2, method="ransac")
    with pytest.raises(InputError, match="threshold"):
        fundamental(s.x1, s.x2, threshold=0)
    with pytest.raises(InputError, match="rng"):
        fundamental(s.x1, s.x2, rng="seed")
    line = np.c_[np.linspace(0, 400, 20), np.linspace(0, 100, 20)]
    with pytest.raises(DegenerateError, match="collinear") as exc:
        fundamental(line, s.x2)
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY
    with pytest.raises(DegenerateError, match="coincide") as exc:
        fundamental(s.x1, np.tile([[5.0, 5.0]], (20, 1)))
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY


def test_homography_robust_and_exact():
    s = two_view(5, n_points=60, planar=True)
    r = homography(s.x1, s.x2, robust=False)
    assert r.rms < 1e-8 and r.configuration is Configuration.PLANAR
    # A translation towards the plane: no rotation-like homography (see test_configuration for the
    # ambiguous case of a translation nearly parallel to the plane).
    normal = np.array([0.2, -0.3, 1.0]) / np.linalg.norm([0.2, -0.3, 1.0])
    R = two_view(5, n_points=4, motion="rotation", rotation_deg=15.0).R
    s = two_view(5, n_points=400, noise=0.5, outliers=0.3, planar=True, R=R, t=1.5 * normal)
    r = homography(s.x1, s.x2, rng=1)
    assert abs(np.linalg.norm(r.H) - 1) < 1e-12
    assert (r.inliers & ~s.outlier).sum() > 0.8 * (~s.outlier).sum()
    assert (r.inliers & s.outlier).sum() <= 3
    assert _held_out_h(r.H, s) < 0.2
    Hcv, _ = cv2.findHomography(s.x1, s.x2, cv2.USAC_MAGSAC, 1.0, maxIters=10000, confidence=0.999)
    assert _held_out_h(r.H, s) < 1.5 * _held_out_h(Hcv, s)
    assert r.covariance.shape == (9, 9)
    assert r.configuration is Configuration.PLANAR
    rot = two_view(6, n_points=200, noise=0.5, outliers=0.3, motion="rotation")
    assert homography(rot.x1, rot.x2).configuration is Configuration.PANORAMIC
    general = two_view(6, n_points=200, noise=0.5)
    res = homography(general.x1, general.x2, robust=False)
    assert res.configuration is Configuration.GENERAL and res.rms > 2.0
    assert homography(rot.x1, rot.x2, classify=False).configuration is None


def test_homography_bad_input():
    s = two_view(7, n_points=10, planar=True)
    with pytest.raises(InputError, match="at least 4"):
        homography(s.x1[:3], s.x2[:3])
    with pytest.raises(InputError, match="NaN"):
        homography(np.r_[s.x1[:-1], [[np.nan, 1.0]]], s.x2)
    with pytest.raises(InputError, match=r"shape \(N, 2\)"):
        homography(s.x1.ravel(), s.x2)
    with pytest.raises(InputError, match="method"):
        homography(s.x1, s.x2, method="ransac")
    with pytest.raises(DegenerateError, match="collinear") as exc:
        homography(np.c_[np.arange(10.0), 3 * np.arange(10.0)], s.x2)
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY
