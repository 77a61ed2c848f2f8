"""FACTOR (Luong–Faugeras section 4.1): the essential matrix ``E = K^T F K`` (eq. 20), its four ``(R, t)``
decompositions and the choice of the one that puts the points in front of both cameras (cheirality).

Convention: the first camera is ``x1 ~ K X``, the second ``x2 ~ K (R X + t)``; ``x2^T F x1 = 0`` and
``E = [t]_x R`` with ``|t| = 1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_matrix, as_point_pairs
from ..camera import Intrinsics
from ..errors import DegenerateError, InputError
from ..linalg import skew_matrix
from ..reasons import Reason

__all__ = ["Motion", "essential_from_fundamental", "decompose_essential", "triangulate_pair", "factor"]

_W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Motion:
    """One displacement ``x2 ~ K (R X + t)`` relative to ``x1 ~ K X``, ``t`` a unit vector.

    ``rms`` is the criterion's residual RMS (pixels for MIN-DIST and FACTOR, algebraic for MIN-LIN),
    ``covariance`` the 5x5 covariance of ``(rotation vector, two tangent coordinates of t)`` where computed,
    ``n_front`` the number of points triangulated in front of both cameras, ``method`` the algorithm.
    """

    R: np.ndarray
    t: np.ndarray
    rms: float
    n_front: int
    method: str
    covariance: np.ndarray | None = None


def _as_K(K) -> np.ndarray:
    if isinstance(K, Intrinsics):
        return K.K
    return Intrinsics.from_K(K).K


def essential_from_fundamental(F, K, K2=None) -> np.ndarray:
    """``E = K2^T F K`` (eq. 20; ``K2 = K`` by default), scaled to unit Frobenius norm.

    Parameters
    ----------
    F : (3, 3) array
        Fundamental matrix with ``x2^T F x1 = 0``.
    K, K2 : Intrinsics or (3, 3) array
        Calibration of the first (and second) camera.

    Examples
    --------
    >>> from selfcal.simulate import two_view
    >>> s = two_view(0)
    >>> E = essential_from_fundamental(s.F, s.K)
    >>> bool(abs(np.linalg.svd(E)[1][2]) < 1e-9)
    True
    """
    F = as_matrix(F, "F")
    K1 = _as_K(K)
    K2 = K1 if K2 is None else _as_K(K2)
    E = K2.T @ F @ K1
    n = np.linalg.norm(E)
    if n == 0:
        raise InputError("F is the zero matrix")
    return E / n


def decompose_essential(E) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four ``(R, t)`` with ``[t]_x R ~ E``, ``|t| = 1`` (Hartley & Zisserman result 9.19).

    ``E`` is first projected on the essential manifold (two equal singular values, one zero), which is
    the nearest essential matrix in Frobenius norm. Returned order: ``(R1, t), (R1, -t), (R2, t), (R2, -t)``.
    Raises ``DegenerateError`` when ``E`` has rank below 2 (no translation direction).
    """
    E = as_matrix(E, "E")
    U, s, Vt = np.linalg.svd(E)
    if s[1] <= 1e-9 * s[0]:
        raise DegenerateError(
            f"E has rank < 2 (singular values {s}): the translation direction is undefined",
            code=Reason.DEGENERATE_GEOMETRY,
        )
    # Sign fixes keep both factors proper rotations; E's sign is arbitrary anyway.
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    R1 = U @ _W @ Vt
    R2 = U @ _W.T @ Vt
    t = U[:, 2]
    return [(R1, t), (R1, -t), (R2, t), (R2, -t)]


def triangulate_pair(x1n, x2n, R, t) -> tuple[np.ndarray, np.ndarray]:
    """Linear two-view triangulation in normalised coordinates; returns depths ``(z1, z2)``, each ``(N,)``.

    Solves ``z2 y2 = z1 R y1 + t`` for ``(z1, z2)`` in least squares, where ``y = (x, 1)``.
    """
    y1 = np.hstack([x1n, np.ones((len(x1n), 1))])
    y2 = np.hstack([x2n, np.ones((len(x2n), 1))])
    a = y1 @ R.T  # R y1
    # Normal equations of [a, -y2] [z1, z2]^T = -t, one 2x2 system per point.
    aa = np.einsum("ij,ij->i", a, a)
    bb = np.einsum("ij,ij->i", y2, y2)
    ab = np.einsum("ij,ij->i", a, y2)
    at = a @ t
    bt = y2 @ t
    det = aa * bb - ab * ab
    det = np.where(np.abs(det) < 1e-15, np.nan, det)
    z1 = (-bb * at + ab * bt) / det
    z2 = (aa * bt - ab * at) / det
    return z1, z2


def factor(F, K, x1, x2, *, K2=None) -> Motion:
    """FACTOR: the motion of eq. (20) — the decomposition of ``E = K^T F K`` with most points in front.

    Parameters
    ----------
    F : (3, 3) array
        Fundamental matrix, ``x2^T F x1 = 0``.
    K : Intrinsics or (3, 3) array
        Intrinsics of the camera (both views unless ``K2`` is given).
    x1, x2 : (N, 2) arrays
        Matched pixels used for the cheirality test (N >= 1).

    Returns
    -------
    Motion
        ``R``, unit ``t`` (``x2 ~ K (R X + t)``), the RMS point-to-epipolar-line distance of the F obtained
        from ``(R, t)`` and ``K`` (pixels, both images), the number of points in front of both cameras.

    Raises
    ------
    DegenerateError
        When no decomposition puts a majority of points in front of both cameras (wrong intrinsics or F).

    Examples
    --------
    >>> from selfcal.simulate import two_view
    >>> s = two_view(0, n_points=30)
    >>> m = factor(s.F, s.K, s.x1, s.x2)
    >>> bool(np.allclose(m.R, s.R, atol=1e-8)), bool(np.allclose(m.t, s.t / np.linalg.norm(s.t), atol=1e-8))
    (True, True)
    """
    x1, x2 = as_point_pairs(x1, x2, min_count=1)
    K1 = Intrinsics.from_K(_as_K(K))
    Kb = K1 if K2 is None else Intrinsics.from_K(_as_K(K2))
    E = essential_from_fundamental(F, K1, Kb)
    y1, y2 = K1.normalize(x1), Kb.normalize(x2)
    best = None
    for R, t in decompose_essential(E):
        z1, z2 = triangulate_pair(y1, y2, R, t)
        n_front = int(np.sum((z1 > 0) & (z2 > 0)))
        if best is None or n_front > best[2]:
            best = (R, t, n_front)
    R, t, n_front = best
    if n_front <= len(x1) // 2:
        raise DegenerateError(
            f"cheirality: no decomposition of E puts more than half of the points in front of both cameras "
            f"(best {n_front} of {len(x1)}): the intrinsics or F are wrong",
            code=Reason.INCONSISTENT,
        )
    Fm = Kb.K_inv.T @ skew_matrix(t) @ R @ K1.K_inv
    d = symmetric_epipolar_distances(Fm, x1, x2)
    return Motion(R, t, float(np.sqrt(np.mean(d**2))), n_front, "factor")


def symmetric_epipolar_distances(F, x1, x2) -> np.ndarray:
    """``(2N,)`` signed distances of ``x2`` to ``F x1`` then of ``x1`` to ``F^T x2`` (pixels; eq. 22)."""
    h1 = np.hstack([x1, np.ones((len(x1), 1))])
    h2 = np.hstack([x2, np.ones((len(x2), 1))])
    l2 = h1 @ F.T  # epipolar lines in image 2
    l1 = h2 @ F  # epipolar lines in image 1
    alg = np.einsum("ij,ij->i", h2, l2)
    d2 = alg / np.hypot(l2[:, 0], l2[:, 1])
    d1 = alg / np.hypot(l1[:, 0], l1[:, 1])
    return np.concatenate([d2, d1])
