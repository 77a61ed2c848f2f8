"""The Luong–Faugeras simulation protocol (section 3.2 of the paper): a 512x512 camera with alpha_u=640.125,
alpha_v=943.695, u0=246.096, v0=255.648 (43 degree field of view), 3D points in a 10 m cube around the first
camera, random displacements, Gaussian pixel noise, optional outliers; pairs, independent displacements or
multi-view sequences, with degenerate motions and planar scenes on request.

Convention: a camera maps a world point ``X`` to ``x ~ K (R X + t)``; the fundamental matrix of a pair
satisfies ``x2^T F x1 = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_rng, check_choice
from ..camera import Intrinsics
from ..errors import InputError
from ..linalg import rotation_from_rotvec, skew_matrix

__all__ = [
    "LF_IMAGE_SIZE",
    "lf_intrinsics",
    "fundamental_from_motion",
    "essential_from_motion",
    "random_rotation",
    "random_displacement",
    "TwoViewSample",
    "MultiViewScene",
    "two_view",
    "displacements",
    "multi_view",
]

LF_IMAGE_SIZE = (512, 512)
MOTIONS = ("general", "translation", "rotation", "rotation-x", "rotation-y", "rotation-z")


def lf_intrinsics() -> Intrinsics:
    """The camera of the paper's simulations (512x512, 43 degree field of view, zero skew)."""
    return Intrinsics(fx=640.125, fy=943.695, cx=246.096, cy=255.648)


def essential_from_motion(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``E = [t]_x R`` for a second camera at ``x2 ~ R X + t`` relative to the first at ``x1 ~ X``."""
    return skew_matrix(t) @ R


def fundamental_from_motion(K1, K2, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``F = K2^-T [t]_x R K1^-1`` (eq. 11), unit Frobenius norm, ``x2^T F x1 = 0``.

    ``K1``/``K2`` are 3x3 arrays or ``Intrinsics``.
    """
    K1 = K1.K if isinstance(K1, Intrinsics) else np.asarray(K1, dtype=np.float64)
    K2 = K2.K if isinstance(K2, Intrinsics) else np.asarray(K2, dtype=np.float64)
    F = np.linalg.inv(K2).T @ essential_from_motion(R, t) @ np.linalg.inv(K1)
    F = F / np.linalg.norm(F)
    # Fix the sign so that repeated calls agree (F is defined up to scale, including sign).
    i = np.argmax(np.abs(F))
    return F * np.sign(F.flat[i])


def random_rotation(
    rng: np.random.Generator, angle_deg: float | tuple[float, float], axis=None
) -> np.ndarray:
    """A rotation of ``angle_deg`` (or uniform in a ``(lo, hi)`` range) about ``axis`` (random if ``None``)."""
    if np.ndim(angle_deg) == 0:
        angle = np.deg2rad(float(angle_deg))
    else:
        lo, hi = angle_deg
        angle = np.deg2rad(rng.uniform(lo, hi))
    if axis is None:
        axis = rng.normal(size=3)
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    return rotation_from_rotvec(axis * angle)


def random_displacement(
    rng: np.random.Generator,
    *,
    motion: str = "general",
    rotation_deg: float | tuple[float, float] = (10.0, 40.0),
    translation: float | tuple[float, float] = (0.5, 2.0),
) -> tuple[np.ndarray, np.ndarray]:
    """A random displacement ``(R, t)`` of the camera, ``x2 ~ R X1 + t`` in the first camera's frame.

    ``motion``: ``"general"``; ``"translation"`` (R = I); ``"rotation"`` (t = 0, random axis);
    ``"rotation-x"`` / ``"rotation-y"`` / ``"rotation-z"`` (t = 0, about that camera axis only).
    """
    check_choice(motion, MOTIONS, "motion")
    axis = {"rotation-x": [1, 0, 0], "rotation-y": [0, 1, 0], "rotation-z": [0, 0, 1]}.get(motion)
    R = np.eye(3) if motion == "translation" else random_rotation(rng, rotation_deg, axis)
    if motion.startswith("rotation"):
        t = np.zeros(3)
    else:
        norm = translation if np.ndim(translation) == 0 else rng.uniform(*translation)
        d = rng.normal(size=3)
        t = float(norm) * d / np.linalg.norm(d)
    return R, t


def _visible(K: Intrinsics, R, t, X, image_size, margin=0.0) -> tuple[np.ndarray, np.ndarray]:
    Xc = X @ R.T + t
    front = Xc[:, 2] > 1e-3
    x = np.full((len(X), 2), np.nan)
    x[front] = K.project(Xc[front])
    w, h = image_size
    inside = (
        front
        & (x[:, 0] >= margin)
        & (x[:, 0] <= w - 1 - margin)
        & (x[:, 1] >= margin)
        & (x[:, 1] <= h - 1 - margin)
    )
    return x, inside


def _sample_points(rng, n, cube, planar):
    X = rng.uniform(-cube / 2, cube / 2, size=(n, 3))
    if planar:
        # A plane in front of the first camera, tilted so that it is not fronto-parallel.
        n_plane = np.array([0.2, -0.3, 1.0])
        n_plane /= np.linalg.norm(n_plane)
        d = cube / 2
        X = X - (X @ n_plane - d)[:, None] * n_plane
    return X


@dataclass(frozen=True)
class TwoViewSample:
    """Point matches of one displacement: ``x2 ~ K (R X + t)``, ``x1 ~ K X`` for world points ``X`` (N, 3).

    ``x1``/``x2`` are the noisy (and possibly outlier-contaminated) pixels, ``x1_true``/``x2_true`` the
    noise-free ones, ``outlier`` marks replaced matches, ``F`` is the true fundamental matrix.
    """

    K: Intrinsics
    R: np.ndarray
    t: np.ndarray
    X: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    x1_true: np.ndarray
    x2_true: np.ndarray
    outlier: np.ndarray
    F: np.ndarray
    image_size: tuple[int, int]
    noise: float
    motion: str = "general"


def _noisy(rng, x, noise):
    return x + rng.normal(scale=noise, size=x.shape) if noise > 0 else x.copy()


def two_view(
    rng=None,
    *,
    n_points: int = 100,
    noise: float = 0.0,
    outliers: float = 0.0,
    K: Intrinsics | None = None,
    image_size: tuple[int, int] = LF_IMAGE_SIZE,
    motion: str = "general",
    planar: bool = False,
    R: np.ndarray | None = None,
    t: np.ndarray | None = None,
    rotation_deg: float | tuple[float, float] = (10.0, 40.0),
    translation: float | tuple[float, float] = (0.5, 2.0),
    cube: float = 10.0,
    max_tries: int = 200,
) -> TwoViewSample:
    """One displacement of the paper's protocol with ``n_points`` matches visible in both images.

    ``noise`` is the standard deviation of Gaussian pixel noise; ``outliers`` the fraction of matches whose
    second point is replaced by a uniformly random pixel. ``R``/``t`` fix the motion instead of drawing it.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import two_view
    >>> s = two_view(np.random.default_rng(0), n_points=50, noise=0.5)
    >>> s.x1.shape, s.F.shape
    ((50, 2), (3, 3))
    """
    rng = as_rng(rng)
    K = K or lf_intrinsics()
    if n_points < 1:
        raise InputError(f"n_points must be positive, got {n_points}")
    if not 0.0 <= outliers < 1.0:
        raise InputError(f"outliers must be a fraction in [0, 1), got {outliers}")
    for _ in range(max_tries):
        if R is None or t is None:
            Rd, td = random_displacement(
                rng, motion=motion, rotation_deg=rotation_deg, translation=translation
            )
        else:
            Rd, td = np.asarray(R, float), np.asarray(t, float)
        chunks1, chunks2, chunksX = [], [], []
        count = 0
        for _ in range(50):
            X = _sample_points(rng, 20 * n_points, cube, planar)
            x1, in1 = _visible(K, np.eye(3), np.zeros(3), X, image_size)
            x2, in2 = _visible(K, Rd, td, X, image_size)
            ok = in1 & in2
            chunks1.append(x1[ok])
            chunks2.append(x2[ok])
            chunksX.append(X[ok])
            count += int(ok.sum())
            if count >= n_points:
                break
        if count >= n_points:
            break
        if R is not None and t is not None:
            raise InputError("the given motion leaves too few points visible in both images")
    else:
        raise InputError("could not draw a displacement with enough points visible in both images")
    X = np.vstack(chunksX)[:n_points]
    x1t = np.vstack(chunks1)[:n_points]
    x2t = np.vstack(chunks2)[:n_points]
    x1 = _noisy(rng, x1t, noise)
    x2 = _noisy(rng, x2t, noise)
    outlier = np.zeros(n_points, dtype=bool)
    n_out = int(round(outliers * n_points))
    if n_out:
        idx = rng.choice(n_points, size=n_out, replace=False)
        outlier[idx] = True
        w, h = image_size
        x2[idx] = rng.uniform([0, 0], [w - 1, h - 1], size=(n_out, 2))
    F = fundamental_from_motion(K, K, Rd, td) if np.linalg.norm(td) > 0 else np.zeros((3, 3))
    return TwoViewSample(K, Rd, td, X, x1, x2, x1t, x2t, outlier, F, tuple(image_size), float(noise), motion)


def displacements(rng=None, n: int = 3, **kwargs) -> list[TwoViewSample]:
    """``n`` independent displacements of the same camera (the paper's Tables 1–5); kwargs as :func:`two_view`."""
    rng = as_rng(rng)
    return [two_view(rng, **kwargs) for _ in range(n)]


@dataclass(frozen=True)
class MultiViewScene:
    """``V`` views of ``N`` world points by one camera: ``observations[v, j] ~ K (R_v X_j + t_v)``, NaN where
    point ``j`` is not visible in view ``v``. View 0 is at the origin (``R_0 = I``, ``t_0 = 0``)."""

    K: Intrinsics
    rotations: np.ndarray  # (V, 3, 3)
    translations: np.ndarray  # (V, 3)
    points: np.ndarray  # (N, 3)
    observations: np.ndarray  # (V, N, 2), noisy
    observations_true: np.ndarray  # (V, N, 2)
    image_size: tuple[int, int]
    noise: float
    extra: dict = field(default_factory=dict)

    @property
    def n_views(self) -> int:
        return self.observations.shape[0]

    def pair(self, i: int, j: int, *, noisy: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Matches between views ``i`` and ``j`` (points seen in both)."""
        obs = self.observations if noisy else self.observations_true
        ok = np.all(np.isfinite(obs[i]), axis=1) & np.all(np.isfinite(obs[j]), axis=1)
        return obs[i][ok], obs[j][ok]

    def relative_motion(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """``(R, t)`` with ``X_j = R X_i + t`` in camera coordinates."""
        Ri, ti = self.rotations[i], self.translations[i]
        Rj, tj = self.rotations[j], self.translations[j]
        R = Rj @ Ri.T
        return R, tj - R @ ti

    def fundamental(self, i: int, j: int) -> np.ndarray:
        """True ``F`` with ``x_j^T F x_i = 0``."""
        R, t = self.relative_motion(i, j)
        return fundamental_from_motion(self.K, self.K, R, t)


def multi_view(
    rng=None,
    *,
    n_views: int = 5,
    n_points: int = 200,
    noise: float = 0.0,
    K: Intrinsics | None = None,
    image_size: tuple[int, int] = LF_IMAGE_SIZE,
    rotation_deg: float | tuple[float, float] = (5.0, 20.0),
    translation: float | tuple[float, float] = (0.5, 1.5),
    depth: float = 8.0,
    spread: float = 6.0,
    planar: bool = False,
    min_views: int = 2,
) -> MultiViewScene:
    """A camera moving around a cloud of points (a ``spread``-metre cube centred ``depth`` m in front of view 0).

    Each view after the first is a random displacement of the first, re-aimed at the cloud's centre so that
    the views overlap, as a person walking around a scene would take them. Points seen in fewer than
    ``min_views`` views are NaN everywhere.
    """
    rng = as_rng(rng)
    K = K or lf_intrinsics()
    if n_views < 2:
        raise InputError(f"n_views must be at least 2, got {n_views}")
    centre = np.array([0.0, 0.0, depth])
    Rs, ts = [np.eye(3)], [np.zeros(3)]
    for _ in range(1, n_views):
        # Camera centre moved by a random offset, then rotated to look back at the cloud, plus a random roll.
        norm = translation if np.ndim(translation) == 0 else rng.uniform(*translation)
        d = rng.normal(size=3)
        d[2] *= 0.3
        C = float(norm) * d / np.linalg.norm(d)
        z = centre - C
        z /= np.linalg.norm(z)
        up = np.array([0.0, 1.0, 0.0])
        x = np.cross(up, z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        R_look = np.vstack([x, y, z])  # rows: camera axes in world frame
        R = random_rotation(rng, rng.uniform(0, 1) * np.mean(np.atleast_1d(rotation_deg)) * 0.2) @ R_look
        Rs.append(R)
        ts.append(-R @ C)
    Rs = np.array(Rs)
    ts = np.array(ts)
    if planar:
        X = _sample_points(rng, 4 * n_points, spread, True) + np.array([0, 0, depth - spread / 2])
    else:
        X = centre + rng.uniform(-spread / 2, spread / 2, size=(4 * n_points, 3))
    obs = np.full((n_views, len(X), 2), np.nan)
    for v in range(n_views):
        x, inside = _visible(K, Rs[v], ts[v], X, image_size)
        obs[v, inside] = x[inside]
    seen = np.isfinite(obs[..., 0]).sum(axis=0)
    keep = np.flatnonzero(seen >= min_views)[:n_points]
    if len(keep) < min(n_points, 8):
        raise InputError("too few points are visible in enough views; reduce the motion or enlarge the scene")
    X = X[keep]
    obs_true = obs[:, keep]
    noisy = obs_true + (rng.normal(scale=noise, size=obs_true.shape) if noise > 0 else 0.0)
    return MultiViewScene(K, Rs, ts, X, noisy, obs_true, tuple(image_size), float(noise))
