"""The F estimators: 8-point, 7-point candidates, MIN-LIN (eq. 21), MIN-DIST (eq. 22), gold standard."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from selfcal.errors import DegenerateError, InputError
from selfcal.reasons import Reason
from selfcal.simulate import two_view
from selfcal.twoview import eight_point, epipolar_distances, refine_fundamental, sampson_distance, seven_point


def _align(F, F_true):
    """1 - |<F, F_true>| for unit-norm matrices: 0 when equal up to sign."""
    return 1.0 - abs(float((F * F_true).sum()))


def _held_out_rms(F, s):
    return float(np.sqrt(np.mean(epipolar_distances(F, s.x1_true, s.x2_true) ** 2)))


def test_eight_point_exact_on_noise_free_matches():
    for seed in range(3):
        s = two_view(seed, n_points=8 + 20 * seed)
        F = eight_point(s.x1, s.x2)
        assert _align(F, s.F) < 1e-12
        assert np.linalg.svd(F, compute_uv=False)[2] < 1e-14
        assert abs(np.linalg.norm(F) - 1) < 1e-12


def test_eight_point_agrees_with_opencv():
    s = two_view(4, n_points=100, noise=0.5)
    Fcv, _ = cv2.findFundamentalMat(s.x1, s.x2, cv2.FM_8POINT)
    assert _align(eight_point(s.x1, s.x2), Fcv / np.linalg.norm(Fcv)) < 1e-8


def test_seven_point_candidates_contain_the_truth():
    for seed in range(5):
        s = two_view(seed, n_points=7)
        Fs = seven_point(s.x1, s.x2)
        assert len(Fs) in (1, 3)
        assert min(_align(F, s.F) for F in Fs) < 1e-9
        for F in Fs:
            assert np.linalg.svd(F, compute_uv=False)[2] < 1e-12
            assert np.abs(sampson_distance(F, s.x1, s.x2)).max() < 1e-6
        # OpenCV's 7-point solver finds the same set.
        Fcv, _ = cv2.findFundamentalMat(s.x1, s.x2, cv2.FM_7POINT)
        cv_set = [M / np.linalg.norm(M) for M in Fcv.reshape(-1, 3, 3)]
        assert len(cv_set) == len(Fs)
        for F in Fs:
            assert min(_align(F, M) for M in cv_set) < 1e-6


@pytest.mark.parametrize("method", ["min-lin", "min-dist", "gold", "sampson"])
def test_refinement_exact_on_noise_free_matches(method):
    s = two_view(5, n_points=40)
    # Start from a perturbed truth: the refinement must walk back to it.
    F0 = s.F + 1e-4 * np.random.default_rng(0).normal(size=(3, 3)) * np.abs(s.F).max()
    U, S, Vt = np.linalg.svd(F0)
    F0 = U @ np.diag([S[0], S[1], 0]) @ Vt
    F = refine_fundamental(s.x1, s.x2, F0, method=method)
    assert _align(F, s.F) < 1e-10
    assert np.linalg.svd(F, compute_uv=False)[2] < 1e-14


def test_criteria_decrease_and_beat_the_linear_estimate():
    # Luong-Faugeras 4.1: the non-linear criteria are more precise than the linear 8-point estimate.
    errs = {m: [] for m in ("8point", "min-lin", "min-dist", "gold")}
    for seed in range(12):
        s = two_view(seed, n_points=30, noise=0.5)
        F8 = eight_point(s.x1, s.x2)
        errs["8point"].append(_held_out_rms(F8, s))
        for m in ("min-lin", "min-dist", "gold"):
            F = refine_fundamental(s.x1, s.x2, F8, method=m)
            errs[m].append(_held_out_rms(F, s))
            if m == "min-dist":
                d8, d = epipolar_distances(F8, s.x1, s.x2), epipolar_distances(F, s.x1, s.x2)
                assert (d**2).sum() <= (d8**2).sum() + 1e-9
            if m == "gold":  # its first-order proxy, the Sampson error, must not grow either
                assert (sampson_distance(F, s.x1, s.x2) ** 2).sum() <= (
                    sampson_distance(F8, s.x1, s.x2) ** 2
                ).sum()
    med = {m: float(np.median(v)) for m, v in errs.items()}
    assert med["min-dist"] < med["8point"] and med["gold"] < med["8point"]
    # Noise of 0.5 px on 30 matches: the epipolar error of noise-free points stays well below a pixel.
    assert med["gold"] < 0.5 and med["min-dist"] < 0.5


def test_bad_input_and_degenerate_points():
    s = two_view(6, n_points=20)
    with pytest.raises(InputError, match="at least 8"):
        eight_point(s.x1[:7], s.x2[:7])
    with pytest.raises(InputError, match="at least 7"):
        seven_point(s.x1[:6], s.x2[:6])
    with pytest.raises(InputError, match="NaN"):
        eight_point(np.r_[s.x1[:-1], [[np.nan, 0.0]]], s.x2)
    with pytest.raises(InputError, match="shape"):
        eight_point(s.x1[:, :1], s.x2)
    with pytest.raises(InputError, match="method"):
        refine_fundamental(s.x1, s.x2, s.F, method="bogus")
    with pytest.raises(InputError, match="rank 2"):
        refine_fundamental(s.x1, s.x2, np.eye(3)[:, [0, 0, 0]] * [1, 0, 0])
    line = np.c_[np.linspace(0, 500, 20), 2.0 * np.linspace(0, 500, 20) + 3.0]
    with pytest.raises(DegenerateError, match="collinear") as exc:
        eight_point(line, s.x2)
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY
    with pytest.raises(DegenerateError, match="coincide") as exc:
        eight_point(s.x1, np.full((20, 2), 100.0))
    assert exc.value.code is Reason.DEGENERATE_GEOMETRY
