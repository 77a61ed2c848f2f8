"""The rigidity constraints: Kruppa (epipole and SVD forms), Huang–Faugeras, Trivedi, orthogonality; the
equivalences of Appendices A and B, numerically."""

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.errors import DegenerateError, InputError
from selfcal.kruppa import (
    epipole_coefficients,
    huang_faugeras,
    kruppa_coefficients,
    kruppa_equations,
    kruppa_matrix,
    kruppa_quadrics,
    kruppa_vector,
    orthogonality,
    orthogonality_quadric,
    proportionality_error,
    svd_coefficients,
    trivedi,
)
from selfcal.kruppa.equations import MINORS
from selfcal.linalg import rotation_from_rotvec
from selfcal.reasons import Reason
from selfcal.simulate import fundamental_from_motion


def _unit(M):
    return M / np.linalg.norm(M)


@pytest.mark.parametrize("seed", range(5))
def test_true_kruppa_matrix_satisfies_both_forms(seed, random_camera, random_fundamentals):
    rng = np.random.default_rng(seed)
    cam = random_camera(rng)
    K = _unit(cam.kruppa)
    for F in random_fundamentals(rng, cam, 3):
        for form in ("svd", "epipole"):
            assert np.abs(kruppa_equations(F, K, form)).max() < 1e-10
        assert np.abs(proportionality_error(F, K)).max() < 1e-10


def test_wrong_kruppa_matrix_violates_both_forms(camera_and_Fs):
    cam, Fs = camera_and_Fs
    wrong = Intrinsics(cam.fx * 1.2, cam.fy, cam.cx + 20, cam.cy, cam.skew).kruppa
    for F in Fs:
        for form in ("svd", "epipole"):
            k, kp = kruppa_coefficients(F, wrong, form)
            # each minor relative to its two terms (pixel coefficients differ by orders of magnitude)
            rel = [
                abs(k[a] * kp[b] - kp[a] * k[b]) / (abs(k[a] * kp[b]) + abs(kp[a] * k[b])) for a, b in MINORS
            ]
            assert max(rel) > 1e-4  # the true K gives < 1e-10


def test_the_two_forms_span_the_same_equations(camera_and_Fs):
    # A change of parameter on the pencil of epipolar lines maps one form's minors to linear combinations
    # of the other's: stacked, the six quadrics have rank 3.
    _, Fs = camera_and_Fs
    iu = np.triu_indices(6)
    for F in Fs:
        Q = np.vstack(
            [kruppa_quadrics(F, "svd")[:, iu[0], iu[1]], kruppa_quadrics(F, "epipole")[:, iu[0], iu[1]]]
        )
        sv = np.linalg.svd(Q / np.linalg.norm(Q, axis=1, keepdims=True), compute_uv=False)
        assert sv[2] > 1e-3 and sv[3] < 1e-10


def test_quadrics_evaluate_the_equations(camera_and_Fs, rng):
    _, Fs = camera_and_Fs
    k = rng.normal(size=6)
    K = kruppa_matrix(k)
    for F in Fs:
        for form in ("svd", "epipole"):
            np.testing.assert_allclose(
                np.einsum("i,kij,j->k", k, kruppa_quadrics(F, form), k),
                kruppa_equations(F, K, form),
                atol=1e-14,
            )


def test_svd_form_works_with_the_epipole_at_infinity():
    cam = Intrinsics(700, 650, 250, 240, 5)
    R = rotation_from_rotvec([0.1, 0.3, -0.2])
    t = R @ np.array([1.0, 0.5, 0.0])  # the second centre -R^T t lies in the first focal plane
    F = fundamental_from_motion(cam, cam, R, t)
    assert np.abs(kruppa_equations(F, _unit(cam.kruppa), "svd")).max() < 1e-10
    with pytest.raises(DegenerateError, match="epipole is at infinity") as e:
        epipole_coefficients(F)
    assert e.value.code is Reason.DEGENERATE_GEOMETRY


def test_coefficients_are_linear_in_K_and_positive_outside(camera_and_Fs):
    cam, Fs = camera_and_Fs
    L1, L2 = svd_coefficients(Fs[0])
    k, kp = kruppa_coefficients(Fs[0], cam.kruppa)
    np.testing.assert_allclose(k, L1 @ kruppa_vector(cam.kruppa))
    np.testing.assert_allclose(kp, L2 @ kruppa_vector(cam.kruppa))
    assert k[0] > 0 and k[2] > 0 and kp[0] > 0 and kp[2] > 0


def test_proportionality_error_is_scale_free(camera_and_Fs):
    cam, Fs = camera_and_Fs
    wrong = Intrinsics(cam.fx * 1.1, cam.fy, cam.cx, cam.cy, cam.skew).kruppa
    e = proportionality_error(Fs[0], wrong)
    np.testing.assert_allclose(proportionality_error(-3.0 * Fs[0], 7.0 * wrong), e, atol=1e-14)
    assert np.linalg.norm(e) > 1e-6


def test_huang_faugeras_and_trivedi_vanish_for_the_true_camera(camera_and_Fs):
    cam, Fs = camera_and_Fs
    for F in Fs:
        assert abs(huang_faugeras(F, cam)) < 1e-12
        assert np.abs(trivedi(F, cam)).max() < 1e-12
    wrong = Intrinsics(cam.fx * 1.3, cam.fy, cam.cx, cam.cy)
    assert abs(huang_faugeras(Fs[0], wrong)) > 1e-4


def test_appendix_a_trivedi_sum_is_huang_faugeras(rng, random_camera):
    # Sum of T_ij = -(trace^2(S) - 2 trace(S^2)) = -2 f(E), for any rank-2 F and cameras (Appendix A says
    # "identical" up to this sign).
    for _ in range(5):
        U, _, Vt = np.linalg.svd(rng.normal(size=(3, 3)))
        F = U @ np.diag([1.0, rng.uniform(0.1, 1), 0.0]) @ Vt
        A, A2 = random_camera(rng), random_camera(rng)
        assert trivedi(F, A, A2).sum() == pytest.approx(-2.0 * huang_faugeras(F, A, A2), abs=1e-14)


def test_appendix_b_huang_faugeras_from_the_kruppa_equations(rng):
    # With F = diag(lambda, mu, 0) and delta_3 = <l1, l2>, delta_13 = -|l2|^2, delta_23 = -|l1|^2 from the rows
    # of A (resp. A'): f(E) = -1/2 (E3^2 + 4 lambda mu E1 E2) (the paper prints 2 lambda mu: expanding
    # f = 2 det X - trace(X)^2 / 2 with X = Lambda G Lambda G' gives 4), and (B3) holds.
    for _ in range(5):
        lam, mu = rng.uniform(0.2, 2.0, size=2)
        F = np.diag([lam, mu, 0.0])
        A, A2 = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))

        def deltas(M):
            l1, l2 = M[0], M[1]
            return l1 @ l2, -(l2 @ l2), -(l1 @ l1)

        d3, d13, d23 = deltas(A)
        e3, e13, e23 = deltas(A2)
        E1 = lam * d3 * e23 + mu * d13 * e3
        E2 = lam * d23 * e3 + mu * d3 * e13
        E3 = lam**2 * d23 * e23 - mu**2 * d13 * e13
        E = A2.T @ F @ A
        f = huang_faugeras(F, A, A2) * np.linalg.norm(E) ** 4  # undo the unit-norm scaling
        assert f == pytest.approx(-0.5 * (E3**2 + 4 * lam * mu * E1 * E2), rel=1e-9)
        assert lam * d23 * E1 - mu * d13 * E2 == pytest.approx(d3 * E3, rel=1e-9, abs=1e-12)


def test_orthogonality_constraint():
    assert orthogonality(Intrinsics(700, 650, 250, 240).kruppa) == pytest.approx(0.0, abs=1e-9)
    skewed = Intrinsics(700, 650, 250, 240, 30.0)
    assert abs(orthogonality(skewed.kruppa)) > 1e3
    k = kruppa_vector(skewed.kruppa)
    assert k @ orthogonality_quadric() @ k == pytest.approx(orthogonality(skewed.kruppa))


def test_kruppa_vector_round_trip(rng):
    k = rng.normal(size=6)
    np.testing.assert_array_equal(kruppa_vector(kruppa_matrix(k)), k)


@pytest.mark.parametrize(
    "F, error, match",
    [
        (np.zeros((3, 4)), InputError, "shape"),
        (np.full((3, 3), np.nan), InputError, "NaN"),
        (np.zeros((3, 3)), DegenerateError, "pure rotation"),
        (np.outer([1.0, 2, 3], [1.0, 0, 1]), InputError, "rank 1"),
    ],
)
def test_bad_fundamental_matrices(F, error, match):
    with pytest.raises(error, match=match) as e:
        svd_coefficients(F)
    if error is DegenerateError:
        assert e.value.code is Reason.DEGENERATE_GEOMETRY


def test_bad_kruppa_inputs():
    with pytest.raises(InputError, match="6 entries"):
        kruppa_matrix(np.zeros(5))
    with pytest.raises(InputError, match="form"):
        kruppa_equations(np.eye(3), np.eye(3), "polar")
