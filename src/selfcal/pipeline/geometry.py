"""Two-view geometry of every matched image pair: fundamental matrix, homography and the configuration decided
from them (``selfcal.twoview``), in :func:`pair_geometry` (a :class:`selfcal.records.PairGeometry`); which pairs
to match, in :func:`candidate_pairs`.

Conventions: ``x2^T F x1 = 0`` and ``x2 ~ H x1`` with ``x1`` in view ``i`` and ``x2`` in view ``j``, pixels.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from .. import twoview
from .._validate import as_point_pairs, as_rng
from ..errors import DegenerateError, InputError
from ..linalg import skew_matrix
from ..records import Configuration, PairGeometry

__all__ = [
    "pair_geometry",
    "add_homography",
    "wide_homography",
    "translation_rms",
    "candidate_pairs",
    "MIN_MATCHES",
]

#: Fewer putative matches than this and a pair is not fitted at all.
MIN_MATCHES = 15


def pair_geometry(i: int, j: int, x1, x2, *, threshold: float = 1.0, rng=None) -> PairGeometry:
    """Fit F (and H where the pair is not GENERAL) and take the configuration ``selfcal.twoview`` decides.

    Parameters
    ----------
    i, j : int
        View indices (recorded only).
    x1, x2 : array_like (M, 2)
        Putative matches, pixels.
    threshold : float, default 1.0
        Inlier threshold of the robust fits, pixels.
    rng : numpy.random.Generator, int or None
        Seeds the robust sampling.

    Returns
    -------
    PairGeometry
        With ``configuration="DEGENERATE"`` and a ``note`` when there are fewer than :data:`MIN_MATCHES` matches
        or the fits fail (a pair never raises: the caller decides from all pairs).

    Examples
    --------
    >>> from selfcal.simulate import two_view
    >>> s = two_view(rng=0, n_points=80, noise=0.2)
    >>> pair_geometry(0, 1, s.x1, s.x2).configuration
    <Configuration.GENERAL: 'general'>
    """
    a, b = as_point_pairs(x1, x2)
    rng = as_rng(rng)
    if a.shape[0] < MIN_MATCHES:
        return PairGeometry(
            i, j, a, b, Configuration.DEGENERATE, note=f"{a.shape[0]} matches, at least {MIN_MATCHES} needed"
        )
    kw = {}
    try:
        fr = twoview.fundamental(a, b, robust=True, threshold=threshold, rng=rng)
        kw.update(
            F=fr.F, F_inliers=np.asarray(fr.inliers, bool), F_rms=float(fr.rms), F_covariance=fr.covariance
        )
        config = fr.configuration
    except (DegenerateError, InputError) as exc:
        config, kw["note"] = Configuration.DEGENERATE, f"fundamental matrix: {exc}"
    if "F" in kw:
        inl = kw["F_inliers"]
        kw["T_rms"] = translation_rms(a[inl], b[inl]) if inl.sum() >= 3 else float("inf")
    if config is Configuration.GENERAL:
        return PairGeometry(i, j, a, b, config, **kw)
    try:
        hr = twoview.homography(a, b, robust=True, threshold=threshold, rng=rng, classify=False)
        kw.update(
            H=hr.H, H_inliers=np.asarray(hr.inliers, bool), H_rms=float(hr.rms), H_covariance=hr.covariance
        )
    except (DegenerateError, InputError) as exc:
        kw["note"] = (kw.get("note", "") + f"; homography: {exc}").lstrip("; ")
    return PairGeometry(i, j, a, b, config, **kw)


def translation_rms(x1, x2) -> float:
    """RMS symmetric epipolar distance (pixels) of the pure-translation model fitted to ``x1 <-> x2``.

    A camera of constant K that only translates has ``F ~ K^-T [t]_x K^-1 ~ [K t]_x`` (skew-symmetric): every
    match satisfies ``e . (x1 x x2) = 0`` with ``e`` the epipole, a linear least-squares problem (SVD) in
    coordinates normalised by a similarity ``T`` (``T^T [e]_x T`` stays skew-symmetric).
    """
    a, b = as_point_pairs(x1, x2, min_count=3)
    c = np.concatenate([a, b]).mean(0)
    s = np.sqrt(2) / max(np.sqrt(np.mean(np.sum((np.concatenate([a, b]) - c) ** 2, 1))), 1e-12)
    T = np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])
    ha = np.c_[a, np.ones(len(a))] @ T.T
    hb = np.c_[b, np.ones(len(b))] @ T.T
    e = np.linalg.svd(np.cross(ha, hb), full_matrices=False)[2][-1]
    F = T.T @ skew_matrix(e) @ T
    l2 = np.c_[a, np.ones(len(a))] @ F.T
    l1 = np.c_[b, np.ones(len(b))] @ F
    r = np.sum(l2 * np.c_[b, np.ones(len(b))], 1)
    d2 = r**2 / np.maximum(l2[:, 0] ** 2 + l2[:, 1] ** 2, 1e-300)
    d1 = r**2 / np.maximum(l1[:, 0] ** 2 + l1[:, 1] ** 2, 1e-300)
    return float(np.sqrt(np.mean((d1 + d2) / 2)))


def add_homography(p: PairGeometry, *, threshold: float = 1.0, rng=None) -> PairGeometry:
    """``p`` with its homography fitted, if it has none and enough matches (a forced rotating mode)."""
    if p.H is not None or p.n_matches < MIN_MATCHES:
        return p
    try:
        hr = twoview.homography(p.x1, p.x2, robust=True, threshold=threshold, rng=as_rng(rng), classify=False)
    except (DegenerateError, InputError) as exc:
        return replace(p, note=(p.note + f"; homography: {exc}").lstrip("; "))
    return replace(
        p, H=hr.H, H_inliers=np.asarray(hr.inliers, bool), H_rms=float(hr.rms), H_covariance=hr.covariance
    )


def wide_homography(p: PairGeometry) -> PairGeometry:
    """``p`` with the homography of a camera turning about its centre through a wide lens: the least-squares fit
    (``cv2.findHomography``, method 0) to the pair's fundamental-matrix inliers (all its matches where it has
    none), which become its homography inliers; ``H_rms`` is their symmetric transfer RMS and ``H_covariance``
    None. A pinhole homography misfits the rim of a wide lens by pixels, so a robust fit keeps the image centre
    only and its rotation is arbitrary (measured on a 120-degree equidistant lens: the rotations it gave were
    about the optical axis); the fit over the whole field is the start a lens refinement needs. ``p`` unchanged
    below :data:`MIN_MATCHES`.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x1 = rng.uniform(0, 640, (40, 2))
    >>> H = np.array([[1.0, 0.02, 5.0], [-0.01, 1.0, -3.0], [1e-5, 0.0, 1.0]])
    >>> y = np.column_stack([x1, np.ones(40)]) @ H.T
    >>> p = PairGeometry(0, 1, x1, y[:, :2] / y[:, 2:], Configuration.GENERAL)
    >>> q = wide_homography(p)
    >>> bool(np.allclose(q.H / q.H[2, 2], H, atol=1e-6)), int(q.H_inliers.sum()), q.H_rms < 1e-4
    (True, 40, True)
    """
    keep = np.ones(p.n_matches, bool) if p.F_inliers is None else np.asarray(p.F_inliers, bool)
    if keep.sum() < MIN_MATCHES:
        return p
    H, _ = cv2.findHomography(p.x1[keep], p.x2[keep], 0)
    if H is None or not np.all(np.isfinite(H)):
        return p
    rms = float(np.sqrt(np.mean(twoview.transfer_errors(H, p.x1[keep], p.x2[keep]) ** 2)))
    return replace(p, H=H, H_inliers=keep, H_rms=rms, H_covariance=None)


def candidate_pairs(n_views: int, *, sequential: bool = False, window: int = 6, max_all: int = 30) -> list:
    """The view pairs ``(i, j)``, ``i < j``, worth matching.

    All pairs when ``n_views <= max_all`` and not ``sequential``; otherwise each view with its ``window`` next
    views (a video or a long ordered sequence), plus every ``window``-th view with view 0 so that a loop closes.
    """
    if n_views < 2:
        return []
    if not sequential and n_views <= max_all:
        return [(i, j) for i in range(n_views) for j in range(i + 1, n_views)]
    pairs = {(i, j) for i in range(n_views) for j in range(i + 1, min(n_views, i + window + 1))}
    pairs |= {(0, j) for j in range(window, n_views, window)}
    return sorted(pairs)
