"""What a pair of views can tell through a lens: the configuration of two views whose matches a pinhole model
cannot hold (a fisheye or a strongly barrel-distorted lens), decided as :func:`selfcal.twoview.select_model` does
(Torr's GRIC, F against H) after undistorting both views by one division-model coefficient ``lam``, the one
that serves each model best.

The one-parameter division model (Fitzgibbon, CVPR 2001, eq. 2; Tardif–Sturm–Roy's general radially symmetric
model at its first order) about the image centre ``c``, with radii normalised by the half-diagonal ``s``::

    x_u = c + (x_d - c) / (1 + lam r_d^2),    r_d = |x_d - c| / s

A camera turning about its centre through such a lens has ``x2_u ~ H x1_u`` with ``H`` conjugate to a rotation
(Fitzgibbon, eq. 6); its pinhole homography on the distorted pixels misfits by tens of pixels at 120 degrees,
and there the pinhole's GRIC prefers F. Here both models get the ``lam`` of a coarse-to-fine search that
minimises their own GRIC; the errors are measured in the distorted image (the first-order stretch of the
undistortion divides them), so the noise level and threshold stay in pixels. ``lam`` is an extra parameter of
both models and cancels in the comparison.

One coefficient does not hold every fisheye to the noise (an equisolid 120-degree lens: 45-55 % of a rotation's
matches within 1 px of its best homography, against the 63 % the noise allows, and GRIC calls half the pairs
GENERAL). The homography's lens is therefore refined: ``H``, ``lam`` and a second coefficient ``lam2`` of the
division model's next order (``1 + lam r^2 + lam2 r^4``, Fitzgibbon's eq. 3) by least squares on the matches
within the gate, errors in the distorted image to first order; kept when it lowers the homography's GRIC with
``lam2`` counted as one more parameter.

Conventions: ``x2 ~ H x1`` between undistorted points, ``x1`` in view ``i``, pixels as OpenCV.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

from .._validate import as_point_pairs, as_rng
from ..errors import DegenerateError, InputError
from ..records import Configuration
from .configuration import GATE, gric, is_rotation_homography
from .covariance import _homography_covariance
from .epipolar import _sampson
from .robust import usac_inliers
from .transfer import _map

__all__ = ["RadialSelection", "division_undistort", "division_distort", "select_model_radial", "LAMBDAS"]

#: The coarse grid of division coefficients searched (radii normalised by the half-diagonal): 0 (a pinhole)
#: to -1 (a ray at 90 degrees on the image corner, an equidistant 180-degree lens) and mild pincushion.
LAMBDAS = tuple(np.round(np.arange(-1.0, 0.3001, 0.1), 6))
#: Points whose undistortion ``1 + lam r^2`` falls below this are beyond the model's reach (rays near 90 degrees
#: for the division model): left out of that coefficient's fits.
MIN_DENOMINATOR = 0.1


@dataclass(frozen=True)
class RadialSelection:
    """Outcome of :func:`select_model_radial`.

    Attributes
    ----------
    configuration : Configuration
        GENERAL, PANORAMIC, PLANAR or DEGENERATE, as :func:`selfcal.twoview.select_model` decides them.
    lam : float
        The division coefficient of the winning model (radii normalised by the half-diagonal).
    lam2 : float
        The homography's second coefficient (``r^4``) when its refinement was kept (module docstring), else 0.
    gric_f, gric_h : float
        Both models' GRIC, each at its own best ``lam``.
    H : ndarray (3, 3)
        ``x2_u ~ H x1_u`` between the points undistorted by ``lam`` and ``lam2`` (the homography's best ones),
        pixels.
    inliers : ndarray (N,) bool
        The matches within ``threshold`` (px, in the distorted image) of the homography through the lens.
    rms : float
        The symmetric transfer RMS of those inliers, pixels in the distorted image.
    eigen_spread : float
        ``max|lambda| / min|lambda| - 1`` of ``H`` (inf when F won).
    """

    configuration: Configuration
    lam: float
    lam2: float
    gric_f: float
    gric_h: float
    H: np.ndarray
    inliers: np.ndarray
    rms: float
    eigen_spread: float


def _normalised(image_size):
    w, h = image_size
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    return c, 0.5 * float(np.hypot(w, h))


def division_undistort(
    x, lam: float, image_size, lam2: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undistorted pixels ``(N, 2)`` of ``x`` under the division model (module docstring; ``lam2`` the optional
    ``r^4`` coefficient), which of them the model reaches (``1 + lam r^2 + lam2 r^4 >= MIN_DENOMINATOR`` and the
    undistortion still increasing) and the undistortion's first-order stretch at each (the geometric mean of its
    radial and tangential derivatives), by which distances between undistorted points are divided to give pixels
    of the distorted image.

    Examples
    --------
    >>> import numpy as np
    >>> u, ok, s = division_undistort(np.array([[319.5, 239.5], [639.0, 479.0]]), -0.2, (640, 480))
    >>> u[0].tolist(), bool(ok.all()), round(float(s[0]), 3)
    ([319.5, 239.5], True, 1.0)
    """
    x = np.asarray(x, dtype=np.float64)
    c, s = _normalised(image_size)
    d = (x - c) / s
    u, ok, stretch = _undistort_normalised(d, lam, lam2)
    return c + s * u, ok, stretch


def _undistort_normalised(d, lam, lam2):
    """:func:`division_undistort` on normalised radii ``d = (x - c) / s``: ``(d_u, reached, stretch)``."""
    r2 = np.sum(d * d, axis=1)
    den = 1.0 + lam * r2 + lam2 * r2 * r2
    ok = den >= MIN_DENOMINATOR
    den = np.where(ok, den, 1.0)
    radial = (den - 2.0 * lam * r2 - 4.0 * lam2 * r2 * r2) / den**2  # d r_u / d r_d
    stretch = np.sqrt(np.abs(radial) / den)
    return d / den[:, None], ok & (radial > 0), stretch


def division_distort(x, lam: float, image_size) -> np.ndarray:
    """Inverse of :func:`division_undistort` (one coefficient): ``r_d = 2 r_u / (1 + sqrt(1 - 4 lam r_u^2))`` (the root that is
    ``r_u`` at ``lam = 0``); NaN where no real root exists.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.array([[600.0, 50.0]])
    >>> u, _, _ = division_undistort(x, -0.3, (640, 480))
    >>> np.allclose(division_distort(u, -0.3, (640, 480)), x)
    True
    """
    x = np.asarray(x, dtype=np.float64)
    c, s = _normalised(image_size)
    d = (x - c) / s
    r2 = np.sum(d * d, axis=1)
    disc = 1.0 - 4.0 * lam * r2
    scale = np.where(disc >= 0, 2.0 / (1.0 + np.sqrt(np.maximum(disc, 0.0))), np.nan)
    return c + s * d * scale[:, None]


def _h_errors2(H, a, b, lam, image_size) -> np.ndarray:
    """Squared 4D error of a homography between undistorted points, px of the distorted image: the mean of the
    forward and backward transfer distances, each re-distorted into the image it lands in, halved (a transfer
    distance is about twice the minimal correction over both points)."""
    ua, _, _ = division_undistort(a, lam, image_size)
    ub, _, _ = division_undistort(b, lam, image_size)
    with np.errstate(all="ignore"):
        fwd = np.linalg.norm(division_distort(_map(H, ua), lam, image_size) - b, axis=1)
        bwd = np.linalg.norm(division_distort(_map(np.linalg.inv(H), ub), lam, image_size) - a, axis=1)
    e2 = 0.25 * (fwd**2 + bwd**2)
    return np.where(np.isfinite(e2), e2, np.inf)


def _fits(a, b, lam, image_size, threshold, rng):
    """Both models at one ``lam``: ``(e2_H, H, e2_F)``, squared errors (px of the distorted image, inf for
    points the lens model does not reach) of all matches, and the homography refitted on its inliers."""
    n = len(a)
    ua, oka, sa = division_undistort(a, lam, image_size)
    ub, okb, sb = division_undistort(b, lam, image_size)
    ok = oka & okb
    e2H, e2F, H = np.full(n, np.inf), np.full(n, np.inf), None
    if ok.sum() < 8:
        return e2H, H, e2F
    stretch = 0.5 * (sa + sb)
    thr = threshold * float(np.median(stretch[ok]))
    idx = np.flatnonzero(ok)
    try:
        inl, H = usac_inliers(ua[ok], ub[ok], model="H", threshold=thr, rng=rng)
        if inl.sum() >= 8:
            H = cv2.findHomography(ua[idx[inl]], ub[idx[inl]], 0)[0]
        if H is not None and abs(np.linalg.det(H)) > 1e-12 * np.linalg.norm(H) ** 3:
            e2H[idx] = _h_errors2(H, a[ok], b[ok], lam, image_size)
        else:
            H = None
    except DegenerateError:
        H = None
    try:
        _, F = usac_inliers(ua[ok], ub[ok], model="F", threshold=thr, rng=rng)
        e2F[idx] = (_sampson(F, ua[ok], ub[ok]) / stretch[ok]) ** 2
    except DegenerateError:
        pass
    return e2H, H, e2F


def _refine_lens_homography(H, lam, a, b, image_size, gate):
    """The homography and its lens refined (module docstring): ``(H, lam, lam2, e2)``, ``e2`` the squared 4D
    errors of all matches as :func:`_h_errors2` measures them, to first order in the distortion (inf where the
    refined lens does not reach); ``None`` when there is nothing to refine or the fit fails. ``gate``: matches
    within it (px) take part, re-selected after each of three rounds."""
    c, s = _normalised(image_size)
    T = np.array([[1.0 / s, 0.0, -c[0] / s], [0.0, 1.0 / s, -c[1] / s], [0.0, 0.0, 1.0]])
    Hn = T @ H @ np.linalg.inv(T)  # between normalised undistorted points: well scaled
    if abs(Hn[2, 2]) < 1e-6 * np.linalg.norm(Hn):
        return None
    da, db = (a - c) / s, (b - c) / s

    def residuals(p, da, db):
        """``(n, 4)`` residuals (e2 is a row's squared norm) and which matches the lens reaches."""
        G = np.append(p[:8], 1.0).reshape(3, 3)
        ua, oka, sa = _undistort_normalised(da, p[8], p[9])
        ub, okb, sb = _undistort_normalised(db, p[8], p[9])
        with np.errstate(all="ignore"):
            fwd = (_map(G, ua) - ub) / sb[:, None]
            bwd = (_map(np.linalg.inv(G), ub) - ua) / sa[:, None]
        return 0.5 * s * np.concatenate([fwd, bwd], axis=1), oka & okb

    def flat(p, da, db):
        return residuals(p, da, db)[0].ravel()

    def errors(p):
        r, ok = residuals(p, da, db)
        e2 = np.sum(r * r, axis=1)
        return np.where(ok & np.isfinite(e2), e2, np.inf)

    p = np.r_[(Hn / Hn[2, 2]).ravel()[:8], lam, 0.0]
    e2 = _h_errors2(H, a, b, lam, image_size)
    for _ in range(3):
        keep = e2 < gate**2
        if keep.sum() < 12:
            return None
        try:
            fit = least_squares(flat, p, method="lm", args=(da[keep], db[keep]))
        except (ValueError, np.linalg.LinAlgError):
            return None
        if not np.all(np.isfinite(fit.x)):
            return None
        p = fit.x
        e2 = errors(p)
    G = np.append(p[:8], 1.0).reshape(3, 3)
    return np.linalg.inv(T) @ G @ T, float(p[8]), float(p[9]), e2


def select_model_radial(
    x1, x2, image_size, *, threshold: float = 1.0, lambdas=LAMBDAS, rng=None
) -> RadialSelection:
    """Decide the :class:`Configuration` of ``(N, 2)`` matches seen through an unknown radial lens.

    Parameters
    ----------
    x1, x2 : array_like (N, 2)
        Matches, pixels of the distorted images (view ``i``, view ``j``).
    image_size : (width, height)
        The images' size: the division model's centre and radius scale (module docstring).
    threshold : float, default 1.0
        Inlier threshold, pixels of the distorted image; the noise level is ``threshold / 2``, as in
        :func:`selfcal.twoview.select_model`.
    lambdas : sequence of float
        The coarse grid of division coefficients (default :data:`LAMBDAS`); each model's best is then refined
        by a step of a quarter of the grid's spacing on either side.
    rng : numpy.random.Generator, int or None
        Seeds the robust sampling.

    Returns
    -------
    RadialSelection

    Notes
    -----
    The homography's eigenvalue test (:func:`selfcal.twoview.is_rotation_homography`) sees the error of the
    coefficient and of the fixed centre in ``H``, and often calls a rotation through the lens PLANAR: a caller
    asking "a homography through a lens?" takes both. The one-parameter division model about the image centre
    holds a fisheye's rotation well (measured on a 120-degree equidistant lens at 0.5 px: GRIC(H) - GRIC(F) -30
    to +3, 55-65 % of the matches within 1 px, against +300 and 6 % for a moving camera through the same lens),
    but not every polynomial lens: through OpenCV's ``k1 = -0.3`` at f = 500 px on 640x480 (0.3 px noise) its
    homography misfits by 0.86 px median against the fundamental matrix's 0.27 px, and the pair stays GENERAL.

    Examples
    --------
    A camera turning through a division-model lens: the pinhole's GRIC calls the pair GENERAL; through the lens
    it is a homography, at the lens's coefficient.

    >>> import numpy as np
    >>> from selfcal import Intrinsics
    >>> from selfcal.twoview import eight_point, homography_dlt, select_model
    >>> rng = np.random.default_rng(0)
    >>> K = Intrinsics(400.0, 400.0, 319.5, 239.5)
    >>> c, s = np.cos(0.25), np.sin(0.25)
    >>> H = K.K @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ K.K_inv
    >>> a = rng.uniform([0, 0], [640, 480], (300, 2))
    >>> u, _, _ = division_undistort(a, -0.4, (640, 480))
    >>> y = np.c_[u, np.ones(300)] @ H.T
    >>> b = division_distort(y[:, :2] / y[:, 2:], -0.4, (640, 480))
    >>> seen = np.isfinite(b).all(1) & (b >= 0).all(1) & (b < [640, 480]).all(1)
    >>> a = a[seen] + rng.normal(0, 0.3, (seen.sum(), 2))
    >>> b = b[seen] + rng.normal(0, 0.3, (seen.sum(), 2))
    >>> select_model(a, b, eight_point(a, b), homography_dlt(a, b), threshold=1.0).configuration.name
    'GENERAL'
    >>> r = select_model_radial(a, b, (640, 480), threshold=1.0, rng=0)
    >>> r.configuration.name != "GENERAL", round(r.lam, 2), bool(r.inliers.mean() > 0.9)
    (True, -0.4, True)

    Matches of a moving camera (parallax) stay GENERAL whatever the lens:

    >>> X = rng.uniform([-2, -2, 4], [2, 2, 9], (200, 3))
    >>> p1, p2 = X @ K.K.T, (X - [0.5, 0.0, 0.0]) @ K.K.T
    >>> a, b = p1[:, :2] / p1[:, 2:], p2[:, :2] / p2[:, 2:]
    >>> select_model_radial(a, b, (640, 480), threshold=1.0, rng=0).configuration.name
    'GENERAL'
    """
    a, b = as_point_pairs(x1, x2, min_count=8)
    w, h = (int(v) for v in image_size)
    if w <= 0 or h <= 0:
        raise InputError(f"image_size must be positive, got {image_size}")
    if not (np.isfinite(threshold) and threshold > 0):
        raise InputError(f"threshold must be a positive number of pixels, got {threshold}")
    rng = as_rng(rng)
    sigma = threshold / 2.0
    grid = np.asarray(sorted(lambdas), dtype=np.float64)
    fits = {}

    def score(lam):
        if lam not in fits:
            e2H, H, e2F = _fits(a, b, lam, (w, h), threshold, rng)
            fits[lam] = (e2H, H, e2F, gric(e2H, sigma, d=2, k=9), gric(e2F, sigma, d=3, k=8))
        return fits[lam]

    best = {}
    step = float(np.min(np.diff(grid))) / 4 if len(grid) > 1 else 0.0
    for model, col in (("H", 3), ("F", 4)):
        lam = min(grid, key=lambda v: score(float(v))[col])
        for cand in (float(lam) - step, float(lam) + step):
            score(cand)
        best[model] = min(fits, key=lambda v: fits[v][col])
    lam_h, lam_f = best["H"], best["F"]
    e2H, H = fits[lam_h][0], fits[lam_h][1]
    e2F = fits[lam_f][2]
    lam2, k_h = 0.0, 9
    if H is not None:
        refined = _refine_lens_homography(H, lam_h, a, b, (w, h), GATE * threshold)
        if refined is not None and gric(refined[3], sigma, d=2, k=10) < fits[lam_h][3]:
            H, lam_h, lam2, e2H = refined
            k_h = 10
    # gross outliers of both models say nothing about F against H (see select_model)
    keep = (e2F < (GATE * threshold) ** 2) | (e2H < (GATE * threshold) ** 2)
    if keep.sum() < 8:
        keep = np.ones(len(a), bool)
    gF, gH = gric(e2F[keep], sigma, d=3, k=8), gric(e2H[keep], sigma, d=2, k=k_h)
    inliers = e2H < threshold**2 / 2  # a transfer distance within threshold (e2 is about half its square)
    rms = float(np.sqrt(2.0 * np.mean(e2H[inliers]))) if inliers.any() else float("inf")
    if H is None or gH >= gF:
        return RadialSelection(Configuration.GENERAL, lam_f, 0.0, gF, gH, H, inliers, rms, float("inf"))
    ua, _, _ = division_undistort(a[inliers], lam_h, (w, h), lam2)
    ub, _, _ = division_undistort(b[inliers], lam_h, (w, h), lam2)
    try:
        cov = _homography_covariance(H, ua, ub)
    except (DegenerateError, InputError):
        cov = None
    rot, spread = is_rotation_homography(H, covariance=cov)
    if np.median(np.linalg.norm(b[inliers] - a[inliers], axis=1)) < threshold:
        config = Configuration.DEGENERATE
    else:
        config = Configuration.PANORAMIC if rot else Configuration.PLANAR
    return RadialSelection(config, lam_h, lam2, gF, gH, H, inliers, rms, spread)
