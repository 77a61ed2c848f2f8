"""First-order covariances of F and H against Monte Carlo spreads of the estimates."""

from __future__ import annotations

import numpy as np
import pytest

from selfcal.errors import DegenerateError
from selfcal.reasons import Reason
from selfcal.simulate import two_view
from selfcal.twoview import (
    eight_point,
    fundamental_covariance,
    homography_covariance,
    homography_dlt,
    refine_fundamental,
    refine_homography,
)

N_TRIALS = 150


def _monte_carlo(s, estimate, rng, noise):
    est = []
    for _ in range(N_TRIALS):
        x1 = s.x1_true + rng.normal(scale=noise, size=s.x1_true.shape)
        x2 = s.x2_true + rng.normal(scale=noise, size=s.x2_true.shape)
        est.append(estimate(x1, x2))
    return np.array(est)


def _check(C, samples, M_true, rank):
    # Align signs with the truth, then compare spreads along the predicted principal directions.
    m = M_true.ravel() / np.linalg.norm(M_true)
    samples = samples * np.sign(samples @ m)[:, None]
    S = np.cov(samples.T)
    w, V = np.linalg.eigh(C)
    # Entries differ by orders of magnitude in pixels (H31 ~ 1e-5 H13): rank by a tight relative gap.
    assert np.sum(w > 1e-15 * w.max()) == rank
    assert abs(C @ m).max() < 1e-6 * np.abs(C).max()  # no variance along the fixed norm
    top = V[:, -3:]
    ratio = np.diag(top.T @ S @ top) / w[-3:]
    assert np.all((ratio > 0.6) & (ratio < 1.6)), ratio
    assert 0.6 < np.trace(S) / np.trace(C) < 1.6


def test_fundamental_covariance_matches_monte_carlo():
    rng = np.random.default_rng(2)
    s = two_view(rng, n_points=60, noise=0.5)
    C = fundamental_covariance(s.F, s.x1, s.x2, sigma=0.5)
    samples = _monte_carlo(
        s, lambda a, b: refine_fundamental(a, b, eight_point(a, b), method="sampson").ravel(), rng, 0.5
    )
    _check(C, samples, s.F, 7)
    # The default sigma is estimated from the residuals: close to the true 0.5 px.
    C_est = fundamental_covariance(refine_fundamental(s.x1, s.x2, s.F, method="sampson"), s.x1, s.x2)
    assert 0.5 < np.trace(C_est) / np.trace(C) < 2.0


def test_homography_covariance_matches_monte_carlo():
    rng = np.random.default_rng(3)
    s = two_view(rng, n_points=40, noise=0.5, planar=True)
    H_true = homography_dlt(s.x1_true, s.x2_true)
    C = homography_covariance(H_true, s.x1_true, s.x2_true, sigma=0.5)
    samples = _monte_carlo(s, lambda a, b: refine_homography(a, b, homography_dlt(a, b)).ravel(), rng, 0.5)
    _check(C, samples, H_true, 8)


def test_covariance_of_an_undetermined_f():
    # On a plane F is a 2-parameter family: no finite covariance.
    s = two_view(4, n_points=40, planar=True)
    with pytest.raises(DegenerateError, match="do not determine F") as exc:
        fundamental_covariance(eight_point(s.x1, s.x2), s.x1, s.x2, sigma=0.5)
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY
    with pytest.raises(DegenerateError, match="redundancy") as exc:
        homography_covariance(np.eye(3), s.x1[:4], s.x1[:4] + 1.0)
    assert exc.value.code is Reason.TOO_FEW
