"""Epipolar geometry of a fundamental matrix: epipoles (eq. 9 of Luong–Faugeras), epipolar lines
(``l2 = F x1``, ``l1 = F^T x2``), point-to-epipolar-line distances (the terms of eq. 22) and the Sampson
(first-order geometric) distance.

Convention: ``x2^T F x1 = 0`` for matching pixels ``x1`` (first image) and ``x2`` (second image); pixel
coordinates as OpenCV (centre of the top-left pixel is ``(0, 0)``).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_point_pairs, as_points
from ..errors import DegenerateError, InputError
from ..linalg import homogeneous
from ..reasons import Reason

__all__ = ["epipoles", "epipolar_lines", "epipolar_distances", "symmetric_epipolar_rms", "sampson_distance"]


def epipoles(F) -> tuple[np.ndarray, np.ndarray]:
    """The epipoles ``e1`` (``F e1 = 0``) and ``e2`` (``F^T e2 = 0``) of eq. (9), homogeneous unit 3-vectors.

    They are the right and left null vectors of ``F``; an epipole at infinity (pure translation parallel to
    the image plane) has a zero last coordinate, so they are returned homogeneous. Divide by ``e[2]`` for
    pixels when it is non-zero.

    Parameters
    ----------
    F : array_like (3, 3)
        Fundamental matrix, ``x2^T F x1 = 0``.

    Returns
    -------
    e1, e2 : ndarray (3,)
        Epipole in the first and in the second image, unit norm, sign chosen so that the last non-zero
        coordinate is positive.

    Examples
    --------
    >>> import numpy as np
    >>> F = np.array([[0.0, -1.0, 2.0], [1.0, 0.0, -3.0], [-2.0, 3.0, 0.0]])  # [t]_x, t = (3, 2, 1)
    >>> e1, e2 = epipoles(F)
    >>> np.round(e1 / e1[2], 6)
    array([3., 2., 1.])
    """
    F = as_matrix(F, "F")
    U, S, Vt = np.linalg.svd(F)
    if S[0] == 0:
        raise InputError("F is the zero matrix")
    if S[1] < 1e-12 * S[0]:
        raise DegenerateError(
            f"F has rank {int(S[0] > 0)}, not 2: its epipoles are not defined",
            code=Reason.DEGENERATE_GEOMETRY,
        )
    return _signed(Vt[2]), _signed(U[:, 2])


def _signed(e: np.ndarray) -> np.ndarray:
    k = np.flatnonzero(np.abs(e) > 1e-15 * np.abs(e).max())[-1]
    return e * np.sign(e[k])


def epipolar_lines(F, x, *, image: int = 2) -> np.ndarray:
    """Epipolar lines of points, normalised so that ``a^2 + b^2 = 1`` (then ``l . (u, v, 1)`` is a distance).

    Parameters
    ----------
    F : array_like (3, 3)
        Fundamental matrix, ``x2^T F x1 = 0``.
    x : array_like (N, 2)
        Points, pixels.
    image : {2, 1}, default 2
        ``2``: ``x`` are first-image points, their lines ``F x`` in the second image; ``1``: ``x`` are
        second-image points, their lines ``F^T x`` in the first image.

    Returns
    -------
    ndarray (N, 3)
        Lines ``(a, b, c)`` with ``a u + b v + c = 0``.

    Examples
    --------
    >>> import numpy as np
    >>> F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # horizontal translation
    >>> epipolar_lines(F, [[10.0, 5.0]])  # the row v = 5 in the second image
    array([[ 0., -1.,  5.]])
    """
    F = as_matrix(F, "F")
    x = as_points(x, "x")
    if image not in (1, 2):
        raise InputError(f"image must be 1 or 2, got {image!r}")
    lines = homogeneous(x) @ (F.T if image == 2 else F)
    n = np.hypot(lines[:, 0], lines[:, 1])
    if np.any(n == 0):
        raise DegenerateError(
            "a point is at an epipole: its epipolar line is not defined", code=Reason.DEGENERATE_GEOMETRY
        )
    return lines / n[:, None]


def _algebraic(F: np.ndarray, x1: np.ndarray, x2: np.ndarray):
    """``x2^T F x1`` and the lines ``l2 = F x1``, ``l1 = F^T x2`` for validated ``(N, 2)`` arrays."""
    l2 = x1 @ F[:, :2].T + F[:, 2]
    l1 = x2 @ F[:2, :] + F[2, :]
    e = np.einsum("ij,ij->i", x2, l2[:, :2]) + l2[:, 2]
    return e, l1, l2


def _distances(F: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """``(N, 2)`` distances of ``x1`` to ``F^T x2`` and of ``x2`` to ``F x1`` (no validation)."""
    e, l1, l2 = _algebraic(F, x1, x2)
    n1 = np.hypot(l1[:, 0], l1[:, 1])
    n2 = np.hypot(l2[:, 0], l2[:, 1])
    tiny = np.finfo(float).tiny
    return np.abs(e)[:, None] / np.maximum(np.stack([n1, n2], axis=1), tiny)


def _sampson(F: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Signed Sampson distance (no validation)."""
    e, l1, l2 = _algebraic(F, x1, x2)
    g = np.sqrt(l1[:, 0] ** 2 + l1[:, 1] ** 2 + l2[:, 0] ** 2 + l2[:, 1] ** 2)
    return e / np.maximum(g, np.finfo(float).tiny)


def _residual_jacobians(F: np.ndarray, x1: np.ndarray, x2: np.ndarray, kind: str, jacobian: bool = True):
    """Signed residuals and (with ``jacobian``) their derivatives by ``F.ravel()`` (row-major), analytically.

    ``kind``: ``"sampson"`` -> ``(N,)`` and ``(N, 9)``; ``"distances"`` -> ``(2N,)`` (``d1``, ``d2`` per
    match, interleaved as :func:`_distances` ``.ravel()``) and ``(2N, 9)``.
    With ``e = x2^T F x1``, ``l2 = F x1``, ``l1 = F^T x2``: ``de/dF_ij = x2_i x1_j``,
    ``d l2x / dF_ij = [i = 0] x1_j``, ``d l1x / dF_ij = x2_i [j = 0]`` (and likewise for y).
    """
    e, l1, l2 = _algebraic(F, x1, x2)
    tiny = np.finfo(float).tiny
    n1sq = np.maximum(l1[:, 0] ** 2 + l1[:, 1] ** 2, tiny)
    n2sq = np.maximum(l2[:, 0] ** 2 + l2[:, 1] ** 2, tiny)
    if kind == "sampson":
        g = np.sqrt(n1sq + n2sq)
        r = e / g
    else:
        n1, n2 = np.sqrt(n1sq), np.sqrt(n2sq)
        d1, d2 = e / n1, e / n2
        r = np.stack([d1, d2], axis=1).ravel()
    if not jacobian:
        return r
    n = len(x1)
    h1 = np.ones((n, 3))
    h1[:, :2] = x1
    h2 = np.ones((n, 3))
    h2[:, :2] = x2
    de = (h2[:, :, None] * h1[:, None, :]).reshape(n, 9)
    dn2 = np.zeros((n, 3, 3))  # d(|l2|^2) / dF / 2: rows i = 0, 1 of F carry l2x, l2y
    dn2[:, :2, :] = l2[:, :2, None] * h1[:, None, :]
    dn1 = np.zeros((n, 3, 3))  # d(|l1|^2) / dF / 2: columns j = 0, 1 carry l1x, l1y
    dn1[:, :, :2] = h2[:, :, None] * l1[:, None, :2]
    dn1, dn2 = dn1.reshape(n, 9), dn2.reshape(n, 9)
    if kind == "sampson":
        return r, de / g[:, None] - (r / g**2)[:, None] * (dn1 + dn2)
    J1 = de / n1[:, None] - (d1 / n1sq)[:, None] * dn1
    J2 = de / n2[:, None] - (d2 / n2sq)[:, None] * dn2
    return r, np.stack([J1, J2], axis=1).reshape(2 * n, 9)


def epipolar_distances(F, x1, x2) -> np.ndarray:
    """Distances of each point to the epipolar line of its match, pixels (the two terms of eq. 22).

    Parameters
    ----------
    F : array_like (3, 3)
        Fundamental matrix, ``x2^T F x1 = 0``.
    x1, x2 : array_like (N, 2)
        Matching pixels.

    Returns
    -------
    ndarray (N, 2)
        Column 0: ``d(x1, F^T x2)`` in the first image; column 1: ``d(x2, F x1)`` in the second.

    Examples
    --------
    >>> import numpy as np
    >>> F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    >>> epipolar_distances(F, [[0.0, 5.0]], [[3.0, 7.0]])
    array([[2., 2.]])
    """
    F = as_matrix(F, "F")
    a, b = as_point_pairs(x1, x2)
    return _distances(F, a, b)


def symmetric_epipolar_rms(F, x1, x2) -> float:
    """RMS over the matches of the symmetric epipolar distance ``sqrt((d1^2 + d2^2) / 2)``, pixels."""
    d = epipolar_distances(F, x1, x2)
    return float(np.sqrt(np.mean(d**2)))


def sampson_distance(F, x1, x2) -> np.ndarray:
    """Sampson distance ``|x2^T F x1| / sqrt(l1x^2 + l1y^2 + l2x^2 + l2y^2)``, pixels, ``(N,)``.

    It is the first-order distance of the 4-vector ``(x1, x2)`` to the variety ``x2^T F x1 = 0``, i.e. the
    first-order approximation of the reprojection error of the maximum-likelihood (gold standard) estimate.

    Examples
    --------
    >>> import numpy as np
    >>> F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    >>> round(float(sampson_distance(F, [[0.0, 5.0]], [[3.0, 7.0]])[0]), 6)  # gap 2 shared by 2 points
    1.414214
    """
    F = as_matrix(F, "F")
    a, b = as_point_pairs(x1, x2)
    return np.abs(_sampson(F, a, b))
