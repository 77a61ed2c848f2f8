"""The H estimators: normalised DLT and its Sampson / gold refinement, against the truth and OpenCV."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal.errors import DegenerateError, InputError
from selfcal.reasons import Reason
from selfcal.simulate import two_view
from selfcal.twoview import homography_dlt, refine_homography, sampson_homography_error, transfer_errors


def _true_h(s):
    """The plane-induced homography from noise-free matches (exact data: DLT is exact)."""
    return homography_dlt(s.x1_true, s.x2_true)


def _held_out(H, s):
    return float(np.sqrt(np.mean(transfer_errors(H, s.x1_true, s.x2_true) ** 2)))


def _align(A, B):
    return 1.0 - abs(float((A * B).sum()) / (np.linalg.norm(A) * np.linalg.norm(B)))


def test_dlt_exact_on_a_rotation():
    s = two_view(1, n_points=4, motion="rotation")
    H_true = s.K.K @ s.R @ s.K.K_inv
    assert _align(homography_dlt(s.x1, s.x2), H_true) < 1e-12
    s = two_view(2, n_points=50, planar=True)
    assert transfer_errors(homography_dlt(s.x1, s.x2), s.x1, s.x2).max() < 1e-8


@pytest.mark.parametrize("method", ["sampson", "gold"])
def test_refinement_exact_and_accurate(method):
    s = two_view(3, n_points=40, motion="rotation")
    H_true = s.K.K @ s.R @ s.K.K_inv
    H0 = H_true * (1 + 1e-4 * np.random.default_rng(1).normal(size=(3, 3)))
    assert _align(refine_homography(s.x1, s.x2, H0, method=method), H_true) < 1e-12
    errs, errs_dlt = [], []
    for seed in range(8):
        s = two_view(seed, n_points=40, noise=0.5, planar=True)
        H0 = homography_dlt(s.x1, s.x2)
        H = refine_homography(s.x1, s.x2, H0, method=method)
        errs.append(_held_out(H, s))
        errs_dlt.append(_held_out(H0, s))
        e0 = (sampson_homography_error(H0, s.x1, s.x2) ** 2).sum()
        assert (sampson_homography_error(H, s.x1, s.x2) ** 2).sum() <= e0 * (1 + 1e-9)
    # 0.5 px noise, 40 matches: transfer error of noise-free points a fraction of a pixel.
    assert np.median(errs) < 0.4
    assert np.median(errs) <= np.median(errs_dlt) * 1.05


def test_refinement_matches_opencv_least_squares():
    s = two_view(9, n_points=200, noise=0.5, planar=True)
    H = refine_homography(s.x1, s.x2, homography_dlt(s.x1, s.x2))
    Hcv, _ = cv2.findHomography(s.x1, s.x2, 0)
    # Both near the truth; ours minimises the (symmetric) Sampson error, OpenCV the forward transfer error.
    assert _held_out(H, s) < 1.1 * _held_out(Hcv, s)
    assert transfer_errors(H, s.x1, s.x2).mean() < 1.0


def test_sampson_error_is_first_order_reprojection_error():
    # x2 = H x1 + d: the optimal correction splits d between the images, so the error is |d| / sqrt(2)
    # for a similarity-like H close to the identity.
    x1 = np.random.default_rng(0).uniform(0, 100, (10, 2))
    x2 = x1 + [0.3, -0.4]
    np.testing.assert_allclose(sampson_homography_error(np.eye(3), x1, x2), 0.5 / np.sqrt(2), rtol=1e-12)


def test_bad_input_and_degenerate_points():
    s = two_view(4, n_points=10, planar=True)
    with pytest.raises(InputError, match="at least 4"):
        homography_dlt(s.x1[:3], s.x2[:3])
    with pytest.raises(InputError, match="NaN"):
        homography_dlt(np.r_[s.x1[:-1], [[np.inf, 0.0]]], s.x2)
    with pytest.raises(InputError, match="same number"):
        homography_dlt(s.x1, s.x2[:-1])
    with pytest.raises(InputError, match="non-singular"):
        refine_homography(s.x1, s.x2, np.zeros((3, 3)) + np.diag([1.0, 1.0, 0.0]))
    with pytest.raises(InputError, match="method"):
        refine_homography(s.x1, s.x2, np.eye(3), method="lm")
    line = np.c_[np.arange(10.0), np.arange(10.0)]
    with pytest.raises(DegenerateError, match="collinear") as exc:
        homography_dlt(line, s.x2)
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY
    with pytest.raises(DegenerateError, match="coincide") as exc:
        homography_dlt(s.x1, np.ones((10, 2)))
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY
