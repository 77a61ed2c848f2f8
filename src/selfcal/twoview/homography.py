"""Estimators of a homography ``x2 ~ H x1`` from point matches: the normalised DLT (H&Z algorithm 4.2) and
its non-linear refinement over a minimal 8-parameter chart of unit-norm matrices, by the Sampson
(first-order reprojection) error or the gold standard (reprojection error with corrected points).

Convention: ``x1``, ``x2`` are ``(N, 2)`` pixels (OpenCV: the centre of the top-left pixel is ``(0, 0)``);
every returned ``H`` has unit Frobenius norm and its largest-magnitude entry positive.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix

from ..errors import DegenerateError, InputError
from ..linalg import hartley_normalization, homogeneous
from ..reasons import Reason
from ._charts import UnitChart
from ._checks import point_pairs
from .fundamental import _right_singular, unit_signed
from .transfer import _sampson_h

__all__ = ["H_METHODS", "homography_dlt", "refine_homography"]

H_METHODS = ("dlt", "sampson", "gold")


def homography_dlt(x1, x2) -> np.ndarray:
    """Normalised direct linear transform: ``x2 x (H x1) = 0`` in least squares, Hartley coordinates.

    Parameters
    ----------
    x1, x2 : array_like (N, 2), N >= 4
        Matching pixels, ``x2 ~ H x1``.

    Returns
    -------
    ndarray (3, 3)
        ``H``, unit Frobenius norm, largest entry positive.

    Raises
    ------
    InputError
        Fewer than 4 matches, NaN, mismatched shapes.
    DegenerateError
        Coincident or collinear points, or a singular solution.

    Examples
    --------
    >>> import numpy as np
    >>> H = np.array([[1.1, 0.1, 5.0], [-0.05, 0.9, 2.0], [1e-4, 2e-4, 1.0]])
    >>> x1 = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0], [100.0, 100.0], [50.0, 20.0]])
    >>> y = np.c_[x1, np.ones(5)] @ H.T
    >>> bool(np.allclose(homography_dlt(x1, y[:, :2] / y[:, 2:]), H / np.linalg.norm(H)))
    True
    """
    a, b = point_pairs(x1, x2, 4)
    return _dlt(a, b)


def _dlt(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    T1, T2 = hartley_normalization(a), hartley_normalization(b)
    x1n = homogeneous(a) @ T1.T
    x2n = homogeneous(b) @ T2.T
    n = len(a)
    z = np.zeros((n, 3))
    u, v = x2n[:, :1], x2n[:, 1:2]
    A = np.vstack([np.hstack([z, -x1n, v * x1n]), np.hstack([x1n, z, -u * x1n])])
    Hn = _right_singular(A)[-1].reshape(3, 3)
    H = np.linalg.inv(T2) @ Hn @ T1
    sv = np.linalg.svd(Hn, compute_uv=False)
    if sv[2] <= 1e-10 * sv[0]:
        raise DegenerateError(
            "the matches determine a singular homography (points on a line in one image)",
            code=Reason.DEGENERATE_GEOMETRY,
        )
    return unit_signed(H)


def _gold_residuals(chart: UnitChart, a: np.ndarray, b: np.ndarray, q: np.ndarray) -> np.ndarray:
    n = len(a)
    xh = q[8:].reshape(n, 2)
    H = chart.pixel(q[:8])
    y = xh @ H[:, :2].T + H[:, 2]
    return np.concatenate([(a - xh).ravel(), (b - y[:, :2] / y[:, 2:]).ravel()])


def _gold_sparsity(n: int) -> coo_matrix:
    """``x1 - x1hat`` depends on its own coordinate; ``x2 - H x1hat`` on H's 8 and its point's 2 unknowns."""
    rows_x = np.arange(2 * n)
    rows_t = np.repeat(2 * n + np.arange(2 * n), 10)
    own = np.repeat(8 + np.arange(2 * n).reshape(n, 2), 2, axis=0)
    cols_t = np.hstack([np.tile(np.arange(8), (2 * n, 1)), own])
    rows = np.concatenate([rows_x, rows_t])
    cols = np.concatenate([8 + rows_x, cols_t.ravel()])
    return coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(4 * n, 8 + 2 * n))


def refine_homography(x1, x2, H0, *, method: str = "sampson", max_nfev: int | None = None) -> np.ndarray:
    """Minimise a geometric error of ``x2 ~ H x1`` over the minimal chart at ``H0`` (scipy ``least_squares``).

    Parameters
    ----------
    x1, x2 : array_like (N, 2), N >= 4
        Matching pixels (inliers).
    H0 : array_like (3, 3)
        Starting point (e.g. :func:`homography_dlt`), non-singular.
    method : {"sampson", "gold"}, default "sampson"
        ``"sampson"``: the Sampson error (2 whitened algebraic residuals per match, first-order equal to the
        reprojection error; 8 unknowns). ``"gold"``: maximum likelihood, ``sum |x1 - x1hat|^2 + |x2 - H
        x1hat|^2`` over H and the corrected points (``8 + 2N`` unknowns, sparse Jacobian).
    max_nfev : int, optional
        Evaluation budget of ``least_squares``.

    Returns
    -------
    ndarray (3, 3)
        Refined ``H``, unit Frobenius norm, largest entry positive.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> x1 = rng.uniform(0, 500, (30, 2))
    >>> x2 = x1 + [10.0, -4.0] + rng.normal(scale=0.5, size=(30, 2))
    >>> H = refine_homography(x1, x2, homography_dlt(x1, x2))
    >>> bool(np.allclose(H[:2, 2] / H[2, 2], [10.0, -4.0], atol=0.5))
    True
    """
    a, b = point_pairs(x1, x2, 4)
    H0 = np.asarray(H0, dtype=np.float64)
    if H0.shape != (3, 3) or not np.all(np.isfinite(H0)):
        raise InputError(f"H0 must be a finite 3x3 array, got shape {H0.shape}")
    if method not in ("sampson", "gold"):
        raise InputError(f"method must be 'sampson' or 'gold', got {method!r}")
    sv = np.linalg.svd(H0, compute_uv=False)
    if sv[2] <= 1e-12 * sv[0]:
        raise InputError("H0 must be non-singular")
    return _refine_h(a, b, H0, method, max_nfev)


def _refine_h(a: np.ndarray, b: np.ndarray, H0: np.ndarray, method: str, max_nfev: int | None = None):
    chart = UnitChart(H0, hartley_normalization(a), hartley_normalization(b))
    if method == "gold":
        q0 = np.concatenate([np.zeros(8), a.ravel()])
        res = least_squares(
            lambda q: _gold_residuals(chart, a, b, q),
            q0,
            jac_sparsity=_gold_sparsity(len(a)),
            method="trf",
            tr_solver="lsmr",
            x_scale="jac",
            max_nfev=max_nfev,
        )
        p = res.x[:8]
    else:
        fun = lambda p: _sampson_h(chart.pixel(p), a, b).ravel()
        jac = lambda p: _sampson_h(chart.pixel(p), a, b, jacobian=True)[1].reshape(-1, 9) @ chart.jacobian(p)
        p = least_squares(fun, np.zeros(8), jac=jac, method="lm", x_scale="jac", max_nfev=max_nfev).x
    return unit_signed(chart.pixel(p))
