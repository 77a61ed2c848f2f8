"""The Seo–Hong equations of a rotating camera with per-frame intrinsics, vectorised over candidate principal
points: conditioning of the homographies, the principal-point-free homographies of section 3, the linear scale
factors of eqs. (4)–(6) (and (9)–(10) when the aspect ratio is known), the rotations of eq. (7) and the
orthogonality error of eq. (8).

Convention: ``H_k`` maps frame 0 to frame k, ``x_k ~ H_k x_0`` with ``H_k = K_k R_k K_0^-1`` (eq. 1), zero skew.
All functions here work in *conditioned* coordinates ``x_n = T x`` (:func:`conditioner`), in which the image centre
is the origin and a unit is ``max(w, h)`` pixels; a conditioned calibration matrix is ``T K``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "conditioner",
    "principal_point_free",
    "scale_factors",
    "rotations_eq7",
    "orthogonality_error",
]


def conditioner(image_size) -> np.ndarray:
    """``T`` (3x3) taking pixels to conditioned coordinates: origin at the image centre, unit ``max(w, h)`` px."""
    w, h = image_size
    s = float(max(w, h))
    return np.array([[1.0 / s, 0.0, -0.5 * (w - 1) / s], [0.0, 1.0 / s, -0.5 * (h - 1) / s], [0.0, 0.0, 1.0]])


def principal_point_free(Hn: np.ndarray, pp: np.ndarray) -> np.ndarray:
    """``Hbar_k = C_k^-1 H_k C_0`` (section 3) with ``C = [[1, 0, x], [0, 1, y], [0, 0, 1]]``, unit Frobenius norm.

    Parameters
    ----------
    Hn : (N, 3, 3) homographies frame 0 -> frame k (conditioned coordinates).
    pp : (..., N + 1, 2) principal points of frames 0..N (conditioned coordinates).

    Returns
    -------
    (..., N, 3, 3) ``Hbar_k = Kbar_k R_k Kbar_0^-1`` up to scale, ``Kbar = diag(alpha, beta, 1)``.
    """
    x0 = pp[..., 0:1, 0, None]  # (..., 1, 1)
    y0 = pp[..., 0:1, 1, None]
    xk = pp[..., 1:, 0, None]  # (..., N, 1)
    yk = pp[..., 1:, 1, None]
    r0, r1, r2 = Hn[:, 0, :], Hn[:, 1, :], Hn[:, 2, :]  # (N, 3)
    A = np.stack(np.broadcast_arrays(r0 - xk * r2, r1 - yk * r2, r2 + 0.0 * xk), axis=-2)  # C_k^-1 H_k
    col2 = A[..., 0] * x0 + A[..., 1] * y0 + A[..., 2]  # (A C_0)[:, 2]
    Hbar = np.concatenate([A[..., :2], col2[..., None]], axis=-1)
    return Hbar / np.linalg.norm(Hbar, axis=(-2, -1), keepdims=True)


def scale_factors(Hbar: np.ndarray, aspect: float | None = None, row_weights: np.ndarray | None = None):
    """The scale factors ``alpha_k^2, beta_k^2`` of frames 0..N from principal-point-free homographies.

    ``alpha_0^2, beta_0^2`` solve eq. (4) stacked over all homographies in least squares; ``alpha_k^2, beta_k^2``
    follow from eqs. (5)–(6). With a known ``aspect = alpha / beta`` eq. (4) becomes the one-unknown eq. (9),
    ``f_0^2 (M @ [aspect^2, 1]) = b``, and ``f_k^2`` is the mean of the two expressions of eq. (10).

    ``row_weights`` (N, 3) scales the three rows of eq. (4)/(9) of each homography; a zero weight drops a row
    (the paper's rule for rotations about the x or y axis only, section 4).

    Returns ``(alpha2, beta2)``, each ``(..., N + 1)``; entries are not clipped and may be <= 0 where the
    principal points are inconsistent with the homographies.
    """
    h = Hbar
    h11, h12, h13 = h[..., 0, 0], h[..., 0, 1], h[..., 0, 2]
    h21, h22, h23 = h[..., 1, 0], h[..., 1, 1], h[..., 1, 2]
    h31, h32, h33 = h[..., 2, 0], h[..., 2, 1], h[..., 2, 2]
    Ma = np.stack([h11 * h21, h11 * h31, h21 * h31], axis=-1)  # (..., N, 3): the alpha_0^2 column of eq. (4)
    Mb = np.stack([h12 * h22, h12 * h32, h22 * h32], axis=-1)
    b = -np.stack([h13 * h23, h13 * h33, h23 * h33], axis=-1)
    if row_weights is not None:
        Ma, Mb, b = Ma * row_weights, Mb * row_weights, b * row_weights
    Ma, Mb, b = (m.reshape(*m.shape[:-2], -1) for m in (Ma, Mb, b))  # stack the homographies
    if aspect is None:
        saa, sab, sbb = (Ma * Ma).sum(-1), (Ma * Mb).sum(-1), (Mb * Mb).sum(-1)
        sa, sb = (Ma * b).sum(-1), (Mb * b).sum(-1)
        det = saa * sbb - sab**2
        det = np.where(det == 0, np.finfo(float).tiny, det)
        a0 = (sbb * sa - sab * sb) / det
        b0 = (saa * sb - sab * sa) / det
    else:
        g2 = float(aspect) ** 2
        v = g2 * Ma + Mb
        vv = (v * v).sum(-1)
        b0 = (v * b).sum(-1) / np.where(vv == 0, np.finfo(float).tiny, vv)
        a0 = g2 * b0
    a0e, b0e = a0[..., None], b0[..., None]
    den = a0e * h31**2 + b0e * h32**2 + h33**2  # eqs. (5)-(6)
    ak = (a0e * h11**2 + b0e * h12**2 + h13**2) / den
    bk = (a0e * h21**2 + b0e * h22**2 + h23**2) / den
    if aspect is not None:
        bk = 0.5 * (ak / g2 + bk)  # eq. (10): both expressions of f_k^2
        ak = g2 * bk
    return np.concatenate([a0e, ak], axis=-1), np.concatenate([b0e, bk], axis=-1)


def rotations_eq7(Hbar: np.ndarray, alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """``R_k = Kbar_k^-1 Hbar_k Kbar_0 / det(.)^(1/3)`` (eq. 7); ``alpha``/``beta`` (..., N + 1), not squared."""
    left = np.stack([1.0 / alpha[..., 1:], 1.0 / beta[..., 1:], np.ones_like(alpha[..., 1:])], axis=-1)
    right = np.stack([alpha[..., :1], beta[..., :1], np.ones_like(alpha[..., :1])], axis=-1)
    R = left[..., :, None] * Hbar * right[..., None, :]
    return R / np.cbrt(np.linalg.det(R))[..., None, None]


def orthogonality_error(R: np.ndarray) -> np.ndarray:
    """The residuals of eq. (8): ``R R^T - I`` and ``R^T R - I`` of every ``R_k``, shape ``(..., 18 N)``.

    The error ``E`` of eq. (8) is the sum of their squares.
    """
    eye = np.eye(3)
    a = R @ np.swapaxes(R, -1, -2) - eye
    c = np.swapaxes(R, -1, -2) @ R - eye
    return np.concatenate([a.reshape(*a.shape[:-3], -1), c.reshape(*c.shape[:-3], -1)], axis=-1)
