"""The fundamental matrices the Kruppa solvers take: their validation (shape, rank 2, unit norm, the covariances
scaled alike) and the degeneracies visible in them alone — a pure rotation (``F = 0``), a pure translation
(antisymmetric ``F``), a repeated displacement (``F_j ~ F_i`` or ``F_j ~ F_i^T``) — decided exactly or, with
covariances, by a chi-square test against the noise of ``F``.

Examples
--------
>>> import numpy as np
>>> from selfcal.kruppa.fundamentals import validate_fundamentals
>>> from selfcal.simulate import displacements
>>> F = displacements(np.random.default_rng(1), 1)[0].F
>>> validate_fundamentals([F, F.T])
Traceback (most recent call last):
...
selfcal.errors.DegenerateError: displacements 0 and 1 are the same (one is the inverse of the other, F ~ F^T): they give only two independent equations
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.stats import chi2

from .._validate import as_matrices, as_matrix
from ..errors import DegenerateError, InputError
from ..reasons import Reason

__all__ = ["validate_fundamentals", "distinct_displacements"]

RANK_TOL = 1e-6  # sigma_3 / sigma_1 above this: not a fundamental matrix
SAME_TOL = 1e-7  # |F_i -+ F_j| (unit norm) below this: the same displacement
ANTISYMMETRIC_TOL = 1e-7  # |F + F^T| / |F| below this: a pure translation


def validate_fundamentals(Fs, covariances=None) -> tuple[list[np.ndarray], list[np.ndarray | None]]:
    """Unit-norm copies of the fundamental matrices and their 9x9 covariances (scaled alike).

    Raises ``InputError`` for a wrong shape, NaN/inf or a matrix that is not of rank 2, and ``DegenerateError``
    for a zero ``F`` (pure rotation), an antisymmetric one (pure translation) and two equal displacements (or
    one the inverse of the other, ``F_j ~ F_i^T``: the same Kruppa equations). The
    last two are decided exactly (``ANTISYMMETRIC_TOL``, ``SAME_TOL``) or, where covariances are given, by a
    chi-square test in the tangent space of ``F`` (:func:`_consistent`): an estimated ``F`` with an
    antisymmetric matrix within its noise, or two whose difference is, raises.
    """
    out, covs = _normalised(Fs, covariances)
    for i in range(len(out)):
        repeat = _repeat_of(out, covs, i)
        if repeat is not None:
            j, inverse, exact = repeat
            raise DegenerateError(
                f"displacements {j} and {i} are the same"
                + (" (one is the inverse of the other, F ~ F^T)" if inverse else "")
                + ("" if exact else " (their difference is within their covariances)")
                + ": they give only two independent equations",
                code=Reason.REPEATED_DISPLACEMENT,
            )
    return out, covs


def _normalised(Fs, covariances) -> tuple[list[np.ndarray], list[np.ndarray | None]]:
    """The checks of :func:`validate_fundamentals` but the one for repeated displacements."""
    Fs = as_matrices(Fs, "Fs", "fundamental matrices")
    out = []
    for i, F in enumerate(Fs):
        sv = np.linalg.svd(F, compute_uv=False)
        if sv[0] == 0:
            raise DegenerateError(
                f"displacement {i} is a pure rotation (F is zero): it has no epipolar geometry, so no Kruppa "
                "equations; calibrate a rotating camera from homographies instead",
                code=Reason.DEGENERATE_GEOMETRY,
            )
        if sv[2] > RANK_TOL * sv[0]:
            raise InputError(f"Fs[{i}] is not of rank 2 (singular values {sv}); enforce rank 2 first")
        if sv[1] <= 1e-10 * sv[0]:
            raise InputError(f"Fs[{i}] has rank 1 (singular values {sv}): not a fundamental matrix")
        out.append(F / sv[0] / np.sqrt(1.0 + (sv[1] / sv[0]) ** 2))
    covs = _covariances(Fs, covariances)
    for i, (F, C) in enumerate(zip(out, covs, strict=True)):
        exact = np.linalg.norm(F + F.T) < ANTISYMMETRIC_TOL
        if exact or (C is not None and _antisymmetric_within(F, C)):
            raise DegenerateError(
                f"displacement {i} is a pure translation (F is antisymmetric"
                + ("" if exact else " within its covariance")
                + "): its Kruppa equations are tautologies",
                code=Reason.PURE_TRANSLATION,
            )
    return out, covs


def _repeat_of(out, covs, i: int) -> tuple[int, bool, bool] | None:
    """``(j, inverse, exact)`` for the first ``j < i`` whose displacement equals displacement ``i`` (or its
    inverse, ``F_j ~ F_i^T``), exactly or within the covariances; ``None`` when there is none."""
    for j in range(i):
        # The inverse displacement has F^T, whose Kruppa equations are the same pair (k and k' swapped).
        for inverse in (False, True):
            Fj = out[j].T if inverse else out[j]
            d = min(out[i] - Fj, out[i] + Fj, key=np.linalg.norm)
            exact = np.linalg.norm(d) < SAME_TOL
            Cj = None if covs[j] is None else covs[j][_TRANSPOSE][:, _TRANSPOSE] if inverse else covs[j]
            if exact or (covs[i] is not None and Cj is not None and _same_within(out[i], d, covs[i] + Cj)):
                return j, inverse, exact
    return None


def distinct_displacements(Fs, covariances=None) -> list[int]:
    """Indices of the displacements that repeat no earlier one (nor its inverse), exactly or within their
    covariances: what to keep of a long sequence whose steps repeat (a camera on a ring or a turntable makes
    the same displacement between every pair of consecutive views), instead of refusing it.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.kruppa import distinct_displacements
    >>> from selfcal.simulate import displacements
    >>> Fs = [s.F for s in displacements(np.random.default_rng(1), 3)]
    >>> distinct_displacements([Fs[0], Fs[1], Fs[0].T, Fs[2]])
    [0, 1, 3]
    """
    out, covs = _normalised(Fs, covariances)
    keep: list[int] = []
    for i in range(len(out)):
        if (
            _repeat_of([out[k] for k in keep] + [out[i]], [covs[k] for k in keep] + [covs[i]], len(keep))
            is None
        ):
            keep.append(i)
    return keep


def _covariances(Fs, covariances) -> list[np.ndarray | None]:
    """The 9x9 covariances of ``vec(F / |F|)``, validated, from those of ``vec(F)`` as given."""
    if covariances is None:
        return [None] * len(Fs)
    covariances = list(covariances)
    if len(covariances) != len(Fs):
        raise InputError(f"got {len(covariances)} covariances for {len(Fs)} fundamental matrices")
    covs = []
    for i, (F_raw, C) in enumerate(zip(Fs, covariances, strict=True)):
        if C is None:
            covs.append(None)
            continue
        C = as_matrix(C, f"covariances[{i}]", (9, 9))
        if not np.allclose(C, C.T, rtol=1e-6, atol=1e-12 * np.abs(C).max()):
            raise InputError(f"covariances[{i}] is not symmetric")
        scale = 1.0 / np.linalg.norm(np.asarray(F_raw, dtype=np.float64))
        covs.append(0.5 * (C + C.T) * scale**2)
    return covs


_TRANSPOSE = np.arange(9).reshape(3, 3).T.ravel()  # vec(F^T) = vec(F)[_TRANSPOSE]
CONSISTENT_LEVEL = 0.999  # chi-square quantile below which a deviation is taken as noise
# The first-order test says nothing of differences this large (unit-norm F): only a very uncertain F makes
# them "consistent" (measured: repeated displacements at 1.5 px, 100 matches, differ by at most 0.06).
SAME_LINEAR = 0.1
# Orthonormal basis (9, 3) of the antisymmetric matrices [e]_x, row-major.
_ANTISYMMETRIC = np.stack(
    [np.cross(np.eye(3)[k], -np.eye(3)).T.ravel() / np.sqrt(2.0) for k in range(3)], axis=1
)


def _tangent(F: np.ndarray) -> np.ndarray:
    """``(9, 7)`` orthonormal basis of the tangent space of unit-norm rank-2 matrices at ``F``: orthogonal to
    ``vec(F)`` (the norm) and to ``vec(u3 v3^T)`` (the gradient of ``det F``), where a covariance of ``F``
    lives (it is rank 7)."""
    U, _, Vt = np.linalg.svd(F)
    N = np.stack([F.ravel(), np.outer(U[:, 2], Vt[2]).ravel()], axis=1)
    return np.linalg.svd(N)[0][:, 2:]


def _consistent(r: np.ndarray, C: np.ndarray, M: np.ndarray | None = None) -> bool:
    """Whether ``r`` (tangent coordinates) is noise of covariance ``C``: ``min_c |W (r - M c)|^2`` (``W``
    whitens ``C``; no ``M``: ``c = 0``) below the ``CONSISTENT_LEVEL`` quantile of chi-square with
    ``len(r) - M.shape[1]`` degrees of freedom. A direction without noise makes any deviation along it
    significant. Measured on simulated 0.5 and 1 px matches: pure translations and repeated displacements
    give the values of noise, distinct general ones 1e4 and more."""
    dof = len(r) - (0 if M is None else M.shape[1])
    level = _chi2_level(dof)
    if M is None and r @ r > level * max(np.trace(C), 0.0):
        # r^T C^-1 r >= |r|^2 / lambda_max(C) >= |r|^2 / trace(C): clearly significant, no decomposition
        # (a long video compares every pair of its many displacements)
        return False
    w, V = np.linalg.eigh(0.5 * (C + C.T))
    Wh = V / np.sqrt(np.maximum(w, np.finfo(float).tiny))
    y = Wh.T @ r
    if M is not None:
        Mw = Wh.T @ M
        y = y - Mw @ np.linalg.lstsq(Mw, y, rcond=None)[0]
    with np.errstate(over="ignore"):
        return bool(y @ y < level)


@functools.lru_cache(maxsize=16)
def _chi2_level(dof: int) -> float:
    return float(chi2.ppf(CONSISTENT_LEVEL, dof))


def _same_within(F: np.ndarray, d: np.ndarray, C: np.ndarray) -> bool:
    """Whether the difference ``d`` of two unit-norm F (the first ``F``) is noise of covariance ``C``."""
    if np.linalg.norm(d) > SAME_LINEAR:
        return False
    B = _tangent(F)
    return _consistent(B.T @ d.ravel(), B.T @ C @ B)


def _antisymmetric_within(F: np.ndarray, C: np.ndarray) -> bool:
    """Whether some antisymmetric matrix (a pure translation's F) is within the noise ``C`` of ``F``: the
    deviation from the antisymmetric part of ``F``, minimised over the two directions along which the
    antisymmetric matrices of unit norm extend (5 degrees of freedom)."""
    Fa = 0.5 * (F - F.T)
    na = np.linalg.norm(Fa)
    if na < 1e-3:
        return False
    a = Fa.ravel() / na
    alpha = _ANTISYMMETRIC.T @ a
    along = _ANTISYMMETRIC @ np.linalg.svd(alpha[None, :])[2][1:].T  # (9, 2), orthogonal to a
    B = _tangent(F)
    return _consistent(B.T @ (F.ravel() - a), B.T @ C @ B, B.T @ along)
