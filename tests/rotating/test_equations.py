"""selfcal.rotating.equations / angles / constant: the paper's equations at the truth, batched."""

from __future__ import annotations

import numpy as np
import pytest

from selfcal import DegenerateError, Intrinsics
from selfcal.rotating import pan_tilt_roll, rotation_from_pan_tilt_roll
from selfcal.rotating.constant import constant_diac
from selfcal.rotating.equations import (
    conditioner,
    orthogonality_error,
    principal_point_free,
    rotations_eq7,
    scale_factors,
)

T = conditioner((640, 480))


def _cond(K):
    return T @ K.K


def _setup(rng, n=3):
    Ks = [Intrinsics(900 + 50 * k, 880 + 40 * k, 325 + k, 236 - k) for k in range(n + 1)]
    R = [rotation_from_pan_tilt_roll(*rng.uniform(-10, 10, 3)) for _ in range(n)]
    Hn = np.array([_cond(Ks[k + 1]) @ R[k] @ np.linalg.inv(_cond(Ks[0])) for k in range(n)])
    pp = np.array([(_cond(K))[:2, 2] for K in Ks])
    return Ks, np.array(R), Hn, pp


def test_eqs_4_to_8_vanish_at_the_truth(rng):
    Ks, R, Hn, pp = _setup(rng)
    Hbar = principal_point_free(Hn, pp)
    a2, b2 = scale_factors(Hbar)
    assert np.allclose(np.sqrt(a2), [_cond(K)[0, 0] for K in Ks], rtol=1e-10)
    assert np.allclose(np.sqrt(b2), [_cond(K)[1, 1] for K in Ks], rtol=1e-10)
    Rk = rotations_eq7(Hbar, np.sqrt(a2), np.sqrt(b2))
    assert np.allclose(Rk, R, atol=1e-10)
    assert np.abs(orthogonality_error(Rk)).max() < 1e-10


def test_batched_candidates_match_single_evaluations(rng):
    _, _, Hn, pp = _setup(rng)
    cands = pp[None] + rng.normal(scale=0.02, size=(5, *pp.shape))
    a2, b2 = scale_factors(principal_point_free(Hn, cands))
    for i in range(5):
        a, b = scale_factors(principal_point_free(Hn, cands[i]))
        assert np.allclose(a2[i], a) and np.allclose(b2[i], b)
    # A wrong principal point makes eq. (8) positive.
    R = rotations_eq7(principal_point_free(Hn, cands[0]), np.sqrt(np.abs(a2[0])), np.sqrt(np.abs(b2[0])))
    assert (orthogonality_error(R) ** 2).sum() > 1e-8


def test_known_aspect_eq9_eq10(rng):
    K0, K1 = Intrinsics(1.1 * 1000, 1000, 330, 230), Intrinsics(1.1 * 1200, 1200, 330, 230)
    H = _cond(K1) @ rotation_from_pan_tilt_roll(7, -4, 1) @ np.linalg.inv(_cond(K0))
    a2, b2 = scale_factors(principal_point_free(H[None], np.array([_cond(K0)[:2, 2]] * 2)), aspect=1.1)
    assert np.allclose(np.sqrt(b2) / T[0, 0], [1000, 1200])
    assert np.allclose(a2 / b2, 1.21)


def test_pan_tilt_roll_round_trip(rng):
    for _ in range(5):
        a = rng.uniform(-40, 40, 3)
        assert np.allclose(pan_tilt_roll(rotation_from_pan_tilt_roll(*a)), a)
    stack = np.array([rotation_from_pan_tilt_roll(5, 0, 0), rotation_from_pan_tilt_roll(0, 5, 0)])
    assert np.allclose(pan_tilt_roll(stack), [[5, 0, 0], [0, 5, 0]])
    # Pan is about the camera's y axis: a point on the optical axis moves along x.
    assert abs(rotation_from_pan_tilt_roll(10, 0, 0)[0, 2]) > 0.1


def test_constant_diac_exact_and_one_axis(rng):
    K = Intrinsics(900, 880, 325, 236, skew=1.5)
    Hn = np.array(
        [
            _cond(K) @ rotation_from_pan_tilt_roll(*rng.uniform(-10, 10, 3)) @ np.linalg.inv(_cond(K))
            for _ in range(2)
        ]
    )
    est = constant_diac(Hn)
    assert np.allclose(np.linalg.inv(T) @ est.K, K.K, atol=1e-6)
    R1 = rotation_from_pan_tilt_roll(3, 4, 0)
    same_axis = np.array([_cond(K) @ R @ np.linalg.inv(_cond(K)) for R in (R1, R1 @ R1)])
    with pytest.raises(DegenerateError, match="one axis"):
        constant_diac(same_axis)
