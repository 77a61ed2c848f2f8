"""The public two-view estimators :func:`fundamental` and :func:`homography`: robust inlier selection
(OpenCV USAC/MAGSAC), our refinement on the support of that model, refits while the refined model changes
its support, the inliers of the final model, the first-order covariance and the configuration (GRIC, F
against H; DEGENERATE when the support is no more than chance gives, :func:`significant`), returned as
frozen result dataclasses.

Conventions: ``x2^T F x1 = 0`` and ``x2 ~ H x1`` for ``(N, 2)`` pixel matches ``x1`` (first image),
``x2`` (second image); pixels as OpenCV (centre of the top-left pixel is ``(0, 0)``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.stats import binom

from .._validate import as_rng, check_choice
from ..errors import DegenerateError, InputError
from ..reasons import Reason
from ._checks import check_spread, point_pairs
from .configuration import Configuration, ModelSelection, select_model
from .covariance import _fundamental_covariance, _homography_covariance
from .epipolar import _distances, _sampson
from .fundamental import METHODS, _eight_point, _refine
from .homography import H_METHODS, _dlt, _refine_h
from .robust import usac_inliers
from .transfer import _sampson_h, transfer_errors

__all__ = ["FundamentalResult", "HomographyResult", "fundamental", "homography"]

_RECHECKS = 2  # refit rounds while the refined model changes its support (it usually settles at once)
# The refinement uses the matches within SUPPORT * threshold: with the threshold read as a 2-sigma gate
# that is 4 sigma, so the inliers' noise is hardly truncated (fitting to a truncated sample discards the
# information in its tails; measured: held-out error down by 5-10 %); the reported inliers are those
# within the threshold itself.
SUPPORT = 2.0
# The second model, fitted only to decide the configuration, gets fewer samples (any model supported by
# >= 24 % of the matches is still found with 99.9 % confidence) and no support re-check.
_QUICK = {"rechecks": 0, "iters": 2000}
# The homography that GRIC weighs against F is sought among F's support only. Under GRIC (see
# .configuration) H beats F only if it fits about 3/4 of those matches: a homography supported by fewer than
# CONTENDER of them cannot win, so it is not refined; and 300 samples find any H supported by half of them
# with 99.9 % confidence (USAC stops earlier once a large support makes that confidence).
_SELECTION = {"rechecks": 0, "iters": 300, "contender": 0.5}
# Its refinement budget: the model that does not hold (F on a plane, H on a 3D scene) makes LM wander.
_QUICK_NFEV = 20


@dataclass(frozen=True)
class FundamentalResult:
    """A fundamental matrix estimate.

    Attributes
    ----------
    F : ndarray (3, 3)
        ``x2^T F x1 = 0``, rank 2, unit Frobenius norm, largest-magnitude entry positive.
    inliers : ndarray (N,) bool
        Matches whose Sampson distance to ``F`` is below the threshold (all of them when not robust).
    rms : float
        RMS over the inliers of the symmetric epipolar distance ``sqrt((d1^2 + d2^2) / 2)``, pixels.
    covariance : ndarray (9, 9) or None
        First-order covariance of ``F.ravel()`` (see :mod:`selfcal.twoview.covariance`); ``None`` when the
        matches do not determine F (planar scene, pure rotation, no motion).
    configuration : Configuration
        GENERAL, PLANAR, PANORAMIC or DEGENERATE (:func:`selfcal.twoview.select_model`). Only GENERAL means
        F is unique; otherwise ``F`` is one member of the family that fits the matches. DEGENERATE also when
        the robust inliers are no more than random matches would give (:func:`significant`).
    method : str
        The criterion that produced ``F``.
    selection : ModelSelection
        GRIC scores of F and H, noise level and eigenvalue spread behind ``configuration``.
    H : ndarray (3, 3) or None
        The homography fitted to F's support for the model selection (``None`` if none could be; OpenCV's
        unrefined one when it fits under half of that support and so cannot win).
    """

    F: np.ndarray
    inliers: np.ndarray
    rms: float
    covariance: np.ndarray | None
    configuration: Configuration
    method: str
    selection: ModelSelection
    H: np.ndarray | None

    @property
    def n_inliers(self) -> int:
        return int(self.inliers.sum())


@dataclass(frozen=True)
class HomographyResult:
    """A homography estimate.

    Attributes
    ----------
    H : ndarray (3, 3)
        ``x2 ~ H x1``, unit Frobenius norm, largest-magnitude entry positive.
    inliers : ndarray (N,) bool
        Matches whose Sampson error to ``H`` (first-order reprojection error) is below the threshold.
    rms : float
        RMS over the inliers of the symmetric transfer error ``sqrt((|x2 - H x1|^2 + |x1 - H^-1 x2|^2) / 2)``,
        pixels.
    covariance : ndarray (9, 9) or None
        First-order covariance of ``H.ravel()``; ``None`` with exactly 4 inliers (no redundancy).
    configuration : Configuration or None
        PANORAMIC (``H ~ K R K^-1``), PLANAR, GENERAL (F explains the matches better: ``H`` only fits a
        subset) or DEGENERATE (no motion, or no more robust inliers than chance: :func:`significant`);
        ``None`` when ``classify=False`` or there are fewer than 8 matches.
    method : str
        The criterion that produced ``H``.
    selection : ModelSelection or None
        GRIC scores behind ``configuration``.
    """

    H: np.ndarray
    inliers: np.ndarray
    rms: float
    covariance: np.ndarray | None
    configuration: Configuration | None
    method: str
    selection: ModelSelection | None = None

    @property
    def n_inliers(self) -> int:
        return int(self.inliers.sum())


def _check_threshold(threshold) -> float:
    try:
        t = float(threshold)
    except (TypeError, ValueError):
        raise InputError(f"threshold must be a positive number of pixels, got {threshold!r}") from None
    if not np.isfinite(t) or t <= 0:
        raise InputError(f"threshold must be a positive number of pixels, got {threshold!r}")
    return t


def _inputs(x1, x2, method, methods, threshold, rng, min_count):
    """Validated matches, threshold and generator of a public estimator (``InputError`` on bad input)."""
    check_choice(method, methods, "method")
    threshold = _check_threshold(threshold)
    a, b = point_pairs(x1, x2, min_count)
    return a, b, threshold, as_rng(rng)


def _f_error(F, x1, x2):
    return np.abs(_sampson(F, x1, x2))


def _h_error(H, x1, x2):
    return np.linalg.norm(_sampson_h(H, x1, x2), axis=1)


# Per model: its error (px) for the support and inliers, its minimal count, and whether USAC's own model
# is offered to the refinement as a start (the F fit keeps the better of it and the 8-point estimate; the
# H fit always starts from its DLT).
_MODELS = {"F": (_f_error, 8, True), "H": (_h_error, 4, False)}


def _fit(a, b, what, fit, *, robust, threshold, rng, rechecks=_RECHECKS, iters=None, contender=None):
    """Shared robust loop: USAC's model, ``fit(support, init)`` on the matches it puts within ``SUPPORT *
    threshold``, then refit while the refined model changes that support. With ``contender``, USAC's model
    is returned unrefined when it keeps fewer than that fraction of the matches as inliers.

    Returns the model, the inliers (``error < threshold``) and the support it was fitted to (all matches
    when not robust).
    """
    error, min_count, init_robust = _MODELS[what]
    if not robust:
        inl = np.ones(len(a), bool)
        return fit(a, b, None), inl, inl
    kw = {} if iters is None else {"max_iters": iters}
    inl, M_cv = usac_inliers(a, b, model=what, threshold=threshold, rng=rng, **kw)
    if inl.sum() < min_count:
        raise DegenerateError(
            f"robust {what} estimation kept {inl.sum()} inliers, at least {min_count} are needed",
            code=Reason.TOO_FEW,
        )
    if contender is not None and inl.sum() < contender * len(a):
        return M_cv, inl, inl
    support = error(M_cv, a, b) < SUPPORT * threshold
    if support.sum() < min_count:
        support = inl
    check_spread(a[support], f"x1 ({what} inliers)")
    check_spread(b[support], f"x2 ({what} inliers)")
    M = fit(a[support], b[support], M_cv if init_robust else None)
    for _ in range(rechecks):
        new = error(M, a, b) < SUPPORT * threshold
        if new.sum() < min_count or np.array_equal(new, support):
            break
        support = new
        M = fit(a[support], b[support], M)
    inl = error(M, a, b) < threshold
    if inl.sum() < min_count:
        raise DegenerateError(
            f"the refined {what} keeps {inl.sum()} inliers, at least {min_count} are needed",
            code=Reason.TOO_FEW,
        )
    return M, inl, support


def _cost(method: str, F: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    if method == "min-dist":
        return float((_distances(F, a, b) ** 2).sum())
    return float((_sampson(F, a, b) ** 2).sum())


def _fit_f(a, b, method, robust, threshold, rng, *, quick=False, options=_QUICK):
    def fit(x1, x2, init):
        F = _eight_point(x1, x2)
        if method == "8point":
            return F
        # Start from the better of our 8-point and the given model (OpenCV's, or the previous round's).
        if (
            init is not None
            and np.linalg.matrix_rank(init) >= 2
            and _cost(method, init, x1, x2) < _cost(method, F, x1, x2)
        ):
            F = init
        return _refine(x1, x2, F, method, _QUICK_NFEV if quick else None)

    return _fit(a, b, "F", fit, robust=robust, threshold=threshold, rng=rng, **(options if quick else {}))


def _fit_h(a, b, method, robust, threshold, rng, *, quick=False, options=_QUICK):
    def fit(x1, x2, init):
        H = _dlt(x1, x2)
        return H if method == "dlt" else _refine_h(x1, x2, H, method, _QUICK_NFEV if quick else None)

    return _fit(a, b, "H", fit, robust=robust, threshold=threshold, rng=rng, **(options if quick else {}))


# A robust fit is significant when random matches would give USAC's search a support as large with a
# probability below CHANCE (USAC draws up to 10^4 hypotheses: 1e-6 is 1 % over all of them), and when it
# has at least MIN_EXCESS matches beyond the minimal sample.
CHANCE = 1e-6
MIN_EXCESS = 3
_SHIFTS = 8  # unrelated pairings that measure the chance rate


def significant(error, M, a, b, inliers, *, minimal: int, threshold: float) -> bool:
    """Whether more matches support the model ``M`` than chance would: random matches give any model a
    support of its ``minimal`` sample plus a binomial share, with rate ``p``, of the ``m = N - minimal`` others.

    ``p`` is measured on unrelated pairs (``x1`` against ``x2`` shifted along the list, ``_SHIFTS`` times;
    at least one such pair counted), so it adapts to the point layout and the threshold. On 100 random
    matches in a 500-px image ``p`` is about 1 % and USAC's best F has 11-14 inliers: 29 of 30 such sets are
    rejected (and every H); on real data the inliers exceed the bound many times over.

    Parameters
    ----------
    error : callable ``(M, x1, x2) -> (N,)``
        The model's error per match, pixels (as the inliers were selected).
    M : ndarray (3, 3)
        The model.
    a, b : ndarray (N, 2)
        All matches.
    inliers : ndarray (N,) bool
        The model's inliers.
    minimal : int
        Size of the minimal sample (7 for F, 4 for H).
    threshold : float
        The inlier threshold, pixels.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import two_view
    >>> from selfcal.twoview import fundamental, sampson_distance
    >>> s = two_view(rng=0, n_points=100, noise=0.5, outliers=0.3)
    >>> r = fundamental(s.x1, s.x2, rng=0)
    >>> significant(sampson_distance, r.F, s.x1, s.x2, r.inliers, minimal=7, threshold=1.0)
    True
    """
    n = len(a)
    shifts = np.unique(np.linspace(1, n - 1, _SHIFTS).astype(int))
    hits = sum(int((error(M, a, np.roll(b, k, axis=0)) < threshold).sum()) for k in shifts)
    p = max(hits, 1) / (n * len(shifts))
    excess = int(inliers.sum()) - minimal
    return bool(excess >= MIN_EXCESS and binom.sf(excess - 1, n - minimal, p) < CHANCE)


# Why F is not unique, per configuration other than GENERAL (the words and the code of the refusal).
_NOT_GENERAL = {
    Configuration.PLANAR: (
        "the matches are PLANAR: a homography explains them, F is not unique",
        Reason.PLANAR_SCENE,
    ),
    Configuration.PANORAMIC: (
        "the matches are PANORAMIC: the camera only rotated (a homography explains them), F is not defined",
        Reason.DEGENERATE_GEOMETRY,
    ),
    Configuration.DEGENERATE: (
        "the matches are DEGENERATE: the views did not move, F is not defined",
        Reason.DEGENERATE_GEOMETRY,
    ),
}


def _not_general(configuration: Configuration, chance: bool) -> DegenerateError:
    if chance:
        return DegenerateError(
            "the matches are DEGENERATE: no more of them agree with F than random matches would",
            code=Reason.RANDOM_MATCHES,
        )
    message, code = _NOT_GENERAL[configuration]
    return DegenerateError(message, code=code)


def fundamental(
    x1,
    x2,
    *,
    method: str = "min-dist",
    robust: bool = True,
    threshold: float = 1.0,
    rng=None,
    require_general: bool = False,
) -> FundamentalResult:
    """Estimate the fundamental matrix ``F`` (``x2^T F x1 = 0``) from point matches.

    With ``robust=True`` OpenCV's USAC with MAGSAC scoring finds a first model; ``method`` then refines F
    over the minimal rank-2 chart on the matches within ``2 * threshold`` of it (4 sigma if the threshold
    is a 2-sigma gate: the inliers' noise is not truncated), and refits while the refined F changes that
    support. The reported inliers are the matches whose Sampson distance to the final F is below
    ``threshold``. A homography is fitted to the matches supporting F (refined only when it fits at least
    half of them, else it cannot win) and GRIC decides the :class:`Configuration`
    (:func:`selfcal.twoview.select_model`, which reads the threshold as 2 sigma of the pixel noise).

    Parameters
    ----------
    x1, x2 : array_like (N, 2), N >= 8
        Matching pixels in the first and second image.
    method : {"min-dist", "gold", "min-lin", "8point"}, default "min-dist"
        ``"min-dist"``: eq. (22) of Luong–Faugeras (symmetric point-to-epipolar-line distance);
        ``"min-lin"``: eq. (21) (algebraic, ``||F|| = 1``); ``"gold"``: maximum likelihood (reprojection
        error with corrected points); ``"8point"``: the normalised linear estimate alone.
    robust : bool, default True
        Select inliers with USAC/MAGSAC; ``False`` uses every match.
    threshold : float, default 1.0
        Inlier threshold, pixels (Sampson distance, about the reprojection error).
    rng : numpy.random.Generator, int or None
        Seeds the robust sampler (``None``: seed 0, reproducible).
    require_general : bool, default False
        Raise ``DegenerateError`` instead of returning when the configuration is not GENERAL (F not unique).

    Returns
    -------
    FundamentalResult
        For a PLANAR or PANORAMIC configuration ``F`` is not unique (any ``[e2]_x H`` fits) and
        ``covariance`` is ``None``: check ``configuration`` before using ``F``. With ``robust=True`` a
        support no larger than random matches would give (fewer than 10 inliers, or 11-14 of 100 unrelated
        matches) is DEGENERATE too.

    Raises
    ------
    InputError
        Fewer than 8 matches, NaN/inf, mismatched shapes, unknown method, bad threshold.
    DegenerateError
        All points coincident or collinear (in either image; ``Reason.DEGENERATE_GEOMETRY``), fewer than 8
        robust inliers (``Reason.TOO_FEW``), or a configuration other than GENERAL with
        ``require_general=True`` (``Reason.PLANAR_SCENE`` for PLANAR, ``Reason.RANDOM_MATCHES`` when the
        support is no more than chance, ``Reason.DEGENERATE_GEOMETRY`` for PANORAMIC or no motion).

    Examples
    --------
    >>> from selfcal.simulate import two_view
    >>> s = two_view(rng=0, n_points=200, noise=0.5, outliers=0.3)
    >>> r = fundamental(s.x1, s.x2, rng=0)
    >>> r.configuration.name, bool(r.rms < 1.0), bool((r.inliers == ~s.outlier).mean() > 0.9)
    ('GENERAL', True, True)

    A camera that only turned determines no F; ``require_general=True`` refuses:

    >>> p = two_view(rng=0, n_points=200, noise=0.5, motion="rotation")
    >>> fundamental(p.x1, p.x2, rng=0, require_general=True)
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the matches are PANORAMIC: the camera only rotated (a homography explains them), F is not defined
    """
    a, b, threshold, rng = _inputs(x1, x2, method, METHODS, threshold, rng, 8)
    F, inl, sup = _fit_f(a, b, method, robust, threshold, rng)
    try:
        H = _fit_h(a[sup], b[sup], "sampson", robust, threshold, rng, quick=True, options=_SELECTION)[0]
    except DegenerateError:
        H = None
    sel = select_model(a, b, F, H, threshold=threshold)
    chance = robust and not significant(_f_error, F, a, b, inl, minimal=7, threshold=threshold)
    if chance:
        sel = replace(sel, configuration=Configuration.DEGENERATE)  # no more support than random matches get
    if require_general and sel.configuration is not Configuration.GENERAL:
        raise _not_general(sel.configuration, chance)
    cov = None
    if sel.configuration is Configuration.GENERAL:
        try:
            cov = _fundamental_covariance(F, a[sup], b[sup])
        except DegenerateError:
            cov = None
    rms = float(np.sqrt(np.mean(_distances(F, a[inl], b[inl]) ** 2)))
    return FundamentalResult(F, inl, rms, cov, sel.configuration, method, sel, H)


def homography(
    x1,
    x2,
    *,
    robust: bool = True,
    threshold: float = 1.0,
    rng=None,
    method: str = "sampson",
    classify: bool = True,
) -> HomographyResult:
    """Estimate the homography ``H`` (``x2 ~ H x1``) from point matches: normalised DLT then non-linear
    refinement on the (robust) inliers.

    Parameters
    ----------
    x1, x2 : array_like (N, 2), N >= 4
        Matching pixels in the first and second image.
    robust : bool, default True
        Start from OpenCV USAC/MAGSAC, refine on the matches within ``2 * threshold`` of it, refit while the
        refined H changes them; inliers are then those within ``threshold`` of the final H.
    threshold : float, default 1.0
        Inlier threshold, pixels (Sampson error of H, about the reprojection error).
    rng : numpy.random.Generator, int or None
        Seeds the robust sampler.
    method : {"sampson", "gold", "dlt"}, default "sampson"
        Refinement criterion (see :func:`selfcal.twoview.refine_homography`); ``"dlt"``: none.
    classify : bool, default True
        Also fit F (a quicker robust fit, Sampson criterion) and decide the configuration by GRIC (needs 8
        matches).

    Returns
    -------
    HomographyResult

    Raises
    ------
    InputError
        Fewer than 4 matches, NaN/inf, mismatched shapes, unknown method, bad threshold.
    DegenerateError
        Coincident or collinear points or a singular homography (``Reason.DEGENERATE_GEOMETRY``), fewer than
        4 robust inliers (``Reason.TOO_FEW``).

    Examples
    --------
    >>> from selfcal.simulate import two_view
    >>> s = two_view(rng=0, n_points=200, noise=0.5, outliers=0.3, motion="rotation")
    >>> r = homography(s.x1, s.x2, rng=0)
    >>> r.configuration.name, bool(r.rms < 1.0)
    ('PANORAMIC', True)

    Points on one line determine no homography:

    >>> import numpy as np
    >>> line = np.stack([np.arange(10.0), 2.0 * np.arange(10.0)], axis=1)
    >>> homography(line, line + 5.0)
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the points in x1 are collinear
    """
    a, b, threshold, rng = _inputs(x1, x2, method, H_METHODS, threshold, rng, 4)
    H, inl, sup = _fit_h(a, b, method, robust, threshold, rng)
    try:
        cov = _homography_covariance(H, a[sup], b[sup])
    except DegenerateError:
        cov = None
    sel = None
    if classify and len(a) >= 8:
        try:
            # F beats H under GRIC only if it explains some 40 % more matches: below 20 % more, USAC's F
            # is scored unrefined (refining it would only over-fit the noise), and the samples need only
            # find an F supported by that many (99.9 % confidence).
            w = min(0.999, 1.2 * inl.sum() / len(a))
            iters = np.log(1e-3) / np.log1p(-(w**7))
            opts = {**_QUICK, "contender": w, "iters": int(np.clip(iters, 50, _QUICK["iters"]))}
            F = _fit_f(a, b, "sampson", robust, threshold, rng, quick=True, options=opts)[0]
            sel = select_model(a, b, F, H, threshold=threshold, h_covariance=cov)
        except DegenerateError:
            sel = None
        if (
            sel is not None
            and robust
            and not significant(_h_error, H, a, b, inl, minimal=4, threshold=threshold)
        ):
            sel = replace(sel, configuration=Configuration.DEGENERATE)
    rms = float(np.sqrt(np.mean(transfer_errors(H, a[inl], b[inl]) ** 2)))
    return HomographyResult(H, inl, rms, cov, sel.configuration if sel else None, method, sel)
