"""The distortion adapter of the outputs: sampling over the image, read-back from samples, and the OpenCV model
written — checked against cv2.undistortPoints / cv2.fisheye.undistortPoints with the written coefficients."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal.distortion import RadialModel
from selfcal.distortion.sampling import best_opencv, model_from_samples, radial_model, sample_radial
from selfcal.errors import DegenerateError, InputError

FX = 500.0
C = np.array([320.0, 240.0])
SIZE = (640, 480)
K = np.array([[FX, 0, C[0]], [0, FX, C[1]], [0, 0, 1.0]])


def plumb_bob_model(k, scale=3.0):
    """A lens whose pixels follow OpenCV's polynomial r = fx ru (1 + k1 ru^2 + k2 ru^4 + k3 ru^6); f up to scale."""
    ru = np.linspace(1e-6, 1.2, 3000)
    r = FX * ru * (1 + k[0] * ru**2 + k[1] * ru**4 + k[2] * ru**6)
    return model_from_samples(C, np.r_[0.0, r], scale * np.r_[FX, r / ru])


def equidistant_model(fx=FX, theta_max=1.7):
    """r = fx theta, f(r) = r / tan(theta): negative beyond 90 degrees."""
    th = np.linspace(1e-6, theta_max, 3000)
    return model_from_samples(C, np.r_[0.0, fx * th], np.r_[fx, fx * th / np.tan(th)])


def _undistorted(model, x):
    """Normalised undistorted coordinates of pixels x under the radial model scaled to f(0) = FX."""
    r = np.hypot(*(x - model.centre).T)
    return (x - model.centre) / (model.f(r) * FX / model.focal)[:, None]


def test_plumb_bob_lens_is_written_as_plumb_bob_and_undistorts_like_opencv():
    model = plumb_bob_model((-0.25, 0.06, -0.004), scale=7.5)  # any scale of f: written with f(0) = fx
    best = best_opencv(model, FX)
    assert best.kind == "opencv" and best.rms < 0.01
    np.testing.assert_allclose(np.array(best.coeffs)[[0, 1, 4]], (-0.25, 0.06, -0.004), atol=2e-3)
    x = np.random.default_rng(3).uniform([0, 0], SIZE, (200, 2))
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    cv = cv2.undistortPoints(x.reshape(-1, 1, 2), K, np.asarray(best.coeffs), criteria=crit).reshape(-1, 2)
    assert np.abs(cv - _undistorted(model, x)).max() * FX < 0.02  # pixels


def test_wide_lens_is_written_as_fisheye_and_undistorts_like_opencv():
    model = equidistant_model(fx=250.0, theta_max=1.55)
    best = best_opencv(model, 250.0)
    assert best.kind == "fisheye" and best.rms < 0.05
    x = np.random.default_rng(4).uniform([100, 60], [540, 420], (200, 2))  # within the fitted angles
    K2 = np.array([[250.0, 0, C[0]], [0, 250.0, C[1]], [0, 0, 1.0]])
    cv = cv2.fisheye.undistortPoints(x.reshape(-1, 1, 2), K2, np.asarray(best.coeffs)).reshape(-1, 2)
    r = np.hypot(*(x - C).T)
    ours = (x - C) / model.f(r)[:, None]
    assert np.abs(cv - ours).max() * 250.0 < 0.1


def test_sampling_covers_the_image_or_the_trusted_radii():
    radii, f = sample_radial(plumb_bob_model((0, 0, 0)), SIZE)
    assert radii[0] == 0.0 and radii[-1] == pytest.approx(np.hypot(320, 240))
    assert np.allclose(f, f[0])  # a pinhole
    short = RadialModel.polynomial(C, [500.0, 0.0, -1e-4], max_radius=150)
    assert sample_radial(short, SIZE)[0][-1] == 150.0


def test_model_from_samples_reproduces_the_function():
    m = RadialModel.polynomial(C, [700.0, 0.0, -3e-4, 0.0, 2e-10], max_radius=400)
    radii = np.linspace(0, 400, 129)
    back = model_from_samples(C, radii, m.f(radii))
    r = np.linspace(0, 399, 1000)
    assert np.abs(back.f(r) - m.f(r)).max() < 0.01  # interpolation of a smooth function, pixels


def test_not_a_model():
    with pytest.raises(InputError, match="must be a selfcal.distortion.RadialModel, got dict"):
        radial_model({"center": [0, 0]})


def test_no_opencv_model_holds_a_lens_that_is_all_periphery():
    m = RadialModel.polynomial(C, [800.0, 0.0, -800.0], max_radius=400)  # f = 0 at r = 1 px
    with pytest.raises(DegenerateError, match="no OpenCV distortion model holds this lens"):
        best_opencv(m, 800.0)
