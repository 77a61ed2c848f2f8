"""The rigidity constraints of section 2.3 of Luong & Faugeras (1997) relating a fundamental matrix to the
Kruppa matrix ``K = A A^T`` (eq. 14; ``A`` is the calibration matrix, ``selfcal.Intrinsics.K``): the Kruppa
equations in the paper's epipole form (eqs. 16–18) and in an epipole-free form via the SVD of ``F`` (Hartley 1997),
the Huang–Faugeras constraint (eq. 12), Trivedi's equations (T_ij), the orthogonality constraint (eq. 15), the
proportionality error used by the least-squares and Kalman solvers, and the quadratic forms the continuation
solver takes.

Conventions: ``x2^T F x1 = 0``; a camera maps ``X`` to ``x ~ A (R X + t)``; ``F = A^-T [t]_x R A^-1`` for a camera
with constant intrinsics. A Kruppa matrix is stored as the 6-vector ``(K11, K12, K13, K22, K23, K33)``
(:data:`KRUPPA_ENTRIES`); every Kruppa coefficient ``k_i`` is linear in it, every Kruppa equation quadratic.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix
from ..camera import Intrinsics
from ..errors import DegenerateError, InputError
from ..reasons import Reason

__all__ = [
    "KRUPPA_ENTRIES",
    "kruppa_vector",
    "kruppa_matrix",
    "epipole_coefficients",
    "svd_coefficients",
    "kruppa_coefficients",
    "kruppa_equations",
    "kruppa_quadrics",
    "orthogonality",
    "orthogonality_quadric",
    "huang_faugeras",
    "trivedi",
    "proportionality_error",
]

KRUPPA_ENTRIES = ("K11", "K12", "K13", "K22", "K23", "K33")
_IDX = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
# The three 2x2 minors of eq. (18), as pairs (a, b) of the minor k_a k'_b - k'_a k_b, in the paper's order.
MINORS = ((2, 1), (0, 1), (0, 2))


def _as_kruppa(K) -> np.ndarray:
    """A Kruppa matrix from an ``Intrinsics``, a symmetric 3x3 matrix or a 6-vector."""
    if isinstance(K, Intrinsics):
        return K.kruppa
    K = np.asarray(K, dtype=np.float64)
    if K.shape == (6,):
        return kruppa_matrix(K)
    K = as_matrix(K, "K")
    return 0.5 * (K + K.T)


def kruppa_vector(K) -> np.ndarray:
    """The 6-vector ``(K11, K12, K13, K22, K23, K33)`` of a symmetric 3x3 matrix (or of ``Intrinsics.kruppa``)."""
    K = _as_kruppa(K)
    return np.array([K[i, j] for i, j in _IDX])


def kruppa_matrix(k) -> np.ndarray:
    """Inverse of :func:`kruppa_vector`: the symmetric 3x3 matrix of a 6-vector."""
    k = np.asarray(k, dtype=np.float64)
    if k.shape != (6,):
        raise InputError(f"a Kruppa vector has 6 entries {KRUPPA_ENTRIES}, got shape {k.shape}")
    K = np.empty((3, 3))
    for v, (i, j) in zip(k, _IDX, strict=True):
        K[i, j] = K[j, i] = v
    return K


def _bilinear(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Row ``L`` (6,) with ``p^T K q = L . kruppa_vector(K)`` for every symmetric ``K``."""
    return np.array([p[i] * q[j] + (p[j] * q[i] if i != j else 0.0) for i, j in _IDX])


def _as_F(F) -> np.ndarray:
    F = as_matrix(F, "F")
    if not np.any(F):
        raise DegenerateError(
            "F is zero: a pure rotation (or no motion) has no epipolar geometry",
            code=Reason.DEGENERATE_GEOMETRY,
        )
    return F


def epipole_coefficients(F) -> tuple[np.ndarray, np.ndarray]:
    """Coefficient matrices of the paper's form, eqs. (16)–(17), with ``y = (1, tau, 0)``.

    ``P1(tau) = k0 + k1 tau + k2 tau^2 = (e x y)^T K (e x y)`` (tangency in image 1 of the line through the
    epipole ``e``, ``F e = 0``) and ``P2(tau) = k0' + k1' tau + k2' tau^2 = y^T F^T K F y`` (tangency in image 2
    of its epipolar line ``F y``).

    Returns
    -------
    L1, L2 : (3, 6) arrays
        ``(k0, k1, k2) = L1 @ kruppa_vector(K)`` and ``(k0', k1', k2') = L2 @ kruppa_vector(K)``.

    Raises
    ------
    DegenerateError
        When the epipole is at (or numerically at) infinity: every line ``e x (1, tau, 0)`` is then the line
        at infinity and the form says nothing; use :func:`svd_coefficients`.
    """
    F = _as_F(F)
    e = np.linalg.svd(F)[2][-1]
    if abs(e[2]) <= 1e-12 * np.linalg.norm(e):
        raise DegenerateError(
            "the epipole is at infinity: the epipole form of eqs. 16-18 degenerates; use the SVD form",
            code=Reason.DEGENERATE_GEOMETRY,
        )
    a, b = np.cross(e, [1.0, 0.0, 0.0]), np.cross(e, [0.0, 1.0, 0.0])
    c, d = F[:, 0], F[:, 1]
    L1 = np.array([_bilinear(a, a), 2.0 * _bilinear(a, b), _bilinear(b, b)])
    L2 = np.array([_bilinear(c, c), 2.0 * _bilinear(c, d), _bilinear(d, d)])
    return L1, L2


def svd_coefficients(F) -> tuple[np.ndarray, np.ndarray]:
    """Coefficient matrices of the epipole-free form (Hartley 1997; the diagonalisation of Appendix B).

    With ``F = U diag(r, s, 0) V^T`` and ``y = V (1, tau, 0)``, eqs. (16)–(17) become
    ``P1 = v2^T K v2 - 2 v1^T K v2 tau + v1^T K v1 tau^2`` and
    ``P2 = r^2 u1^T K u1 + 2 r s u1^T K u2 tau + s^2 u2^T K u2 tau^2``: no epipole coordinate appears, so an
    epipole at infinity is no special case. Proportionality of the two is Hartley's
    ``u2^T K u2 / (r^2 v1^T K v1) = -u1^T K u2 / (r s v1^T K v1) = u1^T K u1 / (s^2 v2^T K v2)``.

    Returns ``L1, L2`` (3, 6) as :func:`epipole_coefficients`. For a positive definite ``K`` the outer
    coefficients ``k0, k2, k0', k2'`` are positive.
    """
    F = _as_F(F)
    U, sv, Vt = np.linalg.svd(F)
    r, s = sv[0], sv[1]
    if s <= 1e-12 * r:
        raise InputError(f"F has rank 1 (singular values {sv}): not a fundamental matrix")
    u1, u2 = U[:, 0], U[:, 1]
    v1, v2 = Vt[0], Vt[1]
    L1 = np.array([_bilinear(v2, v2), -2.0 * _bilinear(v1, v2), _bilinear(v1, v1)])
    L2 = np.array([r * r * _bilinear(u1, u1), 2.0 * r * s * _bilinear(u1, u2), s * s * _bilinear(u2, u2)])
    return L1, L2


def kruppa_coefficients(F, K, form: str = "svd") -> tuple[np.ndarray, np.ndarray]:
    """``(k0, k1, k2)`` and ``(k0', k1', k2')`` of ``F`` at the Kruppa matrix ``K`` (``form``: ``"svd"`` or
    ``"epipole"``)."""
    L1, L2 = _coefficient_matrices(F, form)
    k = kruppa_vector(K)
    return L1 @ k, L2 @ k


def _coefficient_matrices(F, form):
    if form == "svd":
        return svd_coefficients(F)
    if form == "epipole":
        return epipole_coefficients(F)
    raise InputError(f"form must be 'svd' or 'epipole', got {form!r}")


def kruppa_equations(F, K, form: str = "svd") -> np.ndarray:
    """The three Kruppa equations (18), ``k2 k1' - k2' k1``, ``k0 k1' - k0' k1``, ``k0 k2' - k0' k2`` (3,).

    They vanish when ``K`` is the Kruppa matrix of the camera that took both images (two are independent).
    Their scale depends on those of ``F`` and ``K``; :func:`proportionality_error` is the scale-free measure.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import lf_intrinsics, two_view
    >>> from selfcal.kruppa import kruppa_equations
    >>> s = two_view(np.random.default_rng(0))
    >>> K = lf_intrinsics().kruppa
    >>> bool(np.abs(kruppa_equations(s.F, K / np.abs(K).max())).max() < 1e-12)
    True
    """
    k, kp = kruppa_coefficients(F, K, form)
    return np.array([k[a] * kp[b] - kp[a] * k[b] for a, b in MINORS])


def kruppa_quadrics(F, form: str = "svd") -> np.ndarray:
    """The Kruppa equations (18) as symmetric quadratic forms ``Q`` (3, 6, 6) on the Kruppa 6-vector ``k``:
    equation ``i`` is ``k^T Q[i] k``."""
    L1, L2 = _coefficient_matrices(F, form)
    Q = np.array([np.outer(L1[a], L2[b]) - np.outer(L2[a], L1[b]) for a, b in MINORS])
    return 0.5 * (Q + Q.transpose(0, 2, 1))


def orthogonality(K) -> float:
    """Eq. (15), ``K13 K23 - K33 K12``, zero iff the pixel grid is orthogonal (``theta = pi/2``).

    (The paper prints ``K33 K11``; with ``K = A A^T`` for eq. (4) one has ``K12 = u0 v0 = K13 K23 / K33``.)
    """
    K = _as_kruppa(K)
    return float(K[0, 2] * K[1, 2] - K[2, 2] * K[0, 1])


def orthogonality_quadric() -> np.ndarray:
    """Eq. (15) as a symmetric quadratic form (6, 6) on the Kruppa 6-vector."""
    Q = np.zeros((6, 6))
    Q[2, 4] = Q[4, 2] = 0.5  # K13 K23
    Q[1, 5] = Q[5, 1] = -0.5  # -K12 K33
    return Q


def _essential(F, A, A2):
    F = _as_F(F)
    A = A.K if isinstance(A, Intrinsics) else as_matrix(A, "A")
    A2 = A if A2 is None else (A2.K if isinstance(A2, Intrinsics) else as_matrix(A2, "A2"))
    E = A2.T @ F @ A  # eq. (11)
    return E / np.linalg.norm(E)


def huang_faugeras(F, A, A2=None) -> float:
    """The second Huang–Faugeras condition (eq. 12), ``1/2 trace^2(E E^T) - trace((E E^T)^2)``, on the
    unit-norm ``E = A2^T F A`` (``A2`` defaults to ``A``); zero iff ``E`` is an essential matrix (its two
    non-zero singular values are equal).

    Appendix A: the sum of Trivedi's equations is ``-2 f(E)``. Appendix B: with ``F = diag(lambda, mu, 0)``,
    ``f(E) = -1/2 (E3^2 + 4 lambda mu E1 E2)`` (the paper prints ``2 lambda mu``; expanding
    ``f = 2 det X - trace(X)^2 / 2`` for ``X = Lambda G Lambda G'`` gives 4); both are checked in the tests.
    """
    S = (lambda E: E @ E.T)(_essential(F, A, A2))
    return float(0.5 * np.trace(S) ** 2 - np.trace(S @ S))


def trivedi(F, A, A2=None) -> np.ndarray:
    """Trivedi's equations (T_12, T_13, T_23) on the unit-norm ``S = E E^T``, ``E = A2^T F A``:
    ``4 S_ij^2 - (trace S - 2 S_ii)(trace S - 2 S_jj)`` (the paper prints ``S_ij``; Appendix A and the
    dimensions need its square). All vanish iff ``S = -[t]_x^2`` (eq. 13)."""
    E = _essential(F, A, A2)
    S = E @ E.T
    tr = np.trace(S)
    return np.array(
        [4 * S[i, j] ** 2 - (tr - 2 * S[i, i]) * (tr - 2 * S[j, j]) for i, j in ((0, 1), (0, 2), (1, 2))]
    )


def proportionality_error(F, K) -> np.ndarray:
    """The proportionality error of ``P1`` and ``P2`` (the intent of eq. 19), ``k/|k| - k'/|k'|`` (3,).

    Eq. (19) as printed compares ``k1/k'2`` with itself; its text says the ratios ``k_i / k'_i`` must be equal,
    i.e. the coefficient vectors must be proportional. The difference of the unit vectors is zero exactly
    then, is a ratio (so free of the ``b_i b'_i`` weighting the paper warns against), does not depend on the
    scales of ``F`` or ``K``, and never divides by ``k1'``, which vanishes for many displacements. The SVD form
    is used, whose ``k0, k2, k0', k2'`` are positive for a positive definite ``K``, so the two unit vectors lie
    in the same half-space and the sign needs no choice.
    """
    k, kp = kruppa_coefficients(F, K, "svd")
    return k / np.linalg.norm(k) - kp / np.linalg.norm(kp)
