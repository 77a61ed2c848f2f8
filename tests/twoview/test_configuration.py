"""Model selection (GRIC, F against H) and the rotation test of a homography."""

from __future__ import annotations

import numpy as np
import pytest

from selfcal import records
from selfcal.simulate import two_view
from selfcal.twoview import (
    Configuration,
    configuration,
    eight_point,
    gric,
    homography_dlt,
    is_rotation_homography,
    refine_fundamental,
    refine_homography,
    select_model,
)


def test_gric_formula():
    e2 = np.array([0.0, 1.0, 100.0])  # the last is capped at 2 (r - d) = 2 for F
    expected = (0 + 1 + 2) + 3 * 3 * np.log(4) + 7 * np.log(12)
    assert gric(e2, 1.0, d=3, k=7) == pytest.approx(expected)
    assert gric(e2 * 4, 2.0, d=3, k=7) == pytest.approx(expected)  # scale invariance in sigma


def test_rotation_homography_test():
    s = two_view(0, n_points=10, motion="rotation")
    K = s.K.K
    ok, spread = is_rotation_homography(K @ s.R @ np.linalg.inv(K))
    assert ok and spread < 1e-12
    n = np.array([0.1, -0.2, 1.0])
    plane = K @ (s.R + np.outer([0.4, 0.1, 0.3], n) / 5.0) @ np.linalg.inv(K)
    assert not is_rotation_homography(plane)[0]
    # An elation (plane under translation parallel to it): unit eigenvalues, but not a rotation.
    elation = K @ (np.eye(3) + np.outer([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]) * 0.2) @ np.linalg.inv(K)
    assert not is_rotation_homography(elation)[0]
    assert not is_rotation_homography(np.diag([1.0, 1.0, 0.0]))[0]


def _fits(s):
    F = refine_fundamental(s.x1, s.x2, eight_point(s.x1, s.x2), method="sampson")
    H = refine_homography(s.x1, s.x2, homography_dlt(s.x1, s.x2))
    return F, H


@pytest.mark.parametrize(
    "kwargs, expected",
    [
        (dict(), Configuration.GENERAL),
        (dict(motion="translation"), Configuration.GENERAL),
        (dict(motion="rotation"), Configuration.PANORAMIC),
        (dict(motion="rotation-y"), Configuration.PANORAMIC),
        (dict(planar=True), Configuration.PLANAR),
    ],
)
def test_select_model(kwargs, expected):
    homography_like = {Configuration.PLANAR, Configuration.PANORAMIC}
    hits = 0
    for seed in range(5):
        s = two_view(seed, n_points=150, noise=0.5, **kwargs)
        F, H = _fits(s)
        sel = select_model(s.x1, s.x2, F, H, threshold=1.0)
        hits += sel.configuration is expected
        # F against H is decided every time ...
        assert (sel.configuration in homography_like) == (expected in homography_like)
        assert np.isfinite(sel.gric_f) and np.isfinite(sel.gric_h)
    # ... rotation against plane can be ambiguous: a plane under a translation nearly parallel to it
    # induces a homography whose eigenvalues are nearly those of a rotation (seen here once in five).
    assert hits >= (4 if expected is Configuration.PLANAR else 5)


def test_no_motion_is_degenerate():
    rng = np.random.default_rng(1)
    x1 = rng.uniform(0, 500, (100, 2))
    x2 = x1 + rng.normal(scale=0.3, size=x1.shape)
    F, H = refine_fundamental(x1, x2, eight_point(x1, x2)), homography_dlt(x1, x2)
    assert select_model(x1, x2, F, H, threshold=1.0).configuration is Configuration.DEGENERATE


def test_without_a_homography_the_views_are_general():
    s = two_view(3, n_points=50)
    sel = select_model(s.x1, s.x2, eight_point(s.x1, s.x2), None, threshold=1.0)
    assert sel.configuration is Configuration.GENERAL and sel.gric_h == np.inf


def test_configuration_is_the_records_enum():
    """One meaning of "configuration": twoview re-exports the enum of the leaf module selfcal.records."""
    assert Configuration is records.Configuration is configuration.Configuration
