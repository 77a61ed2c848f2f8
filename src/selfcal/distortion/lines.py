"""The plumbline constraints on the distortion function (Tardif–Sturm–Roy, section 4.1): owns the prepared
lines (:class:`LineSet`, :func:`prepare_lines`), the 2x2 minors of eq. (4) (:func:`triplet_cofactors`) and the
two linear solvers for ``f``: the polynomial of eq. (1) (:func:`solve_polynomial`, SVD with ``lambda_0`` fixed)
and the samples of eq. (2) (:func:`solve_discrete`, one sample fixed and a second-difference smoothness term so
that radii without data are bridged).

A leaf of the package: :mod:`.centre` and :mod:`.refine` build on it, :mod:`.plumbline` on all three. Lengths
are in the normalised units of the caller (pixels divided by a scale, so ``f(0) = 1``).

Examples
--------
>>> import numpy as np
>>> ls = prepare_lines([np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.5], [3.0, 4.0]])] * 3)
>>> ls.n_lines, ls.triplets.shape
(3, (12, 3))
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .._validate import as_points, as_rng
from ..errors import DegenerateError, InputError
from ..reasons import Reason

__all__ = ["MODELS", "LineSet", "prepare_lines", "triplet_cofactors", "solve_polynomial", "solve_discrete"]

MODELS = ("discrete", "polynomial", "even")


@dataclass(frozen=True)
class LineSet:
    """Points of all lines concatenated: ``points`` ``(M, 2)`` pixels, ``starts`` ``(L,)`` first index of each
    line (lines are contiguous), ``triplets`` ``(T, 3)`` indices into ``points`` used by eq. (4)."""

    points: np.ndarray
    starts: np.ndarray
    triplets: np.ndarray

    @property
    def n_lines(self) -> int:
        return int(self.starts.size)

    @property
    def line_of_point(self) -> np.ndarray:
        counts = np.diff(np.append(self.starts, self.points.shape[0]))
        return np.repeat(np.arange(self.n_lines), counts)

    def subset(self, keep) -> LineSet:
        """The lines ``keep`` (indices, increasing) with their points and triplets (for resampling over lines)."""
        keep = np.asarray(keep, dtype=np.int64)
        lop = self.line_of_point
        mask = np.isin(lop, keep)
        new_index = np.cumsum(mask) - 1  # old point index -> new point index (for the kept points)
        counts = np.bincount(lop, minlength=self.n_lines)[keep]
        trip = self.triplets[mask[self.triplets[:, 0]]]
        return LineSet(self.points[mask], np.cumsum(np.append(0, counts[:-1])), new_index[trip])


def prepare_lines(lines, *, min_separation: float | None = None, max_triplets: int = 400, rng=0) -> LineSet:
    """Validate ``lines`` (a sequence of ``(n_i, 2)`` pixel arrays, ``n_i >= 3``) and choose the triplets.

    Triplets with two points closer than ``min_separation`` px (default: a tenth of the line's extent) are
    skipped, as the paper advises; at most ``max_triplets`` are kept per line (random, seeded by ``rng``).
    """
    if isinstance(lines, np.ndarray) and lines.ndim == 3:
        lines = list(lines)
    if not isinstance(lines, (list, tuple)) or len(lines) == 0:
        raise InputError("lines must be a non-empty list of (n_i, 2) pixel arrays")
    if max_triplets < 1:
        raise InputError(f"max_triplets must be >= 1, got {max_triplets}")
    rng = as_rng(rng)
    pts, starts, trips = [], [], []
    offset = 0
    for i, line in enumerate(lines):
        p = as_points(line, f"lines[{i}]")
        if p.shape[0] < 3:
            raise InputError(f"lines[{i}] has {p.shape[0]} points; a line image needs at least 3")
        n = p.shape[0]
        extent = float(np.hypot(*(p.max(axis=0) - p.min(axis=0))))
        sep = 0.1 * extent if min_separation is None else float(min_separation)
        if n <= 24:
            t = np.array(np.triu_indices(n, 1)).T
            t = np.array([(a, b, c) for a, b in t for c in range(b + 1, n)]).reshape(-1, 3)
        else:
            t = np.sort(rng.integers(0, n, size=(6 * max_triplets, 3)), axis=1)
            t = np.unique(t[(t[:, 0] < t[:, 1]) & (t[:, 1] < t[:, 2])], axis=0)
        q = p[t]  # (T, 3, 2)
        gaps = np.hypot(*(q[:, [0, 1, 0]] - q[:, [1, 2, 2]]).transpose(2, 0, 1))
        t = t[np.all(gaps >= sep, axis=1)]
        if t.shape[0] > max_triplets:
            t = t[rng.choice(t.shape[0], max_triplets, replace=False)]
        pts.append(p)
        starts.append(offset)
        trips.append(t + offset)
        offset += n
    return LineSet(np.vstack(pts), np.array(starts), np.vstack(trips).astype(np.int64))


def _zero_at_centre() -> DegenerateError:
    return DegenerateError(
        "the plumbline system gives f(0) = 0: the lines do not determine f near the centre",
        code=Reason.DEGENERATE_GEOMETRY,
    )


def triplet_cofactors(d: np.ndarray, triplets: np.ndarray) -> np.ndarray:
    """The 2x2 minors of eq. (4): for centred points ``d`` (``(..., M, 2)``) and triplets ``(T, 3)``, the
    ``(..., T, 3)`` coefficients of ``f(r_0), f(r_1), f(r_2)``."""
    p0, p1, p2 = (d[..., triplets[:, k], :] for k in range(3))
    det = lambda a, b: a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return np.stack([det(p1, p2), det(p2, p0), det(p0, p1)], axis=-1)


def solve_polynomial(
    d: np.ndarray, triplets: np.ndarray, degree: int, even: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (1) + (4) for normalised centred points ``d`` (``(..., M, 2)``, batched over centres): returns
    ``(mu, sv)`` with ``mu`` ``(..., degree+1)`` the coefficients of ``f(rho) = sum mu_i rho^i`` scaled to
    ``mu_0 = 1``, and ``sv`` the smallest singular value (the algebraic residual). ``even``: only the even
    powers (a smooth lens has ``f'(0) = 0``; the odd ones are then 0 in ``mu``).

    The homogeneous system ``A mu = 0`` is solved by SVD after whitening with the Cholesky factor of
    ``V^T V`` (``V`` the powers of the data radii): the residual is measured relative to the RMS of ``f`` over
    the data rather than to the coefficient norm, so that the trivial answer — a polynomial nearly vanishing at
    the data radii but not at 0 — cannot win once the points are noisy."""
    a = triplet_cofactors(d, triplets)
    rho = np.hypot(d[..., 0], d[..., 1])
    powers = np.arange(0, degree + 1, 2 if even else 1)
    Vd = rho[..., None] ** powers  # (..., M, p), then gathered per triplet: cheaper than powers of (T, 3)
    A = sum(a[..., k, None] * Vd[..., triplets[:, k], :] for k in range(3))  # (..., T, p)
    G = np.einsum("...mi,...mj->...ij", Vd, Vd) / rho.shape[-1]
    # a jitter relative to G's scale: far from the data's centre the powers of rho are nearly collinear
    jitter = 1e-14 + 1e-12 * np.trace(G, axis1=-2, axis2=-1)[..., None, None]
    L = np.linalg.cholesky(G + jitter * np.eye(powers.size))
    Linv_T = np.swapaxes(np.linalg.inv(L), -1, -2)
    _, s, Vt = np.linalg.svd(A @ Linv_T, full_matrices=False)
    mu = np.einsum("...ij,...j->...i", Linv_T, Vt[..., -1, :])
    if np.any(np.abs(mu[..., 0]) < 1e-9 * np.linalg.norm(mu, axis=-1)):
        raise _zero_at_centre()
    full = np.zeros((*mu.shape[:-1], degree + 1))
    full[..., powers] = mu / mu[..., :1]
    return full, s[..., -1]


def _gram(cols: np.ndarray, vals: np.ndarray, K: int) -> np.ndarray:
    """``A^T A`` (dense ``(K, K)``) of the sparse ``A`` whose row ``t`` has ``vals[t]`` at columns ``cols[t]``
    (both ``(T, k)``): one bincount over the ``k^2`` products per row, much faster than sparse products here."""
    idx = (cols[:, :, None] * K + cols[:, None, :]).ravel()
    return np.bincount(idx, (vals[:, :, None] * vals[:, None, :]).ravel(), minlength=K * K).reshape(K, K)


@functools.lru_cache(maxsize=8)
def _second_difference_gram(K: int) -> np.ndarray:
    """``D2^T D2`` (dense ``(K, K)``) for the second differences ``D2`` of ``K`` samples."""
    rows = np.arange(K - 2)[:, None] + np.arange(3)
    return _gram(rows, np.broadcast_to([1.0, -2.0, 1.0], rows.shape), K)


def solve_discrete(
    d: np.ndarray, triplets: np.ndarray, step: float, smoothness: float, cofactors: np.ndarray | None = None
) -> np.ndarray:
    """Eq. (2) + (4): samples ``v`` of ``f`` at radii ``0, step, 2 step, ...`` (normalised) covering the data:
    minimising ``|A v|^2 + w |D2 v|^2`` (``w`` is ``smoothness`` times the mean diagonal of ``A^T A``, ``D2``
    second differences) for a unit mean square of ``f`` over the data points, then scaled so that ``v_0 = 1``
    (the paper fixes one ``f_r``). ``cofactors``: :func:`triplet_cofactors` of ``d``, if already computed."""
    r = np.hypot(d[:, 0], d[:, 1])
    K = int(np.floor(r.max() / step)) + 2
    pos = r / step
    i = np.minimum(np.floor(pos).astype(np.int64), K - 2)
    w = pos - i
    a = triplet_cofactors(d, triplets) if cofactors is None else cofactors  # (T, 3)
    T = triplets.shape[0]
    cols = np.stack([i[triplets], i[triplets] + 1], axis=-1).reshape(T, 6)
    vals = np.stack([a * (1 - w[triplets]), a * w[triplets]], axis=-1).reshape(T, 6)
    N = _gram(cols, vals, K)
    weight = smoothness * np.trace(N) / K
    N = N + weight * _second_difference_gram(K)
    # Same normalisation as solve_polynomial: the mean square of f over the data points (G) is fixed, and the
    # smallest generalised eigenvector of (N, G) is found by inverse iteration on a Cholesky factor of N.
    G = _gram(np.stack([i, i + 1], axis=1), np.stack([1 - w, w], axis=1), K) / r.size
    shift = 1e-13 * np.trace(N)
    try:
        factor = scipy.linalg.cho_factor(N + shift * np.eye(K))
    except np.linalg.LinAlgError:
        raise DegenerateError(
            "the plumbline system for the discrete f is singular (too few lines)", code=Reason.TOO_FEW
        ) from None
    v = np.ones(K)
    for _ in range(8):
        v = scipy.linalg.cho_solve(factor, G @ v)
        v /= np.sqrt(v @ G @ v)
    if abs(v[0]) < 1e-9 * np.abs(v).max():
        raise _zero_at_centre()
    return v / v[0]
