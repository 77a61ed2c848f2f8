"""Minimal charts of the two-view models used by every non-linear criterion and covariance: rank-2
fundamental matrices (7 parameters, ``Rank2Chart``), unit-norm homographies (8, ``UnitChart``), and the
central differences of small matrix maps (``central_jacobian``).

Rank-2 chart: around a current estimate ``F0`` (pixels) with Hartley normalisations ``T1``, ``T2`` (``x_n = T x``), the
normalised matrix ``F_n = T2^-T F0 T1^-1`` is written ``U diag(1, s, 0) V^T / sqrt(1 + s^2)`` with ``U, V``
in SO(3) (the orthonormal representation of Bartoli and Sturm). The chart is ``p = (w_U, w_V, ds)``:
``U = U0 exp([w_U]_x)``, ``V = V0 exp([w_V]_x)``, ``s = s0 + ds``. Every point of the chart has rank 2 and
unit norm, and ``p = 0`` is ``F0`` itself (same sign), so optimisers move in seven unconstrained
dimensions, the number of degrees of freedom of F (section 2.2 of Luong–Faugeras).
"""

from __future__ import annotations

import numpy as np

from ..linalg import skew_matrix

_STEP = 1e-6  # chart units (radians, Hartley-normalised entries): central-difference error ~1e-12


def central_jacobian(f, p: np.ndarray, step: float = _STEP) -> np.ndarray:
    """``(m, n)`` derivative of a vector (or matrix, flattened) function ``f`` at ``p`` (n,) by central
    differences: for the cheap maps of a chart (3x3 matrices) and covariance Jacobians."""
    cols = []
    for k in range(p.size):
        d = np.zeros(p.size)
        d[k] = step
        cols.append((np.ravel(f(p + d)) - np.ravel(f(p - d))) / (2 * step))
    return np.stack(cols, axis=1)


def right_jacobian(w: np.ndarray) -> np.ndarray:
    """``J_r(w)`` of SO(3): ``exp([w + d]_x) = exp([w]_x) exp([J_r(w) d]_x)`` to first order in ``d``."""
    th = float(np.sqrt(w @ w))
    K = skew_matrix(w)
    if th < 1e-8:
        return np.eye(3) - 0.5 * K
    return np.eye(3) - ((1.0 - np.cos(th)) / th**2) * K + ((th - np.sin(th)) / th**3) * (K @ K)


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
        """``(9, 7)`` derivative of ``pixel_raw(p).ravel()`` (``normalized(p).ravel()`` when not ``raw``).

        ``dU / dw_k = U [a_k]_x`` and ``dV^T / dw_k = -[b_k]_x V^T`` with ``a_k``, ``b_k`` the columns of
        the right Jacobians of SO(3) at ``w_U``, ``w_V``.
        """
        U = self.U0 @ rodrigues(p[0:3])
        V = self.V0 @ rodrigues(p[3:6])
        s = self.s0 + p[6]
        nrm = np.sqrt(1.0 + s * s)
        D = np.diag([1.0, s, 0.0])
        A, B = right_jacobian(p[0:3]), right_jacobian(p[3:6])
        cols = [U @ skew_matrix(A[:, k]) @ D @ V.T for k in range(3)]
        cols += [-U @ D @ skew_matrix(B[:, k]) @ V.T for k in range(3)]
        Fn = U @ D @ V.T
        cols.append(U @ np.diag([0.0, 1.0, 0.0]) @ V.T - Fn * (s / (1.0 + s * s)))
        if raw:
            cols = [self.T2.T @ c @ self.T1 for c in cols]
        return np.stack([c.ravel() for c in cols], axis=1) / nrm

    def pixel(self, p: np.ndarray) -> np.ndarray:
        F = self.pixel_raw(p)
        return F / np.linalg.norm(F)


class UnitChart:
    """Minimal chart of unit-norm 3x3 matrices at ``H0`` in Hartley coordinates: ``H_n(p) = (h0 + B p) /
    |h0 + B p|`` with ``B`` an orthonormal basis of the complement of ``h0`` (8 parameters); ``pixel(p)``
    is ``T2^-1 H_n T1``."""

    def __init__(self, H0: np.ndarray, T1: np.ndarray, T2: np.ndarray):
        self.T1, self.T2, self.T2inv = T1, T2, np.linalg.inv(T2)
        h0 = (T2 @ H0 @ np.linalg.inv(T1)).ravel()
        self.h0 = h0 / np.linalg.norm(h0)
        self.B = np.linalg.svd(self.h0[None, :])[2][1:].T  # (9, 8)

    def normalized(self, p: np.ndarray) -> np.ndarray:
        h = self.h0 + self.B @ p
        return (h / np.linalg.norm(h)).reshape(3, 3)

    def pixel(self, p: np.ndarray) -> np.ndarray:
        return self.T2inv @ self.normalized(p) @ self.T1

    def jacobian(self, p: np.ndarray) -> np.ndarray:
        """``(9, 8)`` derivative of ``pixel(p).ravel()``: ``d(h / |h|) = (I - u u^T) B dp / |h|``, mapped
        by ``vec(T2^-1 X T1) = kron(T2^-1, T1^T) vec(X)`` (row-major)."""
        h = self.h0 + self.B @ p
        nh = np.linalg.norm(h)
        u = h / nh
        dn = (self.B - np.outer(u, u @ self.B)) / nh
        return np.kron(self.T2inv, self.T1.T) @ dn
