"""Tests of the radially symmetric camera simulator (selfcal.simulate.radial)."""

import numpy as np
import pytest

from selfcal.errors import InputError
from selfcal.simulate import (
    plane_two_views,
    radial_camera,
    radial_cameras,
    random_lines,
    translation_tracks,
)


def test_ten_cameras_from_barrel_to_beyond_180():
    cams = radial_cameras()
    assert len(cams) == 10
    assert cams[0].principal_circle_radius is None
    assert cams[-1].theta_max > np.pi / 2
    assert abs(cams[-1].principal_circle_radius - 330.0) < 1e-9
    # f/f(0) at r = 300 decreases from the mild lens to the catadioptric one
    ratios = [
        float(c.f(np.array([300.0]))[0] / c.f(np.array([0.0]))[0]) for c in (cams[0], cams[4], cams[-1])
    ]
    assert ratios[0] > 0.98 > ratios[1] > ratios[2]


@pytest.mark.parametrize("cam", radial_cameras(), ids=lambda c: c.name)
def test_projection_round_trip_and_f(cam):
    th = np.linspace(0, cam.theta_max, 301)
    assert np.allclose(cam.theta(cam.radius(th)), th, atol=1e-12)
    rng = np.random.default_rng(3)
    x = cam.centre + rng.uniform(-1, 1, (200, 2)) * cam.max_radius / 1.5
    x = x[np.hypot(*(x - cam.centre).T) < cam.max_radius]
    assert np.allclose(cam.project(cam.backproject(x) * 3.0), x, atol=1e-9)
    # the paper's ray [x - c, f(r)] is parallel to the back-projected ray
    r = np.hypot(*(x - cam.centre).T)
    q = np.column_stack([x - cam.centre, cam.f(r)])
    q /= np.linalg.norm(q, axis=1)[:, None]
    assert np.allclose(q, cam.backproject(x), atol=1e-9)


def test_random_lines_are_line_images_with_noise_and_quantisation():
    s = random_lines("para-catadioptric", 6, 40, noise=2.0, quantize=True, rng=5)
    assert len(s.lines) == 6 and all(p.shape == (40, 2) for p in s.lines)
    for clean, n in zip(s.clean, s.planes, strict=True):
        assert np.abs(s.camera.backproject(clean) @ n).max() < 1e-12
        assert s.camera.visible(clean).all()
    assert all(np.all(p == np.round(p)) for p in s.lines)
    err = np.concatenate([a - b for a, b in zip(s.lines, s.clean, strict=True)])
    assert 1.5 < err.std() < 2.5
    # beyond 180 degrees: some line points lie outside the principal distortion circle
    r = np.hypot(*(np.concatenate(s.clean) - s.camera.centre).T)
    assert (r > s.camera.principal_circle_radius).any()
    again = random_lines("para-catadioptric", 6, 40, noise=2.0, quantize=True, rng=5)
    assert np.array_equal(again.lines[3], s.lines[3])


def test_translation_tracks_are_line_images():
    cam = radial_camera("3.5mm-fisheye")
    T = translation_tracks(cam, 25, 12, rng=2)
    assert T.shape == (12, 25, 2)
    for j in range(T.shape[1]):
        x = T[:, j][np.all(np.isfinite(T[:, j]), axis=1)]
        if len(x) < 3:
            continue
        rays = cam.backproject(x)
        assert np.linalg.svd(rays, compute_uv=False)[-1] < 1e-10


def test_plane_two_views_matches_and_render():
    s = plane_two_views("3.5mm-fisheye", render=True, grid_step=25, rng=4)
    cam = s.camera
    # both matches see the same plane point
    X1 = cam.backproject(s.x1)
    depth = s.dist / (X1 @ s.normal)
    X = X1 * depth[:, None]
    assert np.allclose(cam.project(X @ s.R.T + s.t), s.x2, atol=1e-8)
    img1, img2 = s.images
    assert img1.shape == (1000, 1000) and img1.dtype == np.uint8
    assert img1[500, 500] > 0 and img1[0, 0] == 0 and img2.std() > 20


def test_bad_input():
    with pytest.raises(InputError, match="unknown radial camera"):
        radial_camera("nope")
    with pytest.raises(InputError, match="n_points"):
        random_lines("8mm", 3, 2)
    with pytest.raises(InputError, match="direction"):
        translation_tracks("8mm", direction=[0, 0, 0])
