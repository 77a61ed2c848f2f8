"""First-order covariance of estimated F and H entries (the input of the Kruppa Kalman filter).

At the estimate, the Sampson residuals ``r(p)`` (first-order equal to the reprojection errors of the
maximum-likelihood estimate, so each is ``N(0, sigma^2)``) are differentiated with respect to the minimal
chart ``p`` (7 parameters for F, :mod:`._charts`; 8 for H), giving ``C_p = sigma^2 (J^T J)^-1``. It is
mapped to the 9 entries of the unit-Frobenius-norm matrix by the chart's Jacobian ``G = d vec(M) / dp``:
``C = G C_p G^T`` (9x9, rank 7 for F, 8 for H; ``vec`` is row-major, ``M.ravel()``). This is the
covariance of the maximum-likelihood (``"gold"``, and to first order ``"min-dist"``) estimate; the 8-point
and MIN-LIN estimates are not maximum likelihood and spread more. The Sampson Jacobian is used whatever
the criterion, rather than the criterion's own: the two residuals per match of MIN-DIST (eq. 22) are the
same algebraic error scaled twice, fully correlated, and their ``J^T J`` would halve the variance.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix
from ..errors import DegenerateError
from ..linalg import hartley_normalization
from ..reasons import Reason
from ._charts import Rank2Chart, UnitChart
from ._checks import point_pairs
from .epipolar import _residual_jacobians
from .transfer import _sampson_h

__all__ = ["fundamental_covariance", "homography_covariance"]


def _propagate(r0: np.ndarray, J: np.ndarray, M: np.ndarray, dM: np.ndarray, dof: int, sigma, what: str):
    """``C = G (sigma^2 (J^T J)^-1) G^T`` for residuals ``r0`` with Jacobian ``J`` by the chart, and
    ``G = d(M / |M|) / dp = (I - m m^T) dM / |M|`` from the chart derivative ``dM`` of the matrix ``M``."""
    if sigma is None:
        if dof <= 0:
            raise DegenerateError(
                f"{J.shape[0]} residuals leave no redundancy to estimate the noise of {what}",
                code=Reason.TOO_FEW,
            )
        sigma2 = float(r0 @ r0) / dof
    else:
        sigma2 = float(sigma) ** 2
    w, V = np.linalg.eigh(J.T @ J)
    if w[0] <= 1e-13 * w[-1]:
        raise DegenerateError(
            f"the matches do not determine {what} (its information matrix is singular)",
            code=Reason.DEGENERATE_GEOMETRY,
        )
    nm = np.linalg.norm(M)
    m = M.ravel() / nm
    G = (dM - np.outer(m, m @ dM)) / nm
    C = G @ ((V / w) @ V.T * sigma2) @ G.T
    return 0.5 * (C + C.T)


def fundamental_covariance(F, x1, x2, *, sigma: float | None = None) -> np.ndarray:
    """First-order 9x9 covariance of the entries of ``F / |F|`` (row-major) estimated from the matches.

    Parameters
    ----------
    F : array_like (3, 3)
        The estimate, rank 2, ``x2^T F x1 = 0``.
    x1, x2 : array_like (N, 2), N >= 8
        The inlier matches it was estimated from, pixels.
    sigma : float, optional
        Pixel noise (standard deviation per coordinate). Default: ``sqrt(sum r_i^2 / (N - 7))`` from the
        Sampson residuals.

    Returns
    -------
    ndarray (9, 9)
        Symmetric positive semi-definite, rank 7; ``C @ F.ravel() = 0`` (the norm is fixed).

    Raises
    ------
    DegenerateError
        The matches do not determine F (planar scene, pure rotation: a family of F fits them).

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import two_view
    >>> from selfcal.twoview import fundamental
    >>> s = two_view(rng=0, n_points=100, noise=0.5)
    >>> r = fundamental(s.x1, s.x2, robust=False)
    >>> C = fundamental_covariance(r.F, s.x1, s.x2)
    >>> C.shape, int(np.linalg.matrix_rank(C, tol=1e-12 * np.abs(C).max()))
    ((9, 9), 7)
    """
    F = as_matrix(F, "F")
    a, b = point_pairs(x1, x2, 8)
    return _fundamental_covariance(F, a, b, sigma)


def _fundamental_covariance(F: np.ndarray, a: np.ndarray, b: np.ndarray, sigma=None) -> np.ndarray:
    chart = Rank2Chart(F / np.linalg.norm(F), hartley_normalization(a), hartley_normalization(b))
    p0 = np.zeros(7)
    F_raw, dF = chart.pixel_raw(p0), chart.jacobian(p0)
    r0, dr = _residual_jacobians(F_raw, a, b, "sampson")
    return _propagate(r0, dr @ dF, F_raw, dF, len(a) - 7, sigma, "F")


def homography_covariance(H, x1, x2, *, sigma: float | None = None) -> np.ndarray:
    """First-order 9x9 covariance of the entries of ``H / |H|`` (row-major) estimated from the matches.

    Parameters
    ----------
    H : array_like (3, 3)
        The estimate, ``x2 ~ H x1``.
    x1, x2 : array_like (N, 2), N >= 4
        The inlier matches, pixels.
    sigma : float, optional
        Pixel noise. Default: ``sqrt(sum |r_i|^2 / (2 N - 8))`` from the Sampson residuals.

    Returns
    -------
    ndarray (9, 9)
        Symmetric positive semi-definite, rank 8.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> x1 = rng.uniform(0, 500, (40, 2))
    >>> x2 = x1 + 3.0 + rng.normal(scale=0.5, size=(40, 2))
    >>> from selfcal.twoview import homography
    >>> C = homography_covariance(homography(x1, x2, robust=False).H, x1, x2)
    >>> C.shape
    (9, 9)
    """
    H = as_matrix(H, "H")
    a, b = point_pairs(x1, x2, 4)
    return _homography_covariance(H, a, b, sigma)


def _homography_covariance(H: np.ndarray, a: np.ndarray, b: np.ndarray, sigma=None) -> np.ndarray:
    chart = UnitChart(H, hartley_normalization(a), hartley_normalization(b))

    p0 = np.zeros(8)
    H_pix, dH = chart.pixel(p0), chart.jacobian(p0)
    r0, dr = _sampson_h(H_pix, a, b, jacobian=True)
    return _propagate(r0.ravel(), dr.reshape(-1, 9) @ dH, H_pix, dH, 2 * len(a) - 8, sigma, "H")
