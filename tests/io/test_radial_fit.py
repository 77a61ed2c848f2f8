"""Radial model -> OpenCV distortion coefficients: exact on models OpenCV can represent, checked against
cv2.undistortPoints / cv2.fisheye.undistortPoints, honest residuals otherwise, InputError on bad models."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal.errors import InputError
from selfcal.io.radial_fit import RadialSamples, fit_opencv, sample_radial

FX = 500.0
C = np.array([320.0, 240.0])
SIZE = (640, 480)


def plumb_bob_model(k, scale=3.0):
    """A radial model whose pixels follow OpenCV's polynomial: r = fx ru (1 + k1 ru^2 + k2 ru^4 + k3 ru^6)."""
    ru = np.linspace(1e-6, 1.2, 3000)
    r = FX * ru * (1 + k[0] * ru**2 + k[1] * ru**4 + k[2] * ru**6)
    return RadialSamples(C, r, scale * r / ru)


def fisheye_model(k, theta_max=2.0, fx=FX):
    """r = fx theta (1 + k1 theta^2 + ...), f(r) = r / tan(theta) (negative beyond 90 degrees), scaled f(0) = fx."""
    th = np.linspace(1e-6, theta_max, 3000)
    r = fx * th * (1 + k[0] * th**2 + k[1] * th**4 + k[2] * th**6 + k[3] * th**8)
    return RadialSamples(C, r, r / np.tan(th))


def test_exact_plumb_bob_recovery_whatever_the_scale_of_f():
    k = (-0.2, 0.05, -0.01)
    fit = fit_opencv(sample_radial(plumb_bob_model(k, scale=7.5), SIZE), FX)
    best = fit["best"]
    assert best.model == "plumb_bob" and best.n_radial == 3
    np.testing.assert_allclose(np.array(best.coefficients)[[0, 1, 4]], k, atol=2e-5)
    assert best.coefficients[2:4] == (0.0, 0.0)
    assert best.rms_px < 1e-4


def test_fewest_terms_that_fit():
    fit = fit_opencv(sample_radial(plumb_bob_model((-0.1, 0.0, 0.0)), SIZE), FX)["plumb_bob"]
    assert fit.n_radial == 1
    assert fit.coefficients[0] == pytest.approx(-0.1, abs=1e-6)
    assert fit.coefficients[1] == 0.0 and fit.coefficients[4] == 0.0


def test_exact_fisheye_recovery_beyond_180_degrees():
    k = (0.03, -0.004, 0.0005, -0.00002)
    s = sample_radial(fisheye_model(k, theta_max=2.2, fx=180.0), SIZE)
    assert np.degrees(np.arctan2(s.radii[-1], s.values[-1])) > 95  # the corners see beyond 180 degrees
    fit = fit_opencv(s, 180.0)
    assert "plumb_bob" not in fit  # f(r) <= 0 past 90 degrees: no polynomial in ru
    assert fit["best"].model == "fisheye" and fit["best"].rms_px <= 0.01  # fewest terms within 0.01 px
    exact = fit_opencv(s, 180.0, tolerance_px=0.0)["best"]
    assert exact.n_radial == 4
    np.testing.assert_allclose(exact.coefficients, k, atol=1e-6)
    assert exact.rms_px < 1e-4


def test_agrees_with_cv2_undistort_points():
    model = plumb_bob_model((-0.25, 0.06, -0.004))
    best = fit_opencv(sample_radial(model, SIZE), FX)["best"]
    rng = np.random.default_rng(3)
    x = rng.uniform([0, 0], SIZE, (200, 2))
    r = np.hypot(*(x - C).T)
    g = model.f(r) * FX / model.f(0.0)
    ours = (x - C) / g[:, None]
    K = np.array([[FX, 0, C[0]], [0, FX, C[1]], [0, 0, 1.0]])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    cv = cv2.undistortPoints(x.reshape(-1, 1, 2), K, np.array(best.coefficients), criteria=crit)
    cv = cv.reshape(-1, 2)
    assert np.abs(cv - ours).max() * FX < 0.01  # pixels


def test_agrees_with_cv2_fisheye_undistort_points():
    model = fisheye_model((0.02, -0.003, 0.0, 0.0), theta_max=1.4)
    best = fit_opencv(sample_radial(model, SIZE), FX)["best"]
    assert best.model == "fisheye"
    rng = np.random.default_rng(4)
    x = rng.uniform([0, 0], SIZE, (200, 2))
    r = np.hypot(*(x - C).T)
    ours = (x - C) / model.f(r)[:, None] * model.f(0.0) / FX
    K = np.array([[FX, 0, C[0]], [0, FX, C[1]], [0, 0, 1.0]])
    cv = cv2.fisheye.undistortPoints(x.reshape(-1, 1, 2), K, np.array(best.coefficients)).reshape(-1, 2)
    assert np.abs(cv - ours).max() * FX < 0.05


def test_noisy_function_fit_residual_is_reported_honestly():
    rng = np.random.default_rng(5)
    m = plumb_bob_model((-0.2, 0.05, 0.0))
    noisy = RadialSamples(m.center, m.radii, m.values * (1 + rng.normal(0, 2e-4, m.values.shape)))
    s = sample_radial(noisy, SIZE)
    best = fit_opencv(s, FX)["best"]
    np.testing.assert_allclose(np.array(best.coefficients)[[0, 1]], (-0.2, 0.05), atol=5e-3)
    # the reported rms is the rms of the pixel residual over the samples
    g = s.values * FX / s.values[0]
    ru = s.radii / g
    k = best.coefficients
    pred = FX * ru * (1 + k[0] * ru**2 + k[1] * ru**4 + k[4] * ru**6)
    assert best.rms_px == pytest.approx(np.sqrt(np.mean((pred - s.radii) ** 2)), rel=1e-6)
    assert 0.005 < best.rms_px < 0.2


def test_samples_span_the_farthest_corner():
    s = sample_radial(plumb_bob_model((0, 0, 0)), SIZE)
    assert s.radii[0] == 0.0
    assert s.radii[-1] == pytest.approx(np.hypot(320, 240), abs=1e-9)  # corner (0, 0) from (320, 240)


def test_accepts_the_json_dict_form():
    d = {"center": [320, 240], "radii": [0, 500], "f": [500, 450], "model": "discrete"}
    s = sample_radial(d, SIZE)
    assert s.kind == "discrete" and s.values[0] == 500.0


@pytest.mark.parametrize(
    ("model", "match"),
    [
        (RadialSamples(C, np.array([0.0, 500.0]), np.array([0.0, 100.0])), "positive at the centre"),
        (RadialSamples(C, np.array([0.0, 500.0]), np.array([np.nan, 100.0])), "not finite"),
        (
            RadialSamples(np.array([1.0, 2.0, 3.0]), np.array([0.0, 1.0]), np.array([1.0, 1.0])),
            "centre must be 2",
        ),
        (object(), "no numeric .center"),
        ({"center": [0, 0]}, "must have center, radii and f"),
    ],
)
def test_bad_models(model, match):
    with pytest.raises(InputError, match=match):
        sample_radial(model, SIZE)
