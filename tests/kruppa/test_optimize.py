"""Least squares (section 3.3, corrected eq. 19): exact recovery from the paper's default guess, the three
models, noisy accuracy and covariance, weighting by F's covariance, bad input."""

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.errors import DegenerateError, InputError
from selfcal.kruppa import solve_optimize
from selfcal.reasons import Reason
from selfcal.simulate import displacements, lf_intrinsics
from selfcal.twoview import fundamental


@pytest.mark.parametrize("n", [3, 6])
def test_exact_recovery_from_the_default_guess(n, random_fundamentals):
    cam = lf_intrinsics()
    Fs = random_fundamentals(np.random.default_rng(n), cam, n)
    res = solve_optimize(Fs, image_size=(512, 512))
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-7, atol=1e-6)
    assert res.residual < 1e-10 and res.success


def test_exact_recovery_with_skew(rng, random_camera, random_fundamentals):
    cam = random_camera(rng)
    init = Intrinsics(cam.fx * 1.1, cam.fy * 0.9, cam.cx + 15, cam.cy - 10, 0.0)
    res = solve_optimize(random_fundamentals(rng, cam, 4), init=init, image_size=(512, 512))
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-7, atol=1e-6)
    assert res.parameter_names == ("alpha_u", "alpha_v", "u0", "v0", "theta")


def test_zero_skew_and_fixed_principal_point_models(rng, random_camera, random_fundamentals):
    cam = random_camera(rng, zero_skew=True)
    Fs = random_fundamentals(rng, cam, 2)
    res = solve_optimize(Fs, zero_skew=True, image_size=(512, 512), init=Intrinsics(800, 800, 256, 256))
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-7, atol=1e-6)
    assert res.parameter_names == ("alpha_u", "alpha_v", "u0", "v0")
    res = solve_optimize(Fs[:1], principal_point=(cam.cx, cam.cy), image_size=(512, 512))
    np.testing.assert_allclose(res.intrinsics.params, cam.params, rtol=1e-7, atol=1e-6)
    assert res.parameter_names == ("alpha_u", "alpha_v")


def _noisy_Fs(seed, n, noise):
    samples = displacements(np.random.default_rng(seed), n, noise=noise)
    return [fundamental(s.x1, s.x2, method="min-dist", robust=False) for s in samples]


def test_noisy_accuracy_and_covariance():
    # 6 displacements at 0.5 px: errors of a few percent, and the reported standard deviations of the
    # right order (within a factor of 10 of the actual error, which is one draw).
    fits = _noisy_Fs(7, 6, 0.5)
    res = solve_optimize([f.F for f in fits], image_size=(512, 512), zero_skew=True)
    true = lf_intrinsics().params[:4]
    err = np.abs(res.intrinsics.params[:4] - true)
    assert np.all(err / true < [0.03, 0.03, 0.08, 0.08])
    sd = np.sqrt(np.diag(res.covariance))
    assert np.all(sd > 0) and np.all(sd < 10 * np.maximum(err, 0.01 * true))


def test_weighting_by_the_covariance_of_F_is_not_worse():
    true = lf_intrinsics().params[:4]
    plain, weighted = [], []
    for seed in range(3):
        fits = _noisy_Fs(40 + seed, 5, 0.5)
        Fs = [f.F for f in fits]
        a = solve_optimize(Fs, image_size=(512, 512), zero_skew=True)
        b = solve_optimize(
            Fs, image_size=(512, 512), zero_skew=True, covariances=[f.covariance for f in fits]
        )
        plain.append(np.abs(a.intrinsics.params[:4] - true) / true)
        weighted.append(np.abs(b.intrinsics.params[:4] - true) / true)
        assert b.covariance is not None and np.all(np.linalg.eigvalsh(b.covariance) > 0)
    assert np.mean(weighted) < 1.5 * np.mean(plain)


def test_minimal_problem_without_covariance_has_none(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(3), lf_intrinsics(), 2)
    assert solve_optimize(Fs, zero_skew=True, image_size=(512, 512)).covariance is None


def test_too_few_displacements(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(3), lf_intrinsics(), 2)
    with pytest.raises(DegenerateError, match="needs at least 3") as e:
        solve_optimize(Fs)
    assert e.value.code is Reason.TOO_FEW


def test_bad_input(random_fundamentals):
    Fs = random_fundamentals(np.random.default_rng(3), lf_intrinsics(), 3)
    with pytest.raises(InputError, match="init must be an Intrinsics"):
        solve_optimize(Fs, init=np.eye(3))
    with pytest.raises(InputError, match="covariances"):
        solve_optimize(Fs, covariances=[np.eye(9)] * 2)
    with pytest.raises(InputError, match=r"shape \(9, 9\)"):
        solve_optimize(Fs, covariances=[np.eye(8)] * 3)
    with pytest.raises(InputError, match="principal_point"):
        solve_optimize(Fs, principal_point=(1.0, np.nan))
    with pytest.raises(InputError, match="image_size"):
        solve_optimize(Fs, image_size=(512, -1))
