"""Incremental registration: views left out of a first calibration are placed by PnP with its intrinsics and lens,
their points triangulated, one view at a time, so that a view graph grows from a calibrated core instead of the
calibration needing every view at once (:func:`register_views`).

Convention: view ``v`` maps world ``X`` to ``x ~ K d(R_v X + t_v)`` with ``d`` the radial lens of
:mod:`selfcal.lens` on normalised coordinates; a view not (yet) registered has NaN pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..camera import Intrinsics
from ..errors import DegenerateError, InputError
from ..lens import LensModel, undistort_pixels
from ..reasons import Reason
from .reconstruction import projection_matrices, triangulate

__all__ = ["Registration", "register_views", "MIN_PNP_POINTS"]

#: A view is placed only when PnP keeps at least this many of its triangulated points as inliers.
MIN_PNP_POINTS = 12


@dataclass(frozen=True)
class Registration:
    """Result of :func:`register_views`.

    Attributes
    ----------
    rotations, translations : (V, 3, 3), (V, 3) arrays
        Every registered view's pose (the given ones unchanged); NaN for the views that could not be placed.
    points : (N, 3) array
        The given points, plus those triangulated from the registered views (NaN where still unknown).
    registered : tuple of int
        The views with a pose, in the order they were given or placed.
    added : tuple of int
        The views this call placed, in order.
    failed : dict
        View -> why it could not be placed (words): too few triangulated points seen, or too few PnP inliers.
    inliers : dict
        View -> number of PnP inliers, for the views placed.
    """

    rotations: np.ndarray
    translations: np.ndarray
    points: np.ndarray
    registered: tuple[int, ...]
    added: tuple[int, ...]
    failed: dict
    inliers: dict


def register_views(
    observations,
    K: Intrinsics,
    rotations,
    translations,
    points,
    *,
    lens=(),
    threshold: float = 4.0,
    min_points: int = MIN_PNP_POINTS,
) -> Registration:
    """Place the views without a pose by PnP on the triangulated points they see, most-seeing view first,
    triangulating the points each new view makes visible in two registered views, until no view can be placed.

    Parameters
    ----------
    observations : (V, N, 2) array
        Pixels (through the lens), NaN where a point is unseen.
    K : Intrinsics
        The current intrinsics.
    rotations, translations : (V, 3, 3), (V, 3) arrays
        The registered views' poses, NaN (any entry) for the views to register.
    points : (N, 3) array
        The triangulated points, NaN where unknown.
    lens : sequence of float or LensModel, default ()
        The radial coefficients (``k1, k2, k3`` prefix, :mod:`selfcal.lens`), or a :class:`selfcal.lens.LensModel`
        of either branch (a fisheye's observations at or past 90 degrees have no pinhole pixel and are left
        out); the observations are undistorted with it before PnP and triangulation.
    threshold : float, default 4.0
        RANSAC inlier threshold of PnP (``cv2.solvePnPRansac``), pixels.
    min_points : int, default :data:`MIN_PNP_POINTS`
        The fewest PnP inliers that place a view (and the fewest triangulated points it must see).

    Returns
    -------
    Registration
        A view that cannot be placed is in ``failed`` with the reason, not an error.

    Raises
    ------
    InputError
        Shapes that disagree, or no registered view.
    DegenerateError
        The registered views hold fewer than ``min_points`` triangulated points: nothing to register against
        (``Reason.TOO_FEW``).

    Examples
    --------
    >>> from selfcal.simulate import multi_view
    >>> s = multi_view(0, n_views=4, n_points=60)
    >>> Rs, ts = s.rotations.copy(), s.translations.copy()
    >>> Rs[3], ts[3] = np.nan, np.nan
    >>> reg = register_views(s.observations, s.K, Rs, ts, s.points)
    >>> reg.added, bool(np.allclose(reg.rotations[3], s.rotations[3], atol=1e-6))
    ((3,), True)

    Without triangulated points there is nothing to place a view against:

    >>> register_views(s.observations, s.K, Rs, ts, np.full_like(s.points, np.nan))
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the registered views hold 0 triangulated points (at least 12 are needed to register a view against them)
    """
    obs = np.asarray(observations, dtype=np.float64)
    if obs.ndim != 3 or obs.shape[2] != 2:
        raise InputError(f"observations must have shape (V, N, 2), got {obs.shape}")
    V, N = obs.shape[:2]
    Rs = np.array(rotations, dtype=np.float64)
    ts = np.array(translations, dtype=np.float64)
    X = np.array(points, dtype=np.float64)
    if Rs.shape != (V, 3, 3) or ts.shape != (V, 3) or X.shape != (N, 3):
        raise InputError(
            f"need rotations (V,3,3), translations (V,3), points (N,3) for observations {obs.shape}, "
            f"got {Rs.shape}, {ts.shape}, {X.shape}"
        )
    if not isinstance(K, Intrinsics):
        raise InputError(f"K must be an Intrinsics, got {type(K).__name__}")
    if int(min_points) < 6:
        raise InputError(f"min_points must be at least 6 (PnP), got {min_points}")
    k = lens if isinstance(lens, LensModel) else np.asarray(lens, dtype=np.float64).ravel()
    done = [v for v in range(V) if np.isfinite(Rs[v]).all() and np.isfinite(ts[v]).all()]
    if not done:
        raise InputError("no view is registered: give the poses of the calibrated views")
    known = np.isfinite(X).all(axis=1)
    if known.sum() < min_points:
        raise DegenerateError(
            f"the registered views hold {int(known.sum())} triangulated points (at least {min_points} are "
            "needed to register a view against them)",
            code=Reason.TOO_FEW,
        )
    seen = np.isfinite(obs).all(axis=2)
    # PnP and the linear triangulation work on pinhole pixels: the lens undistorted once, up front
    pin = np.full_like(obs, np.nan)
    for v in range(V):
        pin[v, seen[v]] = (
            undistort_pixels(obs[v, seen[v]], K, k) if np.size(getattr(k, "params", k)) else obs[v, seen[v]]
        )
    seen &= np.isfinite(pin).all(axis=2)
    Rs[[v for v in range(V) if v not in done]] = np.nan
    ts[[v for v in range(V) if v not in done]] = np.nan
    added, failed, n_inl = [], {}, {}
    while True:
        todo = [v for v in range(V) if v not in done and v not in failed]
        if not todo:
            break
        v = max(todo, key=lambda u: int(np.sum(seen[u] & known)))
        placed = _pnp(pin[v], X, seen[v] & known, K, threshold, min_points, v)
        if isinstance(placed, str):
            failed[v] = placed
            continue
        (Rs[v], ts[v]), n_inl[v] = placed[0], placed[1]
        done.append(v)
        added.append(v)
        new = ~known & (seen[done].sum(axis=0) >= 2)
        if new.any():
            idx = sorted(done)
            X[new] = triangulate(pin[idx][:, new], projection_matrices(K, Rs[idx], ts[idx]))
            known = np.isfinite(X).all(axis=1)
        failed = {}  # the new points give the views that failed another try
    return Registration(
        rotations=Rs,
        translations=ts,
        points=X,
        registered=tuple(done),
        added=tuple(added),
        failed=failed,
        inliers=n_inl,
    )


def _pnp(x, X, use, K, threshold, min_points, v):
    """``((R, t), n_inliers)`` of the view seeing ``X[use]`` at pinhole pixels ``x[use]``, or why not (words)."""
    idx = np.flatnonzero(use)
    if len(idx) < min_points:
        return f"it sees {len(idx)} triangulated points (at least {min_points} are needed)"
    cv2.setRNGSeed(int(v))  # reproducible RANSAC
    zero = np.zeros(5)
    ok, rvec, tvec, inl = cv2.solvePnPRansac(
        X[idx], x[idx], K.K, zero, iterationsCount=1000, reprojectionError=threshold, flags=cv2.SOLVEPNP_EPNP
    )
    if not ok or inl is None or len(inl) < min_points:
        return f"PnP keeps {0 if inl is None else len(inl)} of its {len(idx)} triangulated points as inliers"
    idx = idx[inl.ravel()]
    ok, rvec, tvec = cv2.solvePnP(
        X[idx], x[idx], K.K, zero, rvec, tvec, useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE
    )
    if not ok:
        return "the iterative PnP refinement failed"
    return (cv2.Rodrigues(rvec)[0], tvec.ravel()), len(idx)
