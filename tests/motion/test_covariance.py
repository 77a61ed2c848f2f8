"""The cluster-robust (per-view sandwich) covariance of selfcal.motion._covariance."""

import numpy as np
import pytest
import scipy.sparse as sp

from selfcal.motion._covariance import cluster_covariance, reduced_normal_matrix


def _problem(rng, n_cams=6, n_points=15, per_view=10):
    """A sparse least-squares Jacobian shaped as a bundle adjustment's: 4 shared columns, then 3 point
    columns per point (last); each view's rows see the shared columns and the points it observes."""
    rows, cols, vals, cluster = [], [], [], []
    r = 0
    for v in range(n_cams):
        for p in rng.choice(n_points, per_view, replace=False):
            for _ in range(2):
                for c in range(4):
                    rows.append(r), cols.append(c), vals.append(rng.normal())
                for c in range(3):
                    rows.append(r), cols.append(4 + 3 * p + c), vals.append(rng.normal())
                cluster.append(v)
                r += 1
    J = sp.csr_matrix((vals, (rows, cols)), shape=(r, 4 + 3 * n_points))
    return J, np.array(cluster)


def test_points_eliminated_as_the_dense_sandwich():
    rng = np.random.default_rng(0)
    J, cluster = _problem(rng)
    res = rng.normal(size=J.shape[0])
    C = cluster_covariance(J, res, cluster, n_points=15)
    Jd = J.toarray()
    H_inv = np.linalg.inv(Jd.T @ Jd)
    G = np.stack([Jd[cluster == v].T @ res[cluster == v] for v in range(6)], axis=1)
    m, n = Jd.shape
    c = 6 / 5 * (m - 1) / (m - n)
    dense = c * H_inv @ G @ G.T @ H_inv
    np.testing.assert_allclose(C, dense[:4, :4], rtol=1e-8, atol=1e-12)
    # and the reduced normal matrix is the inverse of the marginal covariance
    np.testing.assert_allclose(np.linalg.inv(reduced_normal_matrix(J, 15)), H_inv[:4, :4], rtol=1e-8)


def test_agrees_with_the_model_covariance_where_the_model_holds():
    rng = np.random.default_rng(1)
    J, cluster = _problem(rng, n_cams=40, n_points=60, per_view=20)
    H_inv = np.linalg.inv((J.T @ J).toarray())[:4, :4]
    ratios = []
    for _ in range(20):
        # residuals of a correct model: the noise projected off the Jacobian's columns
        e = rng.normal(size=J.shape[0])
        beta = np.linalg.lstsq(J.toarray(), e, rcond=None)[0]
        ratios.append(np.diag(cluster_covariance(J, e - J @ beta, cluster, n_points=60)) / np.diag(H_inv))
    ratio = np.sqrt(np.mean(ratios, axis=0))
    assert np.all(np.abs(ratio - 1) < 0.15), ratio


def test_grows_with_a_misfit_shared_by_the_views_residuals():
    rng = np.random.default_rng(2)
    J, cluster = _problem(rng, n_cams=12, n_points=30, per_view=15)
    Jd = J.toarray()
    e = rng.normal(size=J.shape[0])
    # each view's residuals share a component along the first shared column (a bias of its own)
    e += 3.0 * rng.normal(size=12)[cluster] * Jd[:, 0] / np.abs(Jd[:, 0]).mean()
    r = e - Jd @ np.linalg.lstsq(Jd, e, rcond=None)[0]
    model = np.sum(r**2) / (J.shape[0] - J.shape[1]) * np.linalg.inv(Jd.T @ Jd)[0, 0]
    assert cluster_covariance(J, r, cluster, n_points=30)[0, 0] > 3 * model


def test_bad_covariance_option_is_an_input_error():
    from selfcal import InputError, Intrinsics
    from selfcal.motion import bundle_adjust
    from selfcal.simulate import multi_view

    s = multi_view(0, n_views=3, n_points=30)
    with pytest.raises(InputError, match="covariance must be 'model' or 'cluster'"):
        bundle_adjust(
            s.observations, Intrinsics(500, 500, 250, 250), s.rotations, s.translations, s.points,
            covariance="jackknife",
        )  # fmt: skip
