"""Tests of RadialModel: back-projection (forward and backward cones), projection, rectification."""

import cv2
import numpy as np
import pytest

from selfcal.distortion import RadialModel
from selfcal.errors import InputError
from selfcal.simulate import radial_camera, random_lines


def _true_model(name, kind="discrete"):
    """The simulator's camera as a RadialModel (exact samples of f, or the exact polynomial for para-cata)."""
    cam = radial_camera(name)
    if kind == "discrete":
        r = np.arange(0.0, np.floor(cam.max_radius) + 1)
        return cam, RadialModel.discrete(cam.centre, cam.f(r), step=1.0)
    return cam, RadialModel.polynomial(
        cam.centre, [cam.focal, 0.0, -1 / (4 * cam.focal)], max_radius=cam.max_radius
    )


def test_backprojection_beyond_180_degrees():
    cam, m = _true_model("para-catadioptric", "polynomial")
    assert abs(m.principal_circle_radius - 330.0) < 1e-9
    x = cam.centre + np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 329.0], [331.0, 0.0], [0.0, -480.0]])
    rays = m.backproject(x)
    assert np.allclose(rays, cam.backproject(x), atol=1e-12)
    assert rays[3, 2] < 0 and rays[4, 2] < 0 and rays[2, 2] > 0  # backward cones beyond the principal circle
    # the round trip holds on both sides of the principal circle
    assert np.allclose(m.project(rays), x, atol=1e-6)


@pytest.mark.parametrize("name", ["8mm", "3.5mm-fisheye", "hyper-catadioptric"])
def test_discrete_model_matches_camera(name):
    cam, m = _true_model(name)
    rng = np.random.default_rng(0)
    x = cam.centre + rng.uniform(-0.6, 0.6, (300, 2)) * cam.max_radius
    x = x[np.hypot(*(x - cam.centre).T) < m.max_radius]
    # linear interpolation of 1 px samples: rays agree to ~1e-5 rad
    assert np.abs(m.backproject(x) - cam.backproject(x)).max() < 2e-5
    assert np.allclose(m.project(cam.backproject(x)), x, atol=0.02)


def test_rectify_points_straightens_lines_and_rotated_view():
    cam, m = _true_model("para-catadioptric", "polynomial")
    s = random_lines(cam, 5, 60, rng=1)
    for clean in s.clean:
        # rotate the virtual pinhole towards the line so that all of it is in front
        d = cam.backproject(clean).mean(axis=0)
        z = d / np.linalg.norm(d)
        xax = np.cross([0.0, 1.0, 0.0], z)
        xax /= np.linalg.norm(xax)
        R = np.vstack([xax, np.cross(z, xax), z])
        y = m.rectify_points(clean, 300.0, rotation=R, principal_point=(500, 500))
        ok = np.all(np.isfinite(y), axis=1)
        assert ok.sum() >= 30
        yy = y[ok] - y[ok].mean(axis=0)
        assert np.linalg.svd(yy, compute_uv=False)[-1] / np.sqrt(ok.sum()) < 1e-6
    # without rotation, points behind the virtual camera are NaN (unseen)
    y = m.rectify_points(cam.centre + np.array([[400.0, 0.0], [10.0, 0.0]]))
    assert np.isnan(y[0]).all() and np.isfinite(y[1]).all()


def test_rectification_maps_agree_with_rectify_points_and_remap():
    cam, m = _true_model("3.5mm-fisheye")
    size = (400, 300)
    mx, my = m.rectification_maps(size, 200.0, principal_point=(200, 150))
    assert mx.shape == (300, 400) and mx.dtype == np.float32
    # a source pixel rectified lands where the map points back at it
    src = np.array([[mx[100, 250], my[100, 250]]], dtype=np.float64)
    assert np.allclose(m.rectify_points(src, 200.0, principal_point=(200, 150)), [[250, 100]], atol=1e-2)
    img = np.zeros((1000, 1000), np.uint8)
    cv2.circle(img, (int(cam.centre[0]), int(cam.centre[1])), 5, 255, -1)
    out = m.rectify_image(img, size, 200.0, principal_point=(200, 150))
    assert out.shape == (300, 400) and out[150, 200] == 255 and out[0, 0] == 0
    # beyond 180 degrees: a rotated virtual pinhole with a limited field of view
    _, mc = _true_model("para-catadioptric", "polynomial")
    R = cv2.Rodrigues(np.array([0.0, np.deg2rad(90), 0.0]))[0]
    mx, my = mc.rectification_maps((200, 200), rotation=R, fov=40)
    assert (mx >= 0).all()  # the view 90 degrees off-axis (70 to 110) is fully inside the image
    ray = R.T @ np.array([0.0, 0.0, 1.0])
    assert np.allclose([mx[100, 100], my[100, 100]], mc.project(ray[None] * 1.0)[0], atol=0.6)


def test_with_focal_and_samples():
    _, m = _true_model("8mm")
    m2 = m.with_focal(500.0)
    assert abs(m2.focal - 500.0) < 1e-9
    r, f = m2.samples(10.0)
    assert np.allclose(f, m.f(r) * 500.0 / m.focal)
    d = m.to_dict()
    assert d["kind"] == "discrete" and len(d["values"]) == m.values.size


def test_bad_input():
    with pytest.raises(InputError, match="exactly one"):
        RadialModel(centre=(0, 0))
    with pytest.raises(InputError, match="max_radius"):
        RadialModel(centre=(0, 0), coeffs=[1.0])
    with pytest.raises(InputError, match="NaN"):
        RadialModel.discrete((0, 0), [1.0, np.nan])
    with pytest.raises(InputError, match="positive"):
        RadialModel.discrete((0, 0), [-1.0, 1.0])
    m = RadialModel.discrete((0, 0), [1.0, 1.0, 1.0])
    with pytest.raises(InputError, match="NaN"):
        m.backproject([[np.nan, 0.0]])
    with pytest.raises(InputError, match="rotation"):
        m.rectify_points([[1.0, 1.0]], rotation=np.ones((3, 3)))
    with pytest.raises(InputError, match="not both"):
        m.rectification_maps((10, 10), 1.0, fov=50)


def test_rectification_round_trip_beyond_180_degrees():
    cam, m = _true_model("para-catadioptric", "polynomial")
    # pixels beyond the principal circle (backward cone, 90-115 degrees from the axis), around one direction
    a = np.linspace(-0.3, 0.3, 7)
    r = np.linspace(345.0, 470.0, 6)
    x = cam.centre + (r[:, None, None] * np.stack([np.cos(a), np.sin(a)], axis=-1)[None]).reshape(-1, 2)
    assert np.all(m.backproject(x)[:, 2] < 0)
    # a virtual pinhole turned 100 degrees towards them, 100 degrees field of view
    z = np.array([np.sin(np.deg2rad(100)), 0.0, np.cos(np.deg2rad(100))])
    R = np.vstack([np.cross([0.0, 1.0, 0.0], z), [0.0, 1.0, 0.0], z])
    size = (300, 300)
    g = 150 / np.tan(np.deg2rad(50))
    y = m.rectify_points(x, g, rotation=R, principal_point=(149.5, 149.5))
    assert np.all(np.isfinite(y)) and np.all((y > 0) & (y < 299))
    # back through the maps (project of the virtual rays): the original pixels, to interpolation accuracy
    mx, my = m.rectification_maps(size, fov=100.0, rotation=R)
    back = np.column_stack(
        [
            cv2.remap(mp, y[:, :1].astype(np.float32), y[:, 1:].astype(np.float32), cv2.INTER_LINEAR)
            for mp in (mx, my)
        ]
    ).reshape(-1, 2)
    assert np.abs(back - x).max() < 0.05
    # and through rays: virtual pixel -> ray -> camera pixel
    rays = np.column_stack([y - 149.5, np.full(len(y), g)]) @ R
    assert np.allclose(m.project(rays), x, atol=1e-6)
