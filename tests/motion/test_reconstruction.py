import cv2
import numpy as np
import pytest

from selfcal.camera import Intrinsics
from selfcal.errors import DegenerateError, InputError
from selfcal.linalg import rotation_from_rotvec
from selfcal.motion import (
    aligned_error,
    incremental_poses,
    projection_matrices,
    triangulate,
    umeyama,
    write_ply,
)
from selfcal.reasons import Reason
from selfcal.simulate import multi_view


@pytest.fixture
def scene():
    return multi_view(3, n_views=4, n_points=80, translation=(1.5, 2.5))


def test_triangulate_exact_and_nan_where_unseen(scene):
    P = projection_matrices(scene.K, scene.rotations, scene.translations)
    assert P.shape == (4, 3, 4)
    obs = scene.observations_true.copy()
    obs[1:, 0] = np.nan  # point 0 seen once only
    X = triangulate(obs, P)
    assert np.all(np.isnan(X[0]))
    assert np.allclose(X[1:], scene.points[1:], atol=1e-6)


def test_triangulate_matches_opencv_two_views():
    s = multi_view(1, n_views=2, n_points=50, noise=0.5, translation=(1.5, 2.5))
    P = projection_matrices(s.K, s.rotations, s.translations)
    X = triangulate(s.observations, P)
    Xh = cv2.triangulatePoints(P[0], P[1], s.observations[0].T, s.observations[1].T)
    Xcv = (Xh[:3] / Xh[3]).T
    # Both are linear DLT; they agree up to the row weighting.
    assert np.median(np.linalg.norm(X - Xcv, axis=1)) < 0.01
    assert np.median(np.linalg.norm(X - s.points, axis=1)) < 0.1


def test_incremental_poses_recover_scene_up_to_scale(scene):
    R01 = scene.rotations[1]
    t01 = scene.translations[1]
    Rs, ts, X = incremental_poses(scene.observations_true, scene.K, (0, 1), R01, t01)
    s = 1.0 / np.linalg.norm(t01)
    assert np.allclose(Rs, scene.rotations, atol=1e-6)
    assert np.allclose(ts, scene.translations * s, atol=1e-6)
    ok = np.isfinite(X).all(axis=1)
    assert ok.sum() >= 70
    assert np.allclose(X[ok], scene.points[ok] * s, atol=1e-6)


def test_incremental_poses_disconnected_view(scene):
    obs = scene.observations_true.copy()
    obs[3] = np.nan
    obs[3, :3] = scene.observations_true[0, :3]
    with pytest.raises(DegenerateError, match="not connected") as e:
        incremental_poses(obs, scene.K, (0, 1), scene.rotations[1], scene.translations[1])
    assert e.value.code is Reason.NO_OVERLAP


def test_umeyama_recovers_similarity():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(30, 3))
    R = rotation_from_rotvec([0.3, -0.2, 1.0])
    Y = 2.5 * X @ R.T + np.array([1.0, 2.0, 3.0])
    S = umeyama(X, Y)
    assert np.isclose(S.scale, 2.5) and np.allclose(S.R, R) and np.allclose(S.apply(X), Y)
    mean, err, _ = aligned_error(X + rng.normal(scale=0.01, size=X.shape), Y)
    assert mean < 0.1 and err.shape == (30,)


def test_aligned_error_of_reconstruction(scene):
    # Table 10's measure on a noisy reconstruction: millimetre-level in a metre-level scene.
    rng = np.random.default_rng(1)
    P = projection_matrices(scene.K, scene.rotations, scene.translations)
    X = triangulate(scene.observations_true + rng.normal(scale=0.2, size=scene.observations.shape), P)
    mean, err, S = aligned_error(0.3 * X, scene.points)
    assert np.isclose(S.scale, 1 / 0.3, rtol=0.01)
    assert mean < 0.05


def test_umeyama_degenerate_and_bad_input():
    line = np.outer(np.arange(5.0), [1.0, 2.0, 3.0])
    with pytest.raises(DegenerateError, match="collinear") as e:
        umeyama(line, line)
    assert e.value.code is Reason.DEGENERATE_GEOMETRY
    with pytest.raises(InputError, match="same number"):
        umeyama(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(InputError):
        umeyama(np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(InputError, match="rotations must be"):
        projection_matrices(Intrinsics(1, 1, 0, 0), np.eye(3), np.zeros(3))
    with pytest.raises(InputError, match="observations"):
        triangulate(np.zeros((2, 5)), np.zeros((2, 3, 4)))


def test_write_ply(tmp_path, scene):
    path = tmp_path / "scene.ply"
    X = scene.points.copy()
    X[0] = np.nan
    write_ply(path, X, rotations=scene.rotations, translations=scene.translations)
    text = path.read_text().splitlines()
    n_vert = int(next(line for line in text if line.startswith("element vertex")).split()[-1])
    n_edge = int(next(line for line in text if line.startswith("element edge")).split()[-1])
    assert n_vert == (len(X) - 1) + 5 * 4 and n_edge == 8 * 4
    body = text[text.index("end_header") + 1 :]
    assert len(body) == n_vert + n_edge
    assert np.allclose(np.array([line.split()[:3] for line in body[:3]], float), X[1:4], rtol=1e-8)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
    with pytest.raises(InputError, match="colors"):
        write_ply(path, X, colors=np.zeros((2, 3)))
