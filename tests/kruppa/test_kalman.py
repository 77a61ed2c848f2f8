"""The iterated extended Kalman filter (section 3.3): convergence, incremental updates, uncertainty, bad input."""

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.errors import DegenerateError, InputError
from selfcal.kruppa import KruppaFilter
from selfcal.reasons import Reason
from selfcal.simulate import displacements, lf_intrinsics
from selfcal.twoview import fundamental


def test_converges_from_a_rough_guess_on_exact_data(random_fundamentals):
    true = lf_intrinsics()
    kf = KruppaFilter(Intrinsics(720, 850, 230, 270), image_size=(512, 512), fundamental_std=1e-6)
    for F in random_fundamentals(np.random.default_rng(2), true, 8):
        assert kf.update(F) is kf
    np.testing.assert_allclose(kf.intrinsics.params[:4], true.params[:4], rtol=1e-3)
    assert kf.n_updates == 8 and kf.intrinsics.skew == 0.0


def test_uncertainty_shrinks_and_noisy_estimate_improves():
    true = lf_intrinsics().params[:4]
    init = Intrinsics(700, 880, 230, 270)
    kf = KruppaFilter(init, image_size=(512, 512))
    sd0 = np.sqrt(np.diag(kf.covariance))
    for s in displacements(np.random.default_rng(9), 6, noise=0.2):
        fit = fundamental(s.x1, s.x2, method="min-dist", robust=False)
        kf.update(fit.F, fit.covariance)
    sd = np.sqrt(np.diag(kf.covariance))
    assert np.all(sd < 0.5 * sd0)
    err0 = np.abs(init.params[:4] - true) / true
    err = np.abs(kf.intrinsics.params[:4] - true) / true
    assert np.mean(err) < 0.5 * np.mean(err0)


def test_bad_input():
    with pytest.raises(InputError, match="init"):
        KruppaFilter(np.eye(3))
    with pytest.raises(InputError, match="positive definite"):
        KruppaFilter(lf_intrinsics(), -np.eye(4))
    kf = KruppaFilter(lf_intrinsics())
    with pytest.raises(InputError, match="shape"):
        kf.update(np.eye(2))
    with pytest.raises(DegenerateError, match="pure rotation") as e:
        kf.update(np.zeros((3, 3)))
    assert e.value.code is Reason.DEGENERATE_GEOMETRY
