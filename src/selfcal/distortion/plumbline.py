"""Plumbline calibration of the distortion function (Tardif–Sturm–Roy, section 4.1): the linear constraints of
eq. (4) on ``f`` from triplets of image points of collinear scene points, stacked for all lines and solved as a
homogeneous system (SVD for the polynomial of eq. 1, with ``lambda_0`` fixed; for the samples of eq. 2, one
sample ``f_0`` fixed and a small second-difference smoothness term so that radii without data are bridged).
The public entry point :func:`plumbline` also searches the distortion centre (:mod:`.centre`).

Internally every length is divided by a scale ``s`` (the largest distance of a point from the initial centre),
so ``f(0) = 1`` there; the returned model is in pixels with ``f(0) = s`` — the focal length is not determined by
lines (section 4.3), call :meth:`RadialModel.with_focal` once it is known.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from .._validate import as_points, as_rng, check_choice
from ..errors import DegenerateError, InputError
from .model import RadialModel

__all__ = ["plumbline", "LineSet", "prepare_lines", "triplet_cofactors", "solve_polynomial", "solve_discrete"]

MODELS = ("discrete", "polynomial")


def single_threaded_blas():
    """Context limiting BLAS to one thread: these small dense solves run many times, and threaded BLAS only
    oversubscribes the cores."""
    return threadpool_limits(limits=1, user_api="blas")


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


def triplet_cofactors(d: np.ndarray, triplets: np.ndarray) -> np.ndarray:
    """The 2x2 minors of eq. (4): for centred points ``d`` (``(..., M, 2)``) and triplets ``(T, 3)``, the
    ``(..., T, 3)`` coefficients of ``f(r_0), f(r_1), f(r_2)``."""
    p0, p1, p2 = (d[..., triplets[:, k], :] for k in range(3))
    det = lambda a, b: a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return np.stack([det(p1, p2), det(p2, p0), det(p0, p1)], axis=-1)


def solve_polynomial(d: np.ndarray, triplets: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (1) + (4) for normalised centred points ``d`` (``(..., M, 2)``, batched over centres): returns
    ``(mu, sv)`` with ``mu`` ``(..., degree+1)`` the coefficients of ``f(rho) = sum mu_i rho^i`` scaled to
    ``mu_0 = 1``, and ``sv`` the smallest singular value (the algebraic residual).

    The homogeneous system ``A mu = 0`` is solved by SVD after whitening with the Cholesky factor of
    ``V^T V`` (``V`` the powers of the data radii): the residual is measured relative to the RMS of ``f`` over
    the data rather than to the coefficient norm, so that the trivial answer — a polynomial nearly vanishing at
    the data radii but not at 0 — cannot win once the points are noisy."""
    a = triplet_cofactors(d, triplets)
    rho = np.hypot(d[..., 0], d[..., 1])
    powers = np.arange(degree + 1)
    V = rho[..., triplets][..., None] ** powers  # (..., T, 3, p)
    A = np.einsum("...tm,...tmj->...tj", a, V)
    Vd = rho[..., None] ** powers
    G = np.einsum("...mi,...mj->...ij", Vd, Vd) / rho.shape[-1]
    L = np.linalg.cholesky(G + 1e-14 * np.eye(degree + 1))
    Linv_T = np.swapaxes(np.linalg.inv(L), -1, -2)
    _, s, Vt = np.linalg.svd(A @ Linv_T, full_matrices=False)
    mu = np.einsum("...ij,...j->...i", Linv_T, Vt[..., -1, :])
    if np.any(np.abs(mu[..., 0]) < 1e-9 * np.linalg.norm(mu, axis=-1)):
        raise DegenerateError(
            "the plumbline system gives f(0) = 0: the lines do not determine f near the centre"
        )
    return mu / mu[..., :1], s[..., -1]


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
        raise DegenerateError("the plumbline system for the discrete f is singular (too few lines)") from None
    v = np.ones(K)
    for _ in range(8):
        v = scipy.linalg.cho_solve(factor, G @ v)
        v /= np.sqrt(v @ G @ v)
    if abs(v[0]) < 1e-9 * np.abs(v).max():
        raise DegenerateError(
            "the plumbline system gives f(0) = 0: the lines do not determine f near the centre"
        )
    return v / v[0]


def plumbline(
    lines,
    *,
    model: str = "discrete",
    degree: int = 6,
    center=None,
    image_size: tuple[int, int] | None = None,
    center_search: str = "alternate",
    grid_radius: float = 60.0,
    grid_step: float = 10.0,
    smoothness: float = 1e2,
    max_iter: int = 50,
    tol: float = 1e-3,
    refine: bool = True,
    search_step: float = 4.0,
    min_separation: float | None = None,
    max_triplets: int = 400,
    rng=0,
) -> RadialModel:
    """Calibrate a general radially symmetric camera from line images (Tardif–Sturm–Roy, section 4).

    Parameters
    ----------
    lines : list of (n_i, 2) arrays
        Pixel images of collinear scene points (OpenCV pixel convention), ``n_i >= 3`` each.
    model : {"discrete", "polynomial"}
        Eq. (2) one sample per pixel of radius, or eq. (1) of degree ``degree``.
    degree : int
        Polynomial degree (also used by the grid search of the discrete model). Default 6.
    center : (2,) array, optional
        Initial (or, with ``center_search="none"``, fixed) distortion centre; default the image centre
        ``((w-1)/2, (h-1)/2)`` if ``image_size`` is given, else the middle of the points' bounding box.
    center_search : {"alternate", "grid", "none"}
        ``"alternate"``: section 4.2's alternation (f by eq. 4, then the centre by the linearised eq. 6),
        each step accepted only if it lowers the geometric cost (else halved); ``"grid"``: exhaustive search on
        a grid of step ``grid_step`` px within ``grid_radius`` px of the initial centre (vectorised, polynomial
        f), then the alternation from the best node; ``"none"``: keep ``center``.
    smoothness : float
        Weight of the second-difference term of the discrete model (relative to the data term). Default 1e2.
    max_iter, tol
        Alternation limits: at most ``max_iter`` centre updates, stop when one moves less than ``tol`` px.
    refine : bool
        Polynomial model with a centre search: finish with a non-linear refinement of the centre and the
        coefficients on the Sampson image distance of the points to their lines' curves (:mod:`.refine`,
        ``scipy.optimize.least_squares``), started from the linear solution, the centre kept within 10 px of
        it. ``False`` returns the paper's linear solution. Default True; ignored for the discrete model.
    search_step : float
        Sample spacing (px) of the discrete f while the centre is searched (the final f has one sample per
        pixel, eq. 2); the smoothness prior is scaled to be the same. Default 4.
    min_separation, max_triplets, rng
        Triplet selection (see :func:`prepare_lines`).

    Returns
    -------
    RadialModel
        With ``line_residuals`` (angles, radians, per line), ``cost`` (their sum of squares), ``cost_history``,
        ``center_path`` and ``configuration`` (the search used). ``f(0)`` is the normalising scale (see the
        module docstring): the focal length itself is not determined by lines.

    Raises
    ------
    InputError
        Malformed lines (fewer than 3 points, NaN), fewer lines or points than the unknowns need.
    DegenerateError
        All lines radial (through the centre), or a centre search on lines showing no measurable distortion.

    Examples
    --------
    >>> from selfcal.simulate import random_lines
    >>> s = random_lines("3.5mm-fisheye", 11, 60, rng=0)
    >>> m = plumbline(s.lines, model="polynomial", image_size=(1000, 1000))
    >>> bool(np.hypot(*(m.center - s.camera.center)) < 0.1)
    True
    """
    from .centre import search_center  # centre.py builds on the solvers above

    check_choice(model, MODELS, "model")
    if not (isinstance(degree, (int, np.integer)) and 1 <= degree <= 12):
        raise InputError(f"degree must be an integer in [1, 12], got {degree!r}")
    if center_search not in ("alternate", "grid", "none"):
        raise InputError(f"center_search must be 'alternate', 'grid' or 'none', got {center_search!r}")
    if not (np.isfinite(search_step) and 0 < search_step <= 64):
        raise InputError(f"search_step must be in (0, 64] px, got {search_step}")
    if not (np.isfinite(smoothness) and smoothness >= 0):
        raise InputError(f"smoothness must be >= 0, got {smoothness}")
    ls = prepare_lines(lines, min_separation=min_separation, max_triplets=max_triplets, rng=rng)
    searching = center_search != "none"
    min_lines = 3 if searching else 2
    if ls.n_lines < min_lines:
        raise InputError(
            f"{ls.n_lines} line(s) given; at least {min_lines} are needed "
            f"({'with' if searching else 'without'} a distortion-centre search)"
        )
    unknowns = degree + (2 if searching else 0)
    if ls.triplets.shape[0] < unknowns:
        raise InputError(
            f"only {ls.triplets.shape[0]} usable point triplets (points too close together); {unknowns} unknowns"
        )
    if center is not None:
        c0 = as_points(np.reshape(np.asarray(center, dtype=np.float64), (1, -1)), "center")[0]
    elif image_size is not None:
        c0 = (np.asarray(image_size, dtype=np.float64) - 1) / 2
    else:
        c0 = (ls.points.min(axis=0) + ls.points.max(axis=0)) / 2
    with single_threaded_blas():
        return search_center(
            ls,
            c0,
            model=model,
            degree=int(degree),
            search=center_search,
            grid_radius=float(grid_radius),
            grid_step=float(grid_step),
            smoothness=float(smoothness),
            max_iter=int(max_iter),
            tol=float(tol),
            refine=bool(refine),
            search_step=float(search_step),
        )
