"""Small linear-algebra helpers used across selfcal: homogeneous coordinates, cross-product matrices,
rotations, Hartley normalisation. Pure functions on float64 arrays."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "homogeneous",
    "dehomogenize",
    "skew_matrix",
    "rotation_from_rotvec",
    "rotvec_from_rotation",
    "project_to_so3",
    "hartley_normalization",
    "null_vector",
]


def homogeneous(x: np.ndarray) -> np.ndarray:
    """``(N, d)`` -> ``(N, d+1)`` with a trailing column of ones."""
    x = np.asarray(x, dtype=np.float64)
    return np.hstack([x, np.ones((x.shape[0], 1))])


def dehomogenize(X: np.ndarray) -> np.ndarray:
    """``(N, d+1)`` -> ``(N, d)`` by dividing by the last coordinate."""
    X = np.asarray(X, dtype=np.float64)
    return X[:, :-1] / X[:, -1:]


def skew_matrix(v: np.ndarray) -> np.ndarray:
    """The 3x3 matrix ``[v]_x`` with ``[v]_x @ w == np.cross(v, w)``."""
    v = np.asarray(v, dtype=np.float64).ravel()
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotation_from_rotvec(w: np.ndarray) -> np.ndarray:
    """Rotation matrix from an axis-angle vector (radians)."""
    return Rotation.from_rotvec(np.asarray(w, dtype=np.float64)).as_matrix()


def rotvec_from_rotation(R: np.ndarray) -> np.ndarray:
    """Axis-angle vector (radians) of a rotation matrix."""
    return Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_rotvec()


def project_to_so3(M: np.ndarray) -> np.ndarray:
    """The rotation nearest to ``M`` in Frobenius norm (SVD, determinant forced to +1)."""
    U, _, Vt = np.linalg.svd(np.asarray(M, dtype=np.float64))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def hartley_normalization(x: np.ndarray) -> np.ndarray:
    """Similarity ``T`` (3x3) taking ``(N, 2)`` points to zero mean and mean distance sqrt(2) (Hartley 1997)."""
    x = np.asarray(x, dtype=np.float64)
    c = x.mean(axis=0)
    d = np.sqrt(((x - c) ** 2).sum(axis=1)).mean()
    s = np.sqrt(2.0) / d if d > 0 else 1.0
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def null_vector(A: np.ndarray) -> np.ndarray:
    """Unit right singular vector of the smallest singular value of ``A``."""
    return np.linalg.svd(np.asarray(A, dtype=np.float64))[2][-1]
