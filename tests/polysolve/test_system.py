"""QuadraticSystem: evaluation and Jacobian of the coefficient-tensor representation; bad input."""

import numpy as np
import pytest

from selfcal.errors import InputError
from selfcal.polysolve import QuadraticSystem, as_coefficients


def _random_affine(rng, n):
    return rng.normal(size=(n, n, n)), rng.normal(size=(n, n)), rng.normal(size=n)


def test_from_affine_evaluates_the_polynomials(rng):
    A, b, c = _random_affine(rng, 4)
    sys = QuadraticSystem.from_affine(A, b, c)
    x = rng.normal(size=(7, 4))
    expected = np.einsum("ijk,pj,pk->pi", A, x, x) + x @ b.T + c
    np.testing.assert_allclose(sys(x), expected, rtol=1e-12, atol=1e-12)


def test_jacobian_matches_finite_differences(rng):
    sys = QuadraticSystem.from_affine(*_random_affine(rng, 3))
    x = rng.normal(size=3)
    h = 1e-6
    fd = np.array([(sys(x + h * e) - sys(x - h * e)) / (2 * h) for e in np.eye(3)]).T
    np.testing.assert_allclose(sys.jacobian(x), fd, rtol=1e-7, atol=1e-8)


def test_homogeneous_form_is_symmetrised_and_homogeneous(rng):
    Q = rng.normal(size=(2, 3, 3))
    sys = QuadraticSystem(Q)
    np.testing.assert_allclose(sys.Q, sys.Q.transpose(0, 2, 1))
    z = rng.normal(size=3) + 1j * rng.normal(size=3)
    np.testing.assert_allclose(sys.homogeneous(2.5 * z), 2.5**2 * sys.homogeneous(z))
    np.testing.assert_allclose(sys.homogeneous(z), np.einsum("ijk,j,k->i", Q, z, z))


@pytest.mark.parametrize(
    "Q, match",
    [
        (np.zeros((2, 2, 2)), "shape"),
        (np.zeros((2, 3, 4)), "shape"),
        (np.zeros(5), "shape"),
        (np.full((1, 2, 2), np.nan), "NaN"),
        ([["a"]], "numeric"),
    ],
)
def test_bad_coefficients_raise(Q, match):
    with pytest.raises(InputError, match=match):
        as_coefficients(Q)


def test_from_affine_shape_mismatch_raises():
    with pytest.raises(InputError, match="need A"):
        QuadraticSystem.from_affine(np.zeros((2, 2, 2)), np.zeros((3, 2)), np.zeros(2))
