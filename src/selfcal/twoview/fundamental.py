"""Estimators of the fundamental matrix from point matches: the normalised 8-point algorithm, the 7-point
minimal solver (its one or three candidates), and the non-linear criteria of Luong–Faugeras section 4.1 —
MIN-LIN (eq. 21, algebraic), MIN-DIST (eq. 22, symmetric point-to-epipolar-line distance) — and the gold
standard (maximum likelihood: reprojection error with corrected points), all over the minimal rank-2
chart of :mod:`._charts`.

Convention: ``x2^T F x1 = 0``; ``x1``, ``x2`` are ``(N, 2)`` pixels (OpenCV: the centre of the top-left
pixel is ``(0, 0)``); every returned ``F`` has rank 2, unit Frobenius norm and its largest-magnitude entry
positive.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix

from ..errors import DegenerateError, InputError
from ..linalg import hartley_normalization, homogeneous
from ..reasons import Reason
from ._charts import Rank2Chart
from ._checks import point_pairs
from .epipolar import _algebraic, _residual_jacobians

__all__ = ["METHODS", "eight_point", "seven_point", "refine_fundamental"]

METHODS = ("8point", "min-lin", "min-dist", "gold")


def unit_signed(M: np.ndarray) -> np.ndarray:
    """``M`` scaled to unit Frobenius norm with its largest-magnitude entry positive (a fixed representative
    of the projective class, as :func:`selfcal.simulate.fundamental_from_motion` uses)."""
    M = M / np.linalg.norm(M)
    return M * np.sign(M.flat[np.argmax(np.abs(M))])


def _design(x1n: np.ndarray, x2n: np.ndarray) -> np.ndarray:
    """Rows ``kron(x2, x1)`` so that ``A @ F.ravel() = x2^T F x1``."""
    return (x2n[:, :, None] * x1n[:, None, :]).reshape(len(x1n), 9)


def _right_singular(A: np.ndarray) -> np.ndarray:
    """All right singular vectors (rows, by decreasing singular value) of an ``(N, k)`` matrix.

    From the eigenvectors of the ``k x k`` Gram matrix: a tall LAPACK SVD is far slower (and spawns BLAS
    threads) for the same null vector, whose accuracy depends only on the gap to the next singular value.
    """
    return np.linalg.eigh(A.T @ A)[1][:, ::-1].T


def _normalized(x1: np.ndarray, x2: np.ndarray):
    T1, T2 = hartley_normalization(x1), hartley_normalization(x2)
    return T1, T2, homogeneous(x1) @ T1.T, homogeneous(x2) @ T2.T


def _rank2_projection(F: np.ndarray) -> np.ndarray:
    U, S, Vt = np.linalg.svd(F)
    return (U * np.array([S[0], S[1], 0.0])) @ Vt


def eight_point(x1, x2) -> np.ndarray:
    """Normalised 8-point algorithm (Hartley 1997): linear least squares of ``x2^T F x1`` in Hartley
    coordinates, rank 2 enforced by zeroing the smallest singular value.

    Parameters
    ----------
    x1, x2 : array_like (N, 2), N >= 8
        Matching pixels, ``x2^T F x1 = 0``.

    Returns
    -------
    ndarray (3, 3)
        ``F``, rank 2, unit Frobenius norm.

    Raises
    ------
    InputError
        Fewer than 8 matches, NaN, mismatched shapes.
    DegenerateError
        Coincident or collinear points.

    Examples
    --------
    >>> from selfcal.simulate import two_view
    >>> s = two_view(rng=1, n_points=20)
    >>> bool(abs(abs((eight_point(s.x1, s.x2) * s.F).sum()) - 1) < 1e-8)
    True
    """
    a, b = point_pairs(x1, x2, 8)
    return _eight_point(a, b)


def _eight_point(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    T1, T2, x1n, x2n = _normalized(a, b)
    f = _right_singular(_design(x1n, x2n))[-1]
    return unit_signed(T2.T @ _rank2_projection(f.reshape(3, 3)) @ T1)


def seven_point(x1, x2) -> list[np.ndarray]:
    """The 7-point minimal solver: the 1 or 3 rank-2 matrices in the 2-D null space of the epipolar equations.

    With ``F = F1 + t F2`` spanning the null space (of 7 equations, or the least-squares 2-D null space of
    more), ``det F = 0`` is a cubic in ``t`` whose real roots give the candidates.

    Parameters
    ----------
    x1, x2 : array_like (N, 2), N >= 7
        Matching pixels, ``x2^T F x1 = 0``.

    Returns
    -------
    list of ndarray (3, 3)
        The real candidates, each rank 2, unit Frobenius norm, sorted by their algebraic residual.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import two_view
    >>> s = two_view(rng=2, n_points=7)
    >>> Fs = seven_point(s.x1, s.x2)
    >>> bool(min(1 - abs((F * s.F).sum()) for F in Fs) < 1e-9)
    True
    """
    a, b = point_pairs(x1, x2, 7)
    T1, T2, x1n, x2n = _normalized(a, b)
    A = _design(x1n, x2n)
    Vt = _right_singular(A)
    F1, F2 = Vt[-1].reshape(3, 3), Vt[-2].reshape(3, 3)
    # det(cos(u) F1 + sin(u) F2) is a homogeneous cubic in (cos u, sin u); sample it at four angles and solve.
    u = np.array([0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4])
    c, s = np.cos(u), np.sin(u)
    dets = np.array([np.linalg.det(ci * F1 + si * F2) for ci, si in zip(c, s, strict=True)])
    coef = np.linalg.solve(np.stack([c**3, c**2 * s, c * s**2, s**3], axis=1), dets)
    # Roots in t = tan(u); a vanishing s^3 coefficient means F2 itself (u = pi/2) is a root.
    cands = []
    scale = np.abs(coef).max()
    if scale == 0:
        raise DegenerateError(
            "the 7 matches leave a pencil of rank-2 fundamental matrices (no unique solution)",
            code=Reason.DEGENERATE_GEOMETRY,
        )
    if abs(coef[3]) < 1e-12 * scale:
        cands.append(F2)
    for t in np.roots(coef[::-1]):
        if abs(t.imag) <= 1e-8 * max(1.0, abs(t)):
            cands.append(F1 + t.real * F2)
    out = [unit_signed(T2.T @ _rank2_projection(F) @ T1) for F in cands]
    h1, h2 = homogeneous(a), homogeneous(b)
    return sorted(out, key=lambda F: float(np.abs(np.einsum("ij,jk,ik->i", h2, F, h1)).sum()))


def _objective(method: str, chart: Rank2Chart, a: np.ndarray, b: np.ndarray):
    """Residual function of ``p`` for the dense criteria and its analytic Jacobian (``dr/dF`` in closed form
    times the chart's 9x7 derivative)."""
    if method == "min-lin":
        x1n, x2n = homogeneous(a) @ chart.T1.T, homogeneous(b) @ chart.T2.T
        D = _design(x1n, x2n)
        return (lambda p: D @ chart.normalized(p).ravel()), (lambda p: D @ chart.jacobian(p, raw=False))
    kind = {"min-dist": "distances", "sampson": "sampson"}[method]
    fun = lambda p: _residual_jacobians(chart.pixel_raw(p), a, b, kind, jacobian=False)

    def jac(p):
        return _residual_jacobians(chart.pixel_raw(p), a, b, kind)[1] @ chart.jacobian(p)

    return fun, jac


def _gold_residuals(chart: Rank2Chart, a: np.ndarray, b: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Reprojection residuals of the gold standard: ``x1 - x1hat`` and the distance of ``x2`` to the
    epipolar line of ``x1hat`` (the best ``x2hat`` is the foot of that perpendicular, so it is eliminated)."""
    n = len(a)
    xh = q[7:].reshape(n, 2)
    d = _algebraic(chart.pixel_raw(q[:7]), xh, b)
    e, l2 = d[0], d[2]
    return np.concatenate([(a - xh).ravel(), e / np.hypot(l2[:, 0], l2[:, 1])])


def _gold_jacobian(chart: Rank2Chart, a: np.ndarray, b: np.ndarray, q: np.ndarray) -> csr_matrix:
    """Sparse analytic Jacobian of :func:`_gold_residuals`: ``x1 - x1hat`` depends on its own coordinate
    (-1); each distance ``d = e / |l2|`` on the 7 chart parameters (``dd/dF`` times the chart derivative)
    and on its own ``x1hat``: ``dd/dx1hat_k = l1_k / |l2| - e (l2x F_0k + l2y F_1k) / |l2|^3``."""
    n = len(a)
    xh = q[7:].reshape(n, 2)
    F = chart.pixel_raw(q[:7])
    e, l1, l2 = _algebraic(F, xh, b)
    n2sq = np.maximum(l2[:, 0] ** 2 + l2[:, 1] ** 2, np.finfo(float).tiny)
    n2 = np.sqrt(n2sq)
    dF = _residual_jacobians(F, xh, b, "distances")[1][1::2] @ chart.jacobian(q[:7])  # d2 rows, (n, 7)
    dx = l1[:, :2] / n2[:, None] - (e / (n2sq * n2))[:, None] * (l2[:, :1] * F[0, :2] + l2[:, 1:2] * F[1, :2])
    rows_x = np.arange(2 * n)
    rows_d = np.repeat(2 * n + np.arange(n), 9)
    cols_d = np.hstack([np.tile(np.arange(7), (n, 1)), 7 + np.arange(2 * n).reshape(n, 2)])
    rows = np.concatenate([rows_x, rows_d])
    cols = np.concatenate([7 + rows_x, cols_d.ravel()])
    data = np.concatenate([-np.ones(2 * n), np.hstack([dF, dx]).ravel()])
    return csr_matrix((data, (rows, cols)), shape=(3 * n, 7 + 2 * n))


def _sampson_corrected(F: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """First-order (Sampson) correction of the first-image points towards ``x2^T F x1 = 0``."""
    e, l1, l2 = _algebraic(F, a, b)
    g2 = l1[:, 0] ** 2 + l1[:, 1] ** 2 + l2[:, 0] ** 2 + l2[:, 1] ** 2
    return a - (e / g2)[:, None] * l1[:, :2]


def refine_fundamental(x1, x2, F0, *, method: str = "min-dist", max_nfev: int | None = None) -> np.ndarray:
    """Minimise one criterion over the minimal rank-2 chart at ``F0`` (scipy ``least_squares``).

    Parameters
    ----------
    x1, x2 : array_like (N, 2), N >= 8
        Matching pixels (inliers), ``x2^T F x1 = 0``.
    F0 : array_like (3, 3)
        Starting point, rank 2 (e.g. :func:`eight_point`).
    method : {"min-dist", "min-lin", "gold", "sampson"}, default "min-dist"
        ``"min-lin"``: eq. (21), ``sum (x2^T F x1)^2`` with ``||F|| = 1``, in Hartley coordinates (where
        the criterion is well conditioned). ``"min-dist"``: eq. (22), ``sum d(x2, F x1)^2 + d(x1, F^T
        x2)^2`` in pixels. ``"gold"``: maximum likelihood under isotropic Gaussian noise, ``sum |x1 -
        x1hat|^2 + |x2 - x2hat|^2`` over F and corrected points; ``x2hat`` is eliminated in closed form
        (the foot of the perpendicular on the epipolar line of ``x1hat``), leaving ``7 + 2N`` unknowns with a
        sparse Jacobian. ``"sampson"``: its first-order approximation.
    max_nfev : int, optional
        Evaluation budget of ``least_squares`` (its default when ``None``).

    Returns
    -------
    ndarray (3, 3)
        Refined ``F``, rank 2, unit Frobenius norm, largest entry positive.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import two_view
    >>> s = two_view(rng=3, n_points=60, noise=0.5)
    >>> F = refine_fundamental(s.x1, s.x2, eight_point(s.x1, s.x2), method="gold")
    >>> bool(np.linalg.matrix_rank(F, tol=1e-9) == 2)
    True
    """
    a, b = point_pairs(x1, x2, 8)
    F0 = np.asarray(F0, dtype=np.float64)
    if F0.shape != (3, 3) or not np.all(np.isfinite(F0)):
        raise InputError(f"F0 must be a finite 3x3 array, got shape {F0.shape}")
    if method not in ("min-lin", "min-dist", "gold", "sampson"):
        raise InputError(f"method must be 'min-lin', 'min-dist', 'gold' or 'sampson', got {method!r}")
    S = np.linalg.svd(F0, compute_uv=False)
    if S[1] <= 1e-12 * S[0]:
        raise InputError("F0 must have rank 2")
    return _refine(a, b, F0, method, max_nfev)


def _refine(
    a: np.ndarray, b: np.ndarray, F0: np.ndarray, method: str, max_nfev: int | None = None
) -> np.ndarray:
    chart = Rank2Chart(F0, hartley_normalization(a), hartley_normalization(b))
    if method == "gold":
        q0 = np.concatenate([np.zeros(7), _sampson_corrected(chart.pixel_raw(np.zeros(7)), a, b).ravel()])
        res = least_squares(
            lambda q: _gold_residuals(chart, a, b, q),
            q0,
            jac=lambda q: _gold_jacobian(chart, a, b, q),
            method="trf",
            tr_solver="lsmr",
            x_scale="jac",
            max_nfev=max_nfev,
        )
        p = res.x[:7]
    else:
        fun, jac = _objective(method, chart, a, b)
        p = least_squares(fun, np.zeros(7), jac=jac, method="lm", x_scale="jac", max_nfev=max_nfev).x
    return unit_signed(chart.pixel(p))
