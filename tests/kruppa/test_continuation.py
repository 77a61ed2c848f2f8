"""Continuation (section 3.2): exact recovery, noisy accuracy against the paper's Table 3, voting, and the
no-admissible-root case."""

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.errors import DegenerateError
from selfcal.kruppa import relative_distance, solve_continuation
from selfcal.linalg import rotation_from_rotvec, skew_matrix
from selfcal.reasons import Reason
from selfcal.simulate import displacements, lf_intrinsics
from selfcal.twoview import fundamental


@pytest.mark.parametrize("seed", range(3))
def test_exact_recovery_with_skew_and_offcentre_principal_point(seed, random_camera, random_fundamentals):
    rng = np.random.default_rng(seed)
    cam = random_camera(rng)
    res = solve_continuation(random_fundamentals(rng, cam, 3), image_size=(512, 512), rng=seed)
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-7, atol=1e-6)
    assert len(res.winners) == 6  # every system voted for the true root
    assert max(c.score for c in res.candidates) == 5
    assert np.abs(res.covariance).max() < 1e-8


def test_zero_skew_needs_only_two_displacements(rng, random_camera, random_fundamentals):
    cam = random_camera(rng, zero_skew=True)
    res = solve_continuation(random_fundamentals(rng, cam, 2), zero_skew=True, image_size=(512, 512))
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-7, atol=1e-6)
    assert res.intrinsics.skew == 0.0
    assert len(res.systems) == 1 and res.covariance is None  # one system: nothing to vote or average


def test_zero_skew_three_displacements_uses_fifteen_systems(rng, random_camera, random_fundamentals):
    cam = random_camera(rng, zero_skew=True)
    res = solve_continuation(random_fundamentals(rng, cam, 3), zero_skew=True, image_size=(512, 512))
    assert len(res.systems) == 15
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-7, atol=1e-6)


def test_works_without_image_size(rng, random_camera, random_fundamentals):
    cam = random_camera(rng)
    res = solve_continuation(random_fundamentals(rng, cam, 3))
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-6, atol=1e-5)


def test_noisy_accuracy_within_the_papers_table_3():
    # Paper, Table 3, continuation at 0.2 px: mean errors 5, 6, 3, 3 % on alpha_u, alpha_v, u0, v0.
    true = lf_intrinsics().params[:4]
    errs = []
    for seed in range(10):
        samples = displacements(np.random.default_rng(500 + seed), 3, noise=0.2)
        Fs = [fundamental(s.x1, s.x2, method="min-dist", robust=False).F for s in samples]
        errs.append(np.abs(solve_continuation(Fs, image_size=(512, 512)).intrinsics.params[:4] - true) / true)
    assert np.all(np.mean(errs, axis=0) < np.array([0.05, 0.06, 0.03, 0.03]))


def test_relative_distance():
    assert relative_distance([1.0, 2.0, 0.0], [1.0, 4.0, 0.0]) == pytest.approx(0.5)
    assert relative_distance([1.0, -1.0], [1.0, 1.0]) == pytest.approx(2.0)


def test_too_few_displacements(rng, random_fundamentals):
    Fs = random_fundamentals(rng, lf_intrinsics(), 2)
    with pytest.raises(DegenerateError, match="needs 3") as e:
        solve_continuation(Fs)
    assert e.value.code is Reason.TOO_FEW
    with pytest.raises(DegenerateError, match="needs 2 with zero skew") as e:
        solve_continuation(Fs[:1], zero_skew=True)
    assert e.value.code is Reason.TOO_FEW


def test_no_admissible_root_is_said():
    # "Displacements" from the Lorentz group SO(2,1), which preserves x^2 + y^2 - z^2 instead of the absolute
    # conic: the Kruppa equations hold for the indefinite A diag(1, 1, -1) A^T, and for this draw no real
    # root of any system is positive definite.
    A = Intrinsics(700, 650, 250, 240).K
    Ai = np.linalg.inv(A)
    rng = np.random.default_rng(5)
    Fs = []
    for _ in range(3):
        tx = skew_matrix(rng.normal(size=3))
        phi = rng.uniform(0.2, 0.6)
        boost = np.array([[np.cosh(phi), 0, np.sinh(phi)], [0, 1, 0], [np.sinh(phi), 0, np.cosh(phi)]])
        L = (
            rotation_from_rotvec([0, 0, rng.uniform(0, 6)])
            @ boost
            @ rotation_from_rotvec([0, 0, rng.uniform(0, 6)])
        )
        Fs.append(Ai.T @ tx @ L @ Ai)
    with pytest.raises(DegenerateError, match="no admissible root") as e:
        solve_continuation(Fs, image_size=(512, 512))
    assert e.value.code is Reason.NO_ADMISSIBLE_ROOT
