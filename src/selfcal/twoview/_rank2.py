"""The minimal (7-parameter) chart of rank-2 fundamental matrices used by every non-linear F criterion.

Around a current estimate ``F0`` (pixels) with Hartley normalisations ``T1``, ``T2`` (``x_n = T x``), the
normalised matrix ``F_n = T2^-T F0 T1^-1`` is written ``U diag(1, s, 0) V^T / sqrt(1 + s^2)`` with ``U, V``
in SO(3) (the orthonormal representation of Bartoli and Sturm). The chart is ``p = (w_U, w_V, ds)``:
``U = U0 exp([w_U]_x)``, ``V = V0 exp([w_V]_x)``, ``s = s0 + ds``. Every point of the chart has rank 2 and
unit norm, and ``p = 0`` is ``F0`` itself (same sign), so optimisers move in seven unconstrained
dimensions, the number of degrees of freedom of F (section 2.2 of Luong–Faugeras).
"""

from __future__ import annotations

import numpy as np

from ..linalg import skew_matrix

_STEP = 1e-6


def rodrigues(w: np.ndarray) -> np.ndarray:
    """``exp([w]_x)``: a rotation from a rotation vector (cheaper than scipy for one small vector)."""
    th = float(np.sqrt(w @ w))
    K = skew_matrix(w)
    if th < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + (np.sin(th) / th) * K + ((1.0 - np.cos(th)) / th**2) * (K @ K)


class Rank2Chart:
    """The chart at ``F0`` (pixels, rank 2). ``normalized(p)`` is ``F_n``, ``pixel(p)`` is ``F`` in pixels
    with unit Frobenius norm; ``pixel_raw(p) = T2^T F_n T1`` skips the rescaling (for scale-free errors)."""

    n_params = 7

    def __init__(self, F0: np.ndarray, T1: np.ndarray, T2: np.ndarray):
        self.T1, self.T2 = T1, T2
        Fn = np.linalg.inv(T2).T @ F0 @ np.linalg.inv(T1)
        U, S, Vt = np.linalg.svd(Fn)
        # Flipping the null columns leaves F unchanged and puts U, V in SO(3).
        if np.linalg.det(U) < 0:
            U[:, 2] *= -1
        V = Vt.T
        if np.linalg.det(V) < 0:
            V[:, 2] *= -1
        self.U0, self.V0, self.s0 = U, V, S[1] / S[0]

    def normalized(self, p: np.ndarray) -> np.ndarray:
        U = self.U0 @ rodrigues(p[0:3])
        V = self.V0 @ rodrigues(p[3:6])
        s = self.s0 + p[6]
        return (U * np.array([1.0, s, 0.0])) @ V.T / np.sqrt(1.0 + s * s)

    def pixel_raw(self, p: np.ndarray) -> np.ndarray:
        return self.T2.T @ self.normalized(p) @ self.T1

    def jacobian(self, p: np.ndarray, *, raw: bool = True) -> np.ndarray:
        """``(9, 7)`` derivative of ``pixel_raw(p).ravel()`` (or ``normalized(p).ravel()`` when ``raw`` is
        false) by central differences on these 3x3 maps: cheap, and accurate to ~1e-10 relative."""
        f = self.pixel_raw if raw else self.normalized
        cols = []
        for k in range(7):
            d = np.zeros(7)
            d[k] = _STEP
            cols.append((f(p + d) - f(p - d)).ravel() / (2 * _STEP))
        return np.stack(cols, axis=1)

    def pixel(self, p: np.ndarray) -> np.ndarray:
        F = self.pixel_raw(p)
        return F / np.linalg.norm(F)
