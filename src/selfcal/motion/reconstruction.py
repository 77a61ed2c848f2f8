"""Euclidean reconstruction up to a similarity (Luong–Faugeras section 5.3): coherent projection matrices for all
views, multi-view linear triangulation, an incremental start (two-view FACTOR then PnP) for bundle adjustment,
the Umeyama similarity to reference points and the aligned 3D error (Table 10), and PLY export.

Convention: view ``v`` maps a world point ``X`` to ``x ~ K (R_v X + t_v)``; ``P_v = K [R_v | t_v]``.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .._validate import as_points
from ..camera import Intrinsics
from ..errors import DegenerateError, InputError
from ..reasons import Reason

__all__ = [
    "projection_matrices",
    "triangulate",
    "reprojection_errors",
    "incremental_poses",
    "Similarity",
    "umeyama",
    "aligned_error",
    "write_ply",
]


def projection_matrices(K: Intrinsics, rotations, translations) -> np.ndarray:
    """``(V, 3, 4)`` matrices ``K [R_v | t_v]`` from ``(V, 3, 3)`` rotations and ``(V, 3)`` translations."""
    Rs = np.asarray(rotations, dtype=np.float64)
    ts = np.asarray(translations, dtype=np.float64)
    if Rs.ndim != 3 or Rs.shape[1:] != (3, 3) or ts.shape != (len(Rs), 3):
        raise InputError(
            f"rotations must be (V, 3, 3) and translations (V, 3), got {Rs.shape} and {ts.shape}"
        )
    return np.einsum("ij,vjk->vik", K.K, np.concatenate([Rs, ts[:, :, None]], axis=2))


def triangulate(observations, P, *, min_views: int = 2) -> np.ndarray:
    """Linear (DLT) triangulation of every point from all the views that see it.

    Parameters
    ----------
    observations : (V, N, 2) array
        Pixels, NaN where a point is not seen.
    P : (V, 3, 4) array
        Projection matrices.
    min_views : int
        Points seen in fewer views, or triangulated behind a camera that sees them, are NaN.

    Returns
    -------
    (N, 3) array of world points.

    Examples
    --------
    >>> from selfcal.simulate import multi_view
    >>> s = multi_view(0, n_views=3, n_points=20)
    >>> P = projection_matrices(s.K, s.rotations, s.translations)
    >>> bool(np.allclose(triangulate(s.observations, P), s.points, atol=1e-6))
    True
    """
    obs = np.asarray(observations, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    if obs.ndim != 3 or obs.shape[2] != 2 or P.shape != (obs.shape[0], 3, 4):
        raise InputError(f"observations must be (V, N, 2) and P (V, 3, 4), got {obs.shape} and {P.shape}")
    seen = np.isfinite(obs).all(axis=2)  # (V, N)
    # Rows u P3 - P1 and v P3 - P2 per view; unseen views contribute zero rows. Scaled per view for conditioning.
    P = P / np.linalg.norm(P, axis=(1, 2), keepdims=True)
    x = np.where(seen[..., None], obs, 0.0)
    A = np.concatenate(
        [
            x[..., 0:1] * P[:, None, 2, :] - P[:, None, 0, :],
            x[..., 1:2] * P[:, None, 2, :] - P[:, None, 1, :],
        ],
        axis=0,
    )  # (2V, N, 4)
    A = A * np.concatenate([seen, seen], axis=0)[..., None]
    A = np.transpose(A, (1, 0, 2))  # (N, 2V, 4)
    _, _, Vt = np.linalg.svd(A)
    Xh = Vt[:, -1, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        X = Xh[:, :3] / Xh[:, 3:4]
    depth = np.einsum("vk,nk->vn", P[:, 2, :3], X) + P[:, 2, 3][:, None]
    ok = (seen.sum(axis=0) >= min_views) & np.isfinite(X).all(axis=1) & np.all((depth > 0) | ~seen, axis=0)
    X[~ok] = np.nan
    return X


def reprojection_errors(observations, P, X) -> np.ndarray:
    """``(V, N)`` pixel distances between observations and projections of ``X``; NaN where unseen or unknown."""
    obs = np.asarray(observations, dtype=np.float64)
    Xh = np.hstack([X, np.ones((len(X), 1))])
    proj = np.einsum("vij,nj->vni", P, Xh)
    with np.errstate(divide="ignore", invalid="ignore"):
        proj = proj[..., :2] / proj[..., 2:3]
    return np.linalg.norm(proj - obs, axis=2)


def incremental_poses(
    observations,
    K: Intrinsics,
    first_pair: tuple[int, int],
    R01,
    t01,
    *,
    min_points: int = 6,
    pnp_threshold: float = 4.0,
):
    """Coherent poses of all views: ``first_pair = (a, b)`` at ``(I, 0)`` and ``(R01, t01)``, the points they
    share triangulated, then every other view registered by PnP (``cv2.solvePnPRansac`` with a
    ``pnp_threshold`` pixel threshold, then iterative refinement on its inliers) on the points already
    triangulated, most-connected view first, its new points triangulated. Outlying observations should be NaN:
    the linear triangulation uses every observation it is given.

    Returns ``(rotations (V,3,3), translations (V,3), points (N,3))`` re-expressed so that view 0 is at
    ``(I, 0)`` and the distance between the first pair's centres is 1.

    Raises ``DegenerateError`` when a view sees fewer than ``min_points`` triangulated points
    (``Reason.NO_OVERLAP``) or PnP cannot place it (``Reason.DEGENERATE_GEOMETRY``).

    Examples
    --------
    >>> from selfcal.simulate import multi_view
    >>> s = multi_view(0, n_views=4, n_points=60)
    >>> Rs, ts, X = incremental_poses(s.observations, s.K, (0, 1), s.rotations[1], s.translations[1])
    >>> bool(np.allclose(Rs, s.rotations, atol=1e-6)), int(np.isfinite(X).all(axis=1).sum())
    (True, 60)

    A view that shares too few points with the others cannot be placed:

    >>> obs = s.observations.copy()
    >>> obs[3, 5:] = np.nan
    >>> incremental_poses(obs, s.K, (0, 1), s.rotations[1], s.translations[1])
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: view 3 sees only 4 of the triangulated points (at least 6 are needed to place it): it is not connected to the other views
    """
    obs = np.asarray(observations, dtype=np.float64)
    V = obs.shape[0]
    a, b = first_pair
    Rs = np.full((V, 3, 3), np.nan)
    ts = np.full((V, 3), np.nan)
    Rs[a], ts[a] = np.eye(3), np.zeros(3)
    Rs[b], ts[b] = R01, np.asarray(t01, dtype=np.float64) / np.linalg.norm(t01)
    seen = np.isfinite(obs).all(axis=2)
    done = {a, b}

    def retriangulate():
        idx = sorted(done)
        P = projection_matrices(K, Rs[idx], ts[idx])
        return triangulate(obs[idx], P)

    X = retriangulate()
    dist = np.zeros(5)
    while len(done) < V:
        known = np.isfinite(X).all(axis=1)
        counts = {v: int(np.sum(seen[v] & known)) for v in range(V) if v not in done}
        v = max(counts, key=counts.get)
        if counts[v] < min_points:
            raise DegenerateError(
                f"view {v} sees only {counts[v]} of the triangulated points (at least {min_points} are needed "
                "to place it): it is not connected to the other views",
                code=Reason.NO_OVERLAP,
            )
        use = np.flatnonzero(seen[v] & known)
        cv2.setRNGSeed(v)  # reproducible RANSAC
        ok, rvec, tvec, inl = cv2.solvePnPRansac(
            X[use],
            obs[v, use],
            K.K,
            dist,
            iterationsCount=500,
            reprojectionError=pnp_threshold,
            flags=cv2.SOLVEPNP_EPNP,
        )
        if ok and inl is not None and len(inl) >= min_points:
            use = use[inl.ravel()]
        else:
            # No consensus at this threshold (e.g. intrinsics still far off): every point, EPnP.
            ok, rvec, tvec = cv2.solvePnP(X[use], obs[v, use], K.K, dist, flags=cv2.SOLVEPNP_EPNP)
        if ok:
            ok, rvec, tvec = cv2.solvePnP(
                X[use],
                obs[v, use],
                K.K,
                dist,
                rvec,
                tvec,
                useExtrinsicGuess=True,
                flags=cv2.SOLVEPNP_ITERATIVE,
            )
        if not ok:
            raise DegenerateError(
                f"view {v} could not be placed from its {counts[v]} triangulated points (PnP)",
                code=Reason.DEGENERATE_GEOMETRY,
            )
        Rs[v] = cv2.Rodrigues(rvec)[0]
        ts[v] = tvec.ravel()
        done.add(v)
        X = retriangulate()
    # Gauge: view 0 at the origin, unit distance between the first pair's centres.
    R0, t0 = Rs[0].copy(), ts[0].copy()
    Rs = Rs @ R0.T
    ts = ts - np.einsum("vij,j->vi", Rs, t0)
    X = (X - (-R0.T @ t0)) @ R0.T
    C = -np.einsum("vji,vj->vi", Rs, ts)
    s = 1.0 / np.linalg.norm(C[a] - C[b])
    return Rs, ts * s, X * s


@dataclass(frozen=True)
class Similarity:
    """``y = scale * R @ x + t``."""

    scale: float
    R: np.ndarray
    t: np.ndarray

    def apply(self, x) -> np.ndarray:
        return self.scale * np.asarray(x, dtype=np.float64) @ self.R.T + self.t


def umeyama(src, dst, *, with_scale: bool = True) -> Similarity:
    """Least-squares similarity with ``dst ~ scale R src + t`` (Umeyama 1991), points ``(N, 3)``, ``N >= 3``.

    Raises ``DegenerateError`` when the source points are collinear (the rotation about their line is free).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(10, 3))
    >>> S = umeyama(X, 2.0 * X + 1.0)
    >>> round(S.scale, 6), bool(np.allclose(S.R, np.eye(3)))
    (2.0, True)
    """
    x = as_points(src, "src", min_count=3, dim=3)
    y = as_points(dst, "dst", min_count=3, dim=3)
    if len(x) != len(y):
        raise InputError(f"src and dst must have the same number of points, got {len(x)} and {len(y)}")
    mx, my = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - mx, y - my
    var = np.mean(np.sum(xc**2, axis=1))
    sv = np.linalg.svd(xc, compute_uv=False)
    if sv[1] <= 1e-9 * sv[0]:
        raise DegenerateError(
            "the source points are collinear: the rotation about their line is undetermined",
            code=Reason.DEGENERATE_GEOMETRY,
        )
    U, D, Vt = np.linalg.svd(yc.T @ xc / len(x))
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(U) * np.linalg.det(Vt))])
    R = U @ S @ Vt
    scale = float(np.trace(np.diag(D) @ S) / var) if with_scale else 1.0
    return Similarity(scale, R, my - scale * R @ mx)


def aligned_error(X, X_ref) -> tuple[float, np.ndarray, Similarity]:
    """Mean 3D distance after aligning ``X`` to ``X_ref`` by :func:`umeyama` (rows with NaN in ``X`` ignored).

    Returns ``(mean error, per-point errors (NaN where X is NaN), similarity)``, in ``X_ref``'s units.
    """
    X = np.asarray(X, dtype=np.float64)
    X_ref = as_points(X_ref, "X_ref", dim=3)
    if X.shape != X_ref.shape:
        raise InputError(f"X and X_ref must have the same shape, got {X.shape} and {X_ref.shape}")
    ok = np.isfinite(X).all(axis=1)
    S = umeyama(X[ok], X_ref[ok])
    err = np.full(len(X), np.nan)
    err[ok] = np.linalg.norm(S.apply(X[ok]) - X_ref[ok], axis=1)
    return float(np.mean(err[ok])), err, S


def write_ply(
    path, points, *, rotations=None, translations=None, colors=None, camera_size: float | None = None
):
    """Write points and cameras as an ASCII PLY (atomically: a temporary file in the same folder, then renamed).

    Points are vertices (NaN rows skipped), with ``colors`` ``(N, 3)`` uint8 if given (grey otherwise). Each
    camera is a red pyramid — its centre and the four corners of a square image plane at distance
    ``camera_size`` (default 5% of the scene's extent) — drawn as PLY edges.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "scene.ply"
    >>> write_ply(p, np.zeros((2, 3)), rotations=[np.eye(3)], translations=[np.zeros(3)])
    >>> p.read_text().splitlines()[0]
    'ply'
    """
    X = np.asarray(points, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3:
        raise InputError(f"points must have shape (N, 3), got {X.shape}")
    keep = np.isfinite(X).all(axis=1)
    col = np.full((len(X), 3), 200, dtype=np.uint8) if colors is None else np.asarray(colors)
    if col.shape != (len(X), 3):
        raise InputError(f"colors must have shape {(len(X), 3)}, got {col.shape}")
    verts = [(*p, *c) for p, c in zip(X[keep], col[keep].astype(int), strict=True)]
    edges = []
    if rotations is not None:
        Rs = np.asarray(rotations, dtype=np.float64)
        ts = np.asarray(translations, dtype=np.float64)
        if Rs.ndim != 3 or ts.shape != (len(Rs), 3):
            raise InputError("rotations must be (V, 3, 3) and translations (V, 3)")
        if camera_size is None:
            ext = np.ptp(X[keep], axis=0).max() if keep.sum() > 1 else 1.0
            camera_size = 0.05 * ext if ext > 0 else 1.0
        corners = camera_size * np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=np.float64)
        for R, t in zip(Rs, ts, strict=True):
            C = -R.T @ t
            i0 = len(verts)
            verts.append((*C, 255, 0, 0))
            verts.extend((*(C + R.T @ q), 255, 0, 0) for q in corners)
            edges += [(i0, i0 + j) for j in range(1, 5)] + [(i0 + j, i0 + j % 4 + 1) for j in range(1, 5)]
    lines = [
        "ply",
        "format ascii 1.0",
        "comment selfcal reconstruction (points, cameras as red pyramids)",
        f"element vertex {len(verts)}",
        "property double x",
        "property double y",
        "property double z",
        "property uchar red",
        "property uchar green",
        "property uchar blue",
        f"element edge {len(edges)}",
        "property int vertex1",
        "property int vertex2",
        "end_header",
    ]
    lines += [f"{x:.9g} {y:.9g} {z:.9g} {r} {g} {b}" for x, y, z, r, g, b in verts]
    lines += [f"{i} {j}" for i, j in edges]
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write("\n".join(lines) + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
