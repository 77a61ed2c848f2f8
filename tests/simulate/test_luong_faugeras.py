"""Tests of the Luong–Faugeras simulation protocol."""

import numpy as np
import pytest

from selfcal import InputError
from selfcal.linalg import homogeneous
from selfcal.simulate import (
    LF_IMAGE_SIZE,
    displacements,
    fundamental_from_motion,
    lf_intrinsics,
    multi_view,
    random_displacement,
    two_view,
)


def epipolar_residual(F, x1, x2):
    return np.abs(np.einsum("ni,ij,nj->n", homogeneous(x2), F, homogeneous(x1)))


def test_paper_camera():
    K = lf_intrinsics()
    assert (K.fx, K.fy, K.cx, K.cy, K.skew) == (640.125, 943.695, 246.096, 255.648, 0.0)
    # The paper's 43 degree horizontal field of view at 512 pixels.
    assert np.rad2deg(2 * np.arctan(256 / K.fx)) == pytest.approx(43.6, abs=0.5)


def test_two_view_noise_free_satisfies_F(rng):
    s = two_view(rng, n_points=80)
    assert s.x1.shape == (80, 2) and s.X.shape == (80, 3)
    assert epipolar_residual(s.F, s.x1, s.x2).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(s.F), 1.0)
    w, h = LF_IMAGE_SIZE
    assert np.all((s.x1 >= 0) & (s.x1 <= [w - 1, h - 1]))
    np.testing.assert_allclose(s.K.project(s.X @ s.R.T + s.t), s.x2_true, atol=1e-9)


def test_two_view_noise_and_outliers(rng):
    s = two_view(rng, n_points=400, noise=1.0, outliers=0.25)
    inl = ~s.outlier
    assert s.outlier.sum() == 100
    d = s.x1[inl] - s.x1_true[inl]
    assert np.std(d) == pytest.approx(1.0, rel=0.15)


def test_seeded_reproducible():
    a = two_view(np.random.default_rng(3), n_points=20, noise=0.5)
    b = two_view(np.random.default_rng(3), n_points=20, noise=0.5)
    np.testing.assert_array_equal(a.x2, b.x2)


@pytest.mark.parametrize("motion", ["translation", "rotation", "rotation-x", "rotation-y"])
def test_degenerate_motions(rng, motion):
    R, t = random_displacement(rng, motion=motion)
    if motion == "translation":
        np.testing.assert_allclose(R, np.eye(3))
        assert np.linalg.norm(t) > 0
    else:
        assert np.linalg.norm(t) == 0
        axis = {"rotation-x": 0, "rotation-y": 1}.get(motion)
        if axis is not None:
            w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
            assert abs(w[axis]) == pytest.approx(np.linalg.norm(w))
    s = two_view(rng, n_points=30, motion=motion)
    if motion != "translation":
        # pure rotation: the images are related by the infinite homography K R K^-1
        H = s.K.K @ s.R @ s.K.K_inv
        y = homogeneous(s.x1) @ H.T
        np.testing.assert_allclose(y[:, :2] / y[:, 2:], s.x2, atol=1e-8)


def test_planar_scene(rng):
    s = two_view(rng, n_points=50, planar=True)
    n = np.array([0.2, -0.3, 1.0]) / np.linalg.norm([0.2, -0.3, 1.0])
    np.testing.assert_allclose(s.X @ n, 5.0, atol=1e-9)


def test_fundamental_from_motion_matches_points(rng):
    s = two_view(rng, n_points=30)
    F = fundamental_from_motion(s.K.K, s.K.K, s.R, s.t)
    np.testing.assert_allclose(F, s.F)
    assert np.linalg.matrix_rank(F, tol=1e-9) == 2


def test_displacements_are_independent(rng):
    ds = displacements(rng, 3, n_points=40)
    assert len(ds) == 3
    assert not np.allclose(ds[0].R, ds[1].R)


def test_multi_view(rng):
    scene = multi_view(rng, n_views=6, n_points=150, noise=0.0)
    assert scene.observations.shape == (6, 150, 2)
    seen = np.isfinite(scene.observations[..., 0])
    assert np.all(seen.sum(axis=0) >= 2)
    for v in range(6):
        Xc = scene.points @ scene.rotations[v].T + scene.translations[v]
        x = scene.K.project(Xc)
        np.testing.assert_allclose(x[seen[v]], scene.observations[v][seen[v]], atol=1e-9)
    x1, x2 = scene.pair(0, 3)
    assert epipolar_residual(scene.fundamental(0, 3), x1, x2).max() < 1e-12


@pytest.mark.parametrize(
    "kwargs, msg",
    [({"n_points": 0}, "n_points"), ({"outliers": 1.5}, "outliers"), ({"motion": "spin"}, "motion")],
)
def test_bad_input(rng, kwargs, msg):
    with pytest.raises(InputError, match=msg):
        two_view(rng, **kwargs)
    with pytest.raises(InputError, match="n_views"):
        multi_view(rng, n_views=1)
