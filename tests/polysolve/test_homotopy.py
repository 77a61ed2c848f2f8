"""Homotopy continuation on systems with known roots: finite, at infinity, singular; batches; bad input."""

import itertools

import numpy as np
import pytest

from selfcal.errors import InputError
from selfcal.polysolve import PathStatus, QuadraticSystem, TrackerOptions, homotopy, solve


def _hidden_product_system(rng, n):
    """``f = M g(L^-1 (x - c))`` with ``g_i(y) = (y_i - a_i)(y_i - b_i)``: 2^n known roots, dense coefficients."""
    a, b = rng.normal(size=n), rng.normal(size=n)
    M = rng.normal(size=(n, n))
    L = rng.normal(size=(n, n))
    c = rng.normal(size=n)
    Li = np.linalg.inv(L)
    # y = Li (x - c): g_i = y_i^2 - (a_i + b_i) y_i + a_i b_i
    A = np.einsum("ij,ik->ijk", Li, Li)  # y_i^2 = x^T (Li_i Li_i^T) x + ...
    A_full = np.einsum("ri,ijk->rjk", M, A)
    lin = -2 * np.einsum("ijk,k->ij", A, c) - (a + b)[:, None] * Li
    const = np.einsum("ijk,j,k->i", A, c, c) + (a + b) * (Li @ c) + a * b
    sys = QuadraticSystem.from_affine(A_full, M @ lin, M @ const)
    roots = np.array([L @ np.where(choice, a, b) + c for choice in itertools.product((0, 1), repeat=n)])
    return sys, roots


def _match(found, expected, tol):
    d = np.abs(found[:, None, :] - expected[None, :, :]).max(axis=-1)
    return d.min(axis=0).max(), len(set(d.argmin(axis=0)))


@pytest.mark.parametrize("n", [1, 3, 5])
def test_all_known_roots_are_found(rng, n):
    sys, roots = _hidden_product_system(rng, n)
    res = solve(sys, rng=1)
    assert np.all(res.status == PathStatus.FINITE)
    found = res.real_roots(1e-8)
    assert len(found) == 2**n
    err, distinct = _match(found, roots, 1e-9)
    assert err < 1e-9 * max(1.0, np.abs(roots).max())
    assert distinct == 2**n
    assert res.residual.max() < 1e-13


def test_univariate_against_numpy_roots(rng):
    a, b, c = rng.normal(size=3)
    res = solve(QuadraticSystem.from_affine(np.array([[[a]]]), np.array([[b]]), np.array([c])))
    ours = res.finite_roots()[:, 0]
    ref = np.roots([a, b, c])
    assert len(ours) == 2
    assert np.abs(ours[:, None] - ref[None, :]).min(axis=1).max() < 1e-12 * np.abs(ref).max()
    assert np.abs(ours[:, None] - ref[None, :]).min(axis=0).max() < 1e-12 * np.abs(ref).max()


def test_complex_roots_are_not_reported_real():
    # x^2 + 1 = 0, y^2 - 4 = 0: four finite roots, none real.
    A = np.zeros((2, 2, 2))
    A[0, 0, 0] = A[1, 1, 1] = 1.0
    res = solve(QuadraticSystem.from_affine(A, np.zeros((2, 2)), np.array([1.0, -4.0])))
    assert len(res.finite_roots()) == 4
    assert len(res.real_roots()) == 0
    np.testing.assert_allclose(np.sort(np.abs(res.finite_roots()[:, 0].imag)), 1.0, rtol=1e-12)


def test_roots_at_infinity_are_flagged():
    # x^2 - 1 = 0, x y - 1 = 0: Bezout 4, two finite roots (1, 1), (-1, -1), two paths to infinity.
    A = np.zeros((2, 2, 2))
    A[0, 0, 0] = 1.0
    A[1, 0, 1] = A[1, 1, 0] = 0.5
    res = solve(QuadraticSystem.from_affine(A, np.zeros((2, 2)), np.array([-1.0, -1.0])))
    assert np.sum(res.status == PathStatus.INFINITE) == 2
    found = np.sort(res.real_roots()[:, 0])
    np.testing.assert_allclose(found, [-1.0, 1.0], atol=1e-12)
    at_inf = res.points[res.status == PathStatus.INFINITE]
    assert np.all(np.abs(at_inf[:, 0]) < 1e-10 * np.abs(at_inf).max(axis=1))


def test_singular_endpoints_are_flagged_and_estimated():
    # x^2 = 0 (double root), y^2 - 1 = 0: every path ends on a singular root.
    A = np.zeros((2, 2, 2))
    A[0, 0, 0] = A[1, 1, 1] = 1.0
    res = solve(QuadraticSystem.from_affine(A, np.zeros((2, 2)), np.array([0.0, -1.0])))
    assert np.all(res.status == PathStatus.SINGULAR)
    x = res.points[:, 1:] / res.points[:, :1]
    assert np.abs(x[:, 0]).max() < 1e-5
    np.testing.assert_allclose(np.sort(x[:, 1].real), [-1, -1, 1, 1], atol=1e-8)
    assert len(res.finite_roots()) == 0  # never reported as an accurate root


def test_batch_equals_separate_solves(rng):
    systems = [_hidden_product_system(rng, 3)[0] for _ in range(3)]
    batch = solve(systems, rng=4)
    assert batch.points.shape == (3, 8, 4)
    for s, sys in enumerate(systems):
        alone = solve(sys, rng=4).finite_roots()
        assert _match(batch.finite_roots()[s], alone, 1e-9) == (pytest.approx(0, abs=1e-9), len(alone))


def test_result_does_not_depend_on_gamma(rng):
    sys, roots = _hidden_product_system(rng, 4)
    for gamma in (np.exp(0.3j), np.exp(2.1j)):
        found = solve(sys, gamma=gamma).real_roots()
        assert _match(found, roots, 1e-9)[1] == 16


def test_too_many_unknowns_raise():
    with pytest.raises(InputError, match="4096|paths"):
        solve(np.zeros((13, 14, 14)))


@pytest.mark.parametrize("n", [3, 5])
def test_parameter_homotopy_finds_the_total_degree_roots(rng, n):
    systems = [_hidden_product_system(rng, n) for _ in range(2)]
    res = solve([s for s, _ in systems], rng=2, method="parameter")
    assert not np.any(res.total_degree)  # generic systems: no fallback needed
    assert np.all(res.status == PathStatus.FINITE)
    for found, (_, roots) in zip(res.real_roots(1e-8), systems, strict=True):
        err, distinct = _match(found, roots, 1e-9)
        assert len(found) == 2**n and distinct == 2**n
        assert err < 1e-9 * max(1.0, np.abs(roots).max())
    assert res.residual.max() < 1e-13


def test_parameter_homotopy_on_complex_roots_matches_total_degree(rng):
    # Dense random coefficients: 16 finite roots, mostly complex.
    Q = rng.normal(size=(4, 5, 5))
    ref = solve(Q, rng=3).finite_roots()
    res = solve(Q, rng=3, method="parameter")
    assert not res.total_degree
    assert len(ref) == 16
    err, distinct = _match(res.finite_roots(), ref, 1e-9)
    assert distinct == 16 and err < 1e-9 * np.abs(ref).max()


def test_parameter_falls_back_to_total_degree_on_roots_at_infinity():
    # x^2 - 1 = 0, x y - 1 = 0: two roots at infinity, which the generic start system does not have.
    A = np.zeros((2, 2, 2))
    A[0, 0, 0] = 1.0
    A[1, 0, 1] = A[1, 1, 0] = 0.5
    sys = QuadraticSystem.from_affine(A, np.zeros((2, 2)), np.array([-1.0, -1.0]))
    res = solve([sys, _hidden_product_system(np.random.default_rng(0), 2)[0]], method="parameter")
    np.testing.assert_array_equal(res.total_degree, [True, False])
    assert np.sum(res.status[0] == PathStatus.INFINITE) == 2
    np.testing.assert_allclose(np.sort(res.real_roots()[0][:, 0]), [-1.0, 1.0], atol=1e-12)


def test_parameter_falls_back_when_two_paths_meet(monkeypatch, rng):
    # A corrupted start set (one root listed twice): two paths end on one root and one root is missed;
    # the duplicate check must catch it and total degree must recover every root.
    Q0, roots = homotopy.generic_start(3)
    monkeypatch.setitem(homotopy._GENERIC, 3, (Q0, np.vstack([roots[:-1], roots[:1]])))
    sys, expected = _hidden_product_system(rng, 3)
    res = solve(sys, method="parameter")
    assert res.total_degree
    assert _match(res.real_roots(1e-8), expected, 1e-9)[1] == 8


def test_generic_start_is_cached_and_solved():
    Q0, roots = homotopy.generic_start(4)
    assert homotopy.generic_start(4)[0] is Q0
    assert roots.shape == (16, 5) and np.iscomplexobj(Q0)
    values = np.einsum("ijk,pj,pk->pi", Q0, roots, roots)
    assert np.abs(values).max() < 1e-12
    assert not homotopy._duplicates(roots[None], np.zeros((1, 16), dtype=np.int8))[0]


def test_duplicates_flags_coinciding_finite_endpoints():
    pts = np.array([[[1.0, 2.0], [1.0, 3.0], [2.0, 4.0 + 1e-12]]], dtype=complex)
    assert homotopy._duplicates(pts, np.zeros((1, 3), dtype=np.int8))[0]  # (2) twice, projectively
    status = np.array([[0, 0, PathStatus.SINGULAR]], dtype=np.int8)
    assert not homotopy._duplicates(pts, status)[0]  # a singular endpoint is not a duplicate root


def test_unknown_method_raises():
    with pytest.raises(InputError, match="method"):
        solve(np.eye(2)[None], method="newton")


@pytest.mark.parametrize(
    "bad,match",
    [
        ({"tol": 0.0}, "tol must lie in"),
        ({"endgame_start": 1.0}, "endgame_start must lie in"),
        ({"endgame_ratio": -0.5}, "endgame_ratio must lie in"),
        ({"endgame_samples": 2.5}, "endgame_samples must be an integer"),
        ({"max_steps": 0}, "max_steps must be an integer >= 1"),
    ],
)
def test_tracker_options_refuse_bad_values(bad, match):
    with pytest.raises(InputError, match=match):
        TrackerOptions(**bad).check()
    with pytest.raises(InputError, match=match):  # the keyword convenience goes through the same check
        solve(np.eye(2)[None], **bad)


def test_unknown_tracker_option_is_refused():
    with pytest.raises(InputError, match="unknown tracker option.*tolerance"):
        solve(np.eye(2)[None], tolerance=1e-3)


def test_options_and_keywords_agree(rng):
    """The same options as a dataclass or as keywords give the same endpoints; a step cap of 1 fails paths."""
    sys, roots = _hidden_product_system(rng, 3)
    a = solve(sys, rng=5, options=TrackerOptions(tol=1e-12))
    b = solve(sys, rng=5, tol=1e-12)
    np.testing.assert_array_equal(a.points, b.points)
    assert _match(a.real_roots(), roots, 1e-9)[1] == 8
    capped = solve(sys, rng=5, max_steps=1)
    assert np.any(capped.status == PathStatus.FAILED)
