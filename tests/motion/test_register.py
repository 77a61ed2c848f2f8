"""Incremental registration (selfcal.motion.register_views): exact recovery, a noisy bound, a view that cannot
be placed, bad input. Correspondences only (fast)."""

import numpy as np
import pytest

from selfcal import DegenerateError, InputError
from selfcal.lens import distort_pixels
from selfcal.motion import register_views
from selfcal.simulate import multi_view


@pytest.fixture(scope="module")
def scene():
    return multi_view(3, n_views=6, n_points=150, noise=0.0, translation=(1.5, 3.0))


def _hide(scene, views):
    Rs, ts = scene.rotations.copy(), scene.translations.copy()
    Rs[views], ts[views] = np.nan, np.nan
    return Rs, ts


def test_exact_recovery(scene):
    Rs, ts = _hide(scene, [4, 5])
    X = scene.points.copy()
    X[::3] = np.nan  # some points unknown: triangulated from the registered views
    reg = register_views(scene.observations, scene.K, Rs, ts, X)
    assert sorted(reg.added) == [4, 5] and reg.failed == {}
    assert np.allclose(reg.rotations, scene.rotations, atol=1e-8)
    assert np.allclose(reg.translations, scene.translations, atol=1e-8)
    known = np.isfinite(reg.points).all(axis=1)
    assert known.sum() > 140
    assert np.allclose(reg.points[known], scene.points[known], atol=1e-6)


def test_noisy_bound_and_lens():
    s = multi_view(4, n_views=5, n_points=200, noise=0.5, translation=(1.5, 3.0))
    k = (-0.15, 0.03)
    obs = s.observations.copy()
    for v in range(len(obs)):
        ok = np.isfinite(obs[v]).all(axis=1)
        obs[v, ok] = distort_pixels(obs[v, ok], s.K, k)
    Rs, ts = _hide(s, [3, 4])
    reg = register_views(obs, s.K, Rs, ts, s.points, lens=k)
    assert sorted(reg.added) == [3, 4]
    for v in (3, 4):
        C, C_true = -reg.rotations[v].T @ reg.translations[v], -s.rotations[v].T @ s.translations[v]
        # 0.5 px noise at f ~ 1000 px on ~150 points: the centre within 2 % of the baseline to view 0
        assert np.linalg.norm(C - C_true) < 0.02 * np.linalg.norm(C_true)
        dR = reg.rotations[v] @ s.rotations[v].T
        assert np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))) < 0.3


def test_view_that_cannot_be_registered(scene):
    obs = scene.observations.copy()
    obs[5, 8:] = np.nan  # view 5 sees 8 points only
    Rs, ts = _hide(scene, [5])
    reg = register_views(obs, scene.K, Rs, ts, scene.points)
    assert reg.added == () and list(reg.failed) == [5] and "8 triangulated points" in reg.failed[5]
    assert np.isnan(reg.rotations[5]).all() and 5 not in reg.registered


def test_bad_input(scene):
    Rs, ts = _hide(scene, [5])
    with pytest.raises(InputError, match="shape"):
        register_views(scene.observations[..., 0], scene.K, Rs, ts, scene.points)
    with pytest.raises(InputError, match="rotations"):
        register_views(scene.observations, scene.K, Rs[:3], ts, scene.points)
    with pytest.raises(InputError, match="no view is registered"):
        register_views(scene.observations, scene.K, Rs * np.nan, ts, scene.points)
    with pytest.raises(DegenerateError, match="triangulated points") as exc:
        register_views(scene.observations, scene.K, Rs, ts, scene.points * np.nan)
    assert exc.value.code.name == "TOO_FEW"
