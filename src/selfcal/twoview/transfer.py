"""Errors of a homography ``x2 ~ H x1``: forward transfer, symmetric transfer and the Sampson (first-order
reprojection) error, pixels. Pure vectorised functions on ``(N, 2)`` arrays."""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_point_pairs
from ..errors import DegenerateError

__all__ = ["transfer_errors", "sampson_homography_error"]


def _map(H: np.ndarray, x: np.ndarray) -> np.ndarray:
    y = x @ H[:, :2].T + H[:, 2]
    w = y[:, 2:]
    if np.any(np.abs(w) < 1e-300):
        raise DegenerateError("the homography maps a point to infinity")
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
        raise DegenerateError("H is singular")
    fwd = np.linalg.norm(b - _map(H, a), axis=1)
    bwd = np.linalg.norm(a - _map(np.linalg.inv(H), b), axis=1)
    return np.stack([fwd, bwd], axis=1)


def _sampson_h(H: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(N, 2)`` whitened algebraic residuals ``L^-1 e`` with ``J J^T = L L^T`` (H&Z 4.2.6): their squared
    norm is the Sampson error of each match, which is first-order equal to its squared reprojection error."""
    y = a @ H[:, :2].T + H[:, 2]
    u, v = b[:, 0], b[:, 1]
    e1 = v * y[:, 2] - y[:, 1]
    e2 = y[:, 0] - u * y[:, 2]
    # Jacobians of (e1, e2) with respect to (x, y, u, v).
    j1 = np.stack([v * H[2, 0] - H[1, 0], v * H[2, 1] - H[1, 1], np.zeros_like(u), y[:, 2]], axis=1)
    j2 = np.stack([H[0, 0] - u * H[2, 0], H[0, 1] - u * H[2, 1], -y[:, 2], np.zeros_like(u)], axis=1)
    p11 = np.einsum("ij,ij->i", j1, j1)
    p12 = np.einsum("ij,ij->i", j1, j2)
    p22 = np.einsum("ij,ij->i", j2, j2)
    tiny = np.finfo(float).tiny
    L11 = np.sqrt(np.maximum(p11, tiny))
    L21 = p12 / L11
    L22 = np.sqrt(np.maximum(p22 - L21**2, tiny))
    r1 = e1 / L11
    return np.stack([r1, (e2 - L21 * r1) / L22], axis=1)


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
