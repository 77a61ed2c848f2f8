"""Tests of the conversions to and from OpenCV's polynomial and fisheye models and the division model."""

import cv2
import numpy as np
import pytest

from selfcal.distortion import (
    RadialModel,
    division_from_radial,
    fisheye_from_radial,
    opencv_from_radial,
    radial_from_division,
    radial_from_fisheye,
    radial_from_opencv,
)
from selfcal.errors import DegenerateError, InputError
from selfcal.reasons import Reason
from selfcal.simulate import radial_camera


def _exact(name):
    cam = radial_camera(name)
    return cam, RadialModel.discrete(cam.centre, cam.f(np.arange(0.0, np.floor(cam.max_radius) + 1)))


def test_opencv_from_radial_recovers_simulated_coefficients():
    cam, m = _exact("8mm")
    c = opencv_from_radial(m)
    assert np.allclose(c.coeffs[:2], cam.params, atol=1e-4) and c.coeffs[2] == c.coeffs[3] == 0
    assert c.rms < 1e-3 and abs(c.K[0, 0] - cam.focal) < 1e-6


def test_fisheye_from_radial_recovers_kannala_brandt_and_division_fits_paracatadioptric():
    cam, m = _exact("kb-fisheye")
    c = fisheye_from_radial(m)
    assert np.allclose(c.coeffs, cam.params, atol=1e-3) and c.rms < 1e-2
    cam, m = _exact("para-catadioptric")  # stereographic = a one-term division model, also beyond 180 degrees
    d = division_from_radial(m, n_terms=1)
    assert abs(d.coeffs[0] + 0.25) < 1e-4 and d.rms < 0.01 and d.max_radius > cam.principal_circle_radius


def test_radial_from_opencv_matches_cv2_undistort_points():
    K = np.array([[535.9, 0, 342.3], [0, 535.9, 235.6], [0, 0, 1]])
    dist = np.array([-0.2664, -0.0386, 0.0, 0.0, 0.2384])
    rng = np.random.default_rng(0)
    x = rng.uniform([0, 0], [639, 479], (50, 2))
    ref = cv2.undistortPoints(x[:, None], K, dist, P=K)[:, 0]
    for kind, tol in (("discrete", 0.01), ("polynomial", 0.5)):
        m = radial_from_opencv(K, dist, image_size=(640, 480), kind=kind)
        assert m.fit_rms < tol / 2
        assert np.abs(m.rectify_points(x, 535.9) - ref).max() < tol
    back = opencv_from_radial(radial_from_opencv(K, dist, image_size=(640, 480), kind="discrete"))
    assert np.allclose(back.coeffs, dist, atol=0.02) and back.rms < 0.05


def test_radial_from_fisheye_matches_cv2_fisheye():
    K = np.array([[461.6, 0, 366.3], [0, 461.6, 249.1], [0, 0, 1]])
    D = np.array([-0.0125, 0.0578, -0.0850, 0.0436])
    m = radial_from_fisheye(K, D, image_size=(752, 480), kind="discrete")
    x = np.array([[10.0, 10.0], [700.0, 400.0], [366.0, 100.0]])
    ref = cv2.fisheye.undistortPoints(x[:, None], K, D, P=K)[:, 0]
    assert np.abs(m.rectify_points(x, 461.6) - ref).max() < 0.05


def test_radial_from_division_is_exact():
    m = radial_from_division((500, 500), 165.0, [-0.25], max_radius=500)
    cam = radial_camera("para-catadioptric")
    r = np.linspace(0, 500, 50)
    assert np.allclose(m.f(r), 165.0 - r**2 / (4 * 165.0))
    assert m.fit_rms == 0.0 and abs(m.principal_circle_radius - 2 * cam.focal) < 1e-9


def test_bad_input():
    K = np.eye(3)
    with pytest.raises(InputError, match="dist"):
        radial_from_opencv(K, [1.0, 2.0], max_radius=10)
    with pytest.raises(InputError, match="max_radius or image_size"):
        radial_from_opencv(K, [0, 0, 0, 0])
    with pytest.raises(InputError, match="skew"):
        radial_from_opencv([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], [0, 0, 0, 0], max_radius=1)
    with pytest.raises(InputError, match="Kannala"):
        radial_from_fisheye(K, [0, 0], max_radius=1)
    with pytest.raises(InputError, match="n_terms"):
        division_from_radial(_exact("8mm")[1], n_terms=0)


def test_degenerate_conversions():
    _, m = _exact("8mm")
    with pytest.raises(DegenerateError, match="fewer than 10 samples") as e:
        opencv_from_radial(m, max_angle=0.01)
    assert e.value.code is Reason.TOO_FEW
    # a k1 so negative that the radius decreases from the start: no range to fit
    with pytest.raises(DegenerateError, match="no increasing radius") as e:
        radial_from_opencv(np.diag([500.0, 500.0, 1.0]), [-1e9, 0, 0, 0], max_radius=300)
    assert e.value.code is Reason.IMPLAUSIBLE
