"""Tests of self-calibration without lines: point tracks under pure translation, a plane seen twice."""

import numpy as np
import pytest

from selfcal.distortion import from_plane, from_tracks
from selfcal.errors import DegenerateError, InputError
from selfcal.reasons import Reason
from selfcal.simulate import RadialCamera, plane_two_views, radial_camera, random_lines, translation_tracks


def _f_error(cam, m, pts):
    r = np.hypot(*(pts - cam.centre).T)
    r = np.linspace(r.min(), r.max(), 200)
    ft, fm = cam.f(r), m.f(r)
    k = (ft @ fm) / (fm @ fm)
    return np.abs(k * fm - ft).max() / np.abs(ft).max()


def test_tracks_noise_free_recovery():
    cam = radial_camera("3.5mm-fisheye")
    T = translation_tracks(cam, 25, 12, step=0.15, rng=0)
    m = from_tracks(T, model="polynomial", image_size=(1000, 1000))
    # 25 short tracks sharing one vanishing point, and a degree-6 polynomial that only approximates the
    # equidistant f: the noise-free centre is determined to a few tenths of a pixel (0.36 px here)
    assert np.hypot(*(m.centre - cam.centre)) < 0.5
    assert _f_error(cam, m, T[np.isfinite(T)].reshape(-1, 2)) < 2e-3


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 12, not met: from_tracks at 0.5 px puts the centre 37 px off (measured 2026-12-18; bound 10 px)",
)
def test_tracks_noisy_rectification_straightens_lines():
    cam = radial_camera("3.5mm-fisheye")
    T = translation_tracks(cam, 60, 30, step=0.2, noise=0.5, rng=1)
    m = from_tracks(T, image_size=(1000, 1000))
    held = random_lines(cam, 8, 60, rng=9).clean
    held = [p[np.hypot(*(p - cam.centre).T) < 400] for p in held]
    held = [p for p in held if len(p) > 10]

    def rms(lines):
        d = []
        for p in lines:
            q = p - p.mean(axis=0)
            d.append(q @ np.linalg.svd(q, full_matrices=False)[2][-1])
        return np.sqrt(np.mean(np.concatenate(d) ** 2))

    assert np.hypot(*(m.centre - cam.centre)) < 10
    rect = [m.rectify_points(p) for p in held]
    assert rms(rect) < 0.05 * rms(held)


@pytest.mark.slow
def test_plane_matches_sparse_hough_variant():
    s = plane_two_views("3.5mm-fisheye", rotation_deg=15, translation=0.5, grid_step=8, rng=1)
    m = from_plane(matches=(s.x1, s.x2), image_size=(1000, 1000), model="polynomial", grid_step=30.0)
    assert np.hypot(*(m.centre - s.camera.centre)) < 15
    assert _f_error(s.camera, m, s.x2) < 0.1
    assert m.source.startswith("plane (sparse)")


@pytest.mark.slow
def test_plane_images_dense_flow():
    s = plane_two_views("3.5mm-fisheye", rotation_deg=10, translation=0.3, render=True, rng=1)
    m = from_plane(*s.images, model="polynomial")
    assert np.hypot(*(m.centre - s.camera.centre)) < 5


def test_bad_input():
    with pytest.raises(InputError, match="shape"):
        from_tracks(np.zeros((3, 4)))
    with pytest.raises(InputError, match="tracks have"):
        from_tracks(np.full((5, 10, 2), np.nan))
    with pytest.raises(InputError, match="matches"):
        from_plane()
    with pytest.raises(InputError, match="image_size or centre"):
        from_plane(matches=(np.zeros((40, 2)), np.ones((40, 2))))
    with pytest.raises(InputError, match="method"):
        from_plane(matches=(np.zeros((40, 2)), np.ones((40, 2))), method="magic")
    with pytest.raises(InputError, match="uint8"):
        from_plane(np.zeros((50, 50)), np.zeros((50, 50)))


def test_degenerate_cases():
    blank = np.zeros((64, 64), np.uint8)
    with pytest.raises(DegenerateError, match="interest points") as e:
        from_plane(blank, blank, method="sparse")
    assert e.value.code is Reason.TOO_FEW
    with pytest.raises(DegenerateError, match="too little texture") as e:
        from_plane(blank, blank, method="dense")
    assert e.value.code is Reason.TOO_FEW
    # pure translation of a pinhole camera: straight tracks, no distortion to locate the centre with
    pin = RadialCamera("pinhole", "pinhole", 800.0, (), (500.0, 500.0), np.deg2rad(50))
    T = translation_tracks(pin, 25, 12, step=0.15, rng=0)
    with pytest.raises(DegenerateError, match="do not determine cx") as e:
        from_tracks(T, model="polynomial", image_size=(1000, 1000))
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and e.value.parameters == ("cx", "cy")
