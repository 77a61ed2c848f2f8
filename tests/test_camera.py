"""Tests of selfcal.camera.Intrinsics: K, paper parameters (eq. 3), Kruppa matrix (eq. 14) and back."""

import numpy as np
import pytest

from selfcal import DegenerateError, InputError, Intrinsics
from selfcal.reasons import Reason


def random_intrinsics(rng) -> Intrinsics:
    return Intrinsics(
        fx=rng.uniform(300, 2000),
        fy=rng.uniform(300, 2000),
        cx=rng.uniform(-50, 700),
        cy=rng.uniform(-50, 500),
        skew=rng.uniform(-20, 20),
    )


def test_K_layout():
    cam = Intrinsics(800, 780, 320, 240, 2.5)
    np.testing.assert_array_equal(cam.K, [[800, 2.5, 320], [0, 780, 240], [0, 0, 1]])
    np.testing.assert_allclose(cam.K @ cam.K_inv, np.eye(3), atol=1e-12)


def test_from_K_normalises_scale(rng):
    for _ in range(20):
        cam = random_intrinsics(rng)
        back = Intrinsics.from_K(cam.K * rng.uniform(0.1, 10))
        np.testing.assert_allclose(back.params, cam.params, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize(
    "K, msg",
    [
        (np.array([[800, 0, 320], [5, 780, 240], [0, 0, 1.0]]), "upper triangular"),
        (np.array([[800, 0, 320], [0, 780, 240], [0, 0, 0.0]]), r"K\[2, 2\]"),
        (np.array([[np.nan, 0, 320], [0, 780, 240], [0, 0, 1.0]]), "NaN"),
        (np.eye(2), "shape"),
        (np.array([[-800, 0, 320], [0, 780, 240], [0, 0, 1.0]]), "positive focal"),
    ],
)
def test_from_K_rejects(K, msg):
    with pytest.raises(InputError, match=msg):
        Intrinsics.from_K(K)


def test_constructor_rejects_non_finite():
    with pytest.raises(InputError, match="finite"):
        Intrinsics(np.inf, 1, 0, 0)
    with pytest.raises(InputError, match="non-zero"):
        Intrinsics(0, 1, 0, 0)


def test_paper_parameters_round_trip(rng):
    for _ in range(20):
        cam = random_intrinsics(rng)
        p = cam.to_paper()
        back = Intrinsics.from_paper(**p)
        np.testing.assert_allclose(back.params, cam.params, rtol=1e-10, atol=1e-8)


def test_paper_parameters_eq3():
    # Eq. (3) with theta = 80 degrees: K = [[a_u, -a_u cot(t), u0], [0, a_v / sin(t), v0], [0, 0, 1]].
    theta = np.deg2rad(80.0)
    cam = Intrinsics.from_paper(640.125, 943.695, 246.096, 255.648, theta)
    assert cam.skew == pytest.approx(-640.125 / np.tan(theta))
    assert cam.fy == pytest.approx(943.695 / np.sin(theta))
    assert cam.theta == pytest.approx(theta)
    assert Intrinsics(1, 1, 0, 0).theta == pytest.approx(np.pi / 2)
    with pytest.raises(InputError, match="theta"):
        Intrinsics.from_paper(1, 1, 0, 0, theta=0.0)


def test_kruppa_round_trip(rng):
    for _ in range(50):
        cam = random_intrinsics(rng)
        M = cam.kruppa
        assert M[2, 2] == pytest.approx(1.0)
        np.testing.assert_allclose(M, M.T)
        back = Intrinsics.from_kruppa(M * rng.uniform(0.01, 100))
        np.testing.assert_allclose(back.params, cam.params, rtol=1e-9, atol=1e-7)


def test_kruppa_zero_skew_orthogonality():
    # Eq. (15): with zero skew, (K13 K23 - K12 K33) = 0 for K = A A^T.
    M = Intrinsics(800, 700, 300, 200).kruppa
    assert M[0, 2] * M[1, 2] - M[0, 1] * M[2, 2] == pytest.approx(0.0, abs=1e-9)


def test_from_kruppa_not_positive_definite():
    with pytest.raises(DegenerateError, match="not positive definite") as exc:
        Intrinsics.from_kruppa(np.diag([1.0, -1.0, 1.0]))
    assert exc.value.code is Reason.IMPLAUSIBLE
    with pytest.raises(DegenerateError, match=r"M\[2, 2\] = 0") as exc:
        Intrinsics.from_kruppa(np.diag([1.0, 1.0, 0.0]))
    assert exc.value.code is Reason.IMPLAUSIBLE
    with pytest.raises(InputError, match="symmetric"):
        Intrinsics.from_kruppa(np.array([[1.0, 2, 0], [0, 1, 0], [0, 0, 1]]))


def test_project_and_normalize_are_inverse(rng):
    cam = random_intrinsics(rng)
    X = rng.uniform([-1, -1, 2], [1, 1, 5], size=(30, 3))
    x = cam.project(X)
    y = cam.normalize(x)
    np.testing.assert_allclose(y, X[:, :2] / X[:, 2:], atol=1e-12)


def test_relative_error():
    a = Intrinsics(1000, 1000, 500, 400)
    b = Intrinsics(1010, 990, 505, 400)
    e = b.relative_error(a)
    assert e["fx"] == pytest.approx(0.01) and e["fy"] == pytest.approx(0.01) and e["cy"] == 0
