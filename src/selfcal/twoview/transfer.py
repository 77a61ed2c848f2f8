"""Errors of a homography ``x2 ~ H x1``: forward transfer, symmetric transfer and the Sampson (first-order
reprojection) error, pixels. Pure vectorised functions on ``(N, 2)`` arrays."""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_point_pairs
from ..errors import DegenerateError
from ..reasons import Reason

__all__ = ["transfer_errors", "sampson_homography_error"]


def _map(H: np.ndarray, x: np.ndarray) -> np.ndarray:
    y = x @ H[:, :2].T + H[:, 2]
    w = y[:, 2:]
    if np.any(np.abs(w) < 1e-300):
        raise DegenerateError("the homography maps a point to infinity", code=Reason.DEGENERATE_GEOMETRY)
    return y[:, :2] / w


def transfer_errors(H, x1, x2) -> np.ndarray:
    """Forward and backward transfer distances ``|x2 - H x1|`` and ``|x1 - H^-1 x2|``, pixels, ``(N, 2)``.

    Examples
    --------
    >>> import numpy as np
    >>> H = np.diag([2.0, 2.0, 1.0])
    >>> transfer_errors(H, [[1.0, 1.0]], [[2.0, 3.0]])
    array([[1. , 0.5]])
    """
    H = as_matrix(H, "H")
    a, b = as_point_pairs(x1, x2)
    if abs(np.linalg.det(H)) <= 1e-14 * np.linalg.norm(H) ** 3:
        raise DegenerateError("H is singular", code=Reason.DEGENERATE_GEOMETRY)
    fwd = np.linalg.norm(b - _map(H, a), axis=1)
    bwd = np.linalg.norm(a - _map(np.linalg.inv(H), b), axis=1)
    return np.stack([fwd, bwd], axis=1)


def _sampson_h(H: np.ndarray, a: np.ndarray, b: np.ndarray, jacobian: bool = False):
    """``(N, 2)`` whitened algebraic residuals ``r = L^-1 e`` with ``J J^T = L L^T`` (H&Z 4.2.6): their
    squared norm is the Sampson error of each match, first-order equal to its squared reprojection error.

    ``e = (v w - y', x' - u w)`` with ``(x', y', w) = H x1`` and ``J`` its 2x4 derivative by ``(x, y, u,
    v)``; both are linear in ``H``. With ``jacobian`` also ``dr / dH.ravel()`` ``(N, 2, 9)``, analytically:
    ``dr1 = (de1 - dL11 r1) / L11`` and ``dr2 = (de2 - dL21 r1 - L21 dr1 - dL22 r2) / L22``.
    """
    n = len(a)
    u, v = b[:, 0], b[:, 1]
    xh = np.c_[a, np.ones(n)]
    y = xh @ H.T
    w = y[:, 2]
    e1 = v * w - y[:, 1]
    e2 = y[:, 0] - u * w
    zero = np.zeros(n)
    j1 = np.stack([v * H[2, 0] - H[1, 0], v * H[2, 1] - H[1, 1], zero, w], axis=1)
    j2 = np.stack([H[0, 0] - u * H[2, 0], H[0, 1] - u * H[2, 1], -w, zero], axis=1)
    m11 = np.einsum("ij,ij->i", j1, j1)
    m12 = np.einsum("ij,ij->i", j1, j2)
    m22 = np.einsum("ij,ij->i", j2, j2)
    tiny = np.finfo(float).tiny
    L11 = np.sqrt(np.maximum(m11, tiny))
    L21 = m12 / L11
    L22 = np.sqrt(np.maximum(m22 - L21**2, tiny))
    r1 = e1 / L11
    r2 = (e2 - L21 * r1) / L22
    r = np.stack([r1, r2], axis=1)
    if not jacobian:
        return r
    # Derivatives with respect to the 9 entries (row-major), column by column: w = H2 . x1h, so
    # dw = (0,0,0, 0,0,0, x,y,1); j1 = (v H20 - H10, v H21 - H11, 0, w), j2 = (H00 - u H20, H01 - u H21, -w, 0).
    x, y = a[:, 0], a[:, 1]
    one = np.ones(n)
    de1, de2 = np.zeros((n, 9)), np.zeros((n, 9))
    de1[:, 3:6] = -xh
    de1[:, 6:9] = v[:, None] * xh
    de2[:, 0:3] = xh
    de2[:, 6:9] = -u[:, None] * xh
    h11, h22, d12 = np.zeros((n, 9)), np.zeros((n, 9)), np.zeros((n, 9))  # dm11 / 2, dm22 / 2, dm12
    h11[:, 3], h11[:, 4] = -j1[:, 0], -j1[:, 1]
    h11[:, 6], h11[:, 7], h11[:, 8] = v * j1[:, 0] + w * x, v * j1[:, 1] + w * y, w * one
    h22[:, 0], h22[:, 1] = j2[:, 0], j2[:, 1]
    h22[:, 6], h22[:, 7], h22[:, 8] = -u * j2[:, 0] + w * x, -u * j2[:, 1] + w * y, w * one
    d12[:, 0], d12[:, 1], d12[:, 3], d12[:, 4] = j1[:, 0], j1[:, 1], -j2[:, 0], -j2[:, 1]
    d12[:, 6], d12[:, 7] = v * j2[:, 0] - u * j1[:, 0], v * j2[:, 1] - u * j1[:, 1]
    dL11 = h11 / L11[:, None]
    dL21 = (d12 - L21[:, None] * dL11) / L11[:, None]
    dL22 = (h22 - L21[:, None] * dL21) / L22[:, None]
    dr1 = (de1 - dL11 * r1[:, None]) / L11[:, None]
    dr2 = (de2 - dL21 * r1[:, None] - L21[:, None] * dr1 - dL22 * r2[:, None]) / L22[:, None]
    return r, np.stack([dr1, dr2], axis=1)


def sampson_homography_error(H, x1, x2) -> np.ndarray:
    """Sampson distance of each match to ``x2 ~ H x1`` (first-order reprojection error), pixels, ``(N,)``.

    Examples
    --------
    >>> import numpy as np
    >>> H = np.eye(3)
    >>> sampson_homography_error(H, [[0.0, 0.0]], [[2.0, 0.0]])  # corrected points meet half-way
    array([1.41421356])
    """
    H = as_matrix(H, "H")
    a, b = as_point_pairs(x1, x2)
    return np.linalg.norm(_sampson_h(H, a, b), axis=1)
