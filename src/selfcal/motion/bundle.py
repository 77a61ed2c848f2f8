"""Bundle adjustment of shared intrinsics, all poses and all points (the trinocular/multi-view variant of
Luong–Faugeras section 5.3) with ``scipy.optimize.least_squares`` (``trf``, ``x_scale='jac'``, sparse Jacobian):
a robust pass (soft-L1 loss) finds the outlying observations, a plain least-squares pass on the others gives the
maximum-likelihood estimate under Gaussian noise and the covariance of the intrinsics from its Jacobian.

The lens (:mod:`selfcal.lens`) is refined jointly: ``lens="none" | "k1" | "k1k2" | "k1k2k3"`` holds a pinhole
or estimates OpenCV's radial ``k1`` (``k1, k2``; ``k1, k2, k3``) on the normalised coordinates; ``lens="auto"``
climbs the nested ladder none -> k1 -> k1k2 -> k1k2k3, then, for a wide lens, the fisheye branch (OpenCV's
``cv2.fisheye`` / COLMAP's ``OPENCV_FISHEYE``, projecting the camera-frame rays, so rays past 90 degrees refine),
and ``square_pixels="auto"`` tests ``fx = fy`` the same way (see :func:`bundle_adjust`, "Model choice"). The stated covariance covers systematic misfit: it is scaled by the larger of the residuals'
RMS and robust (MAD) scales and, with ``covariance="cluster"``, raised to the per-view cluster-robust
("sandwich") covariance where that is larger: a misfit that the views share grows it, as a view jackknife
would.

Convention: view ``v`` maps world ``X`` to ``x ~ K (R_v X + t_v)``. Gauge: view 0 stays at ``(I, 0)`` and one
translation coordinate (the largest of the view farthest from view 0) is held, which fixes the scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .._validate import as_image_size
from ..camera import Intrinsics
from ..determinacy import assess, principal_point_inside, verdict_from
from ..errors import DegenerateError, InputError
from ..lens import (
    BIC_MARGIN,
    FISHEYE_CHOICES,
    LENS_CHOICES,
    MAX_LENS_FOCAL_REL_STD,
    WIDE_RADIUS,
    LensModel,
    bic_choice,
    check_lens_focal,
    distort,
    distort_jacobian,
    fisheye_from_radial,
    fisheye_project,
    fisheye_project_jacobian,
    rung_label,
    rung_model,
    rung_names,
)
from ..reasons import Reason
from ..records import Verdict, stddev_from
from ._covariance import cluster_covariance, parameter_covariance
from .refine import INTRINSIC_NAMES, LSMR_OPTIONS

#: The trust-region steps of the fits are solved inexactly (LSMR stopped after this many iterations, as
#: truncated-Newton bundle adjusters do): on an ill-conditioned problem (a fisheye through a polynomial lens) an
#: exact step took ~1000 iterations and the eight candidate fits of the lens ladder 110 s; the outer iterations
#: make up for it.
_LSMR = {**LSMR_OPTIONS, "maxiter": 100}
#: Relative cost tolerance of the ladder's candidate fits: the choice needs their residual sums to a part in
#: 1e-6 (a BIC unit is sigma^2, about 1e-3 of the RSS here), so they stop there; the chosen one is then polished
#: to scipy's default, _FINAL_FTOL (the answer moves by about 0.03 sigma between the two).
_CANDIDATE_FTOL = 1e-6
_FINAL_FTOL = 1e-8

__all__ = ["BundleResult", "bundle_adjust"]


@dataclass(frozen=True)
class BundleResult:
    """Result of :func:`bundle_adjust`.

    Attributes
    ----------
    intrinsics, covariance, parameter_names, stddev : the result core (:mod:`selfcal.records`)
        Of the refined intrinsics (``free``; the points eliminated from the covariance); see below for the scale.
    rms : float
        Reprojection RMS over the inlier observations, pixels.
    determinacy : dict
        Parameter name -> :class:`selfcal.determinacy.Determinacy` (the policy, no near-critical rule).
    verdict : Verdict
        ``IMPLAUSIBLE`` (principal point outside the image), ``WEAK`` (a weak parameter) or ``GOOD``.
    rotations, translations : (V, 3, 3), (V, 3) arrays
    points : (N, 3) array
        NaN where not reconstructed.
    errors : (V, N) array
        Reprojection distances, pixels (NaN where unseen).
    inliers : (V, N) bool array
        Observations kept by the robust pass.
    rms_per_view : (V,) array
        Pixels, over the inliers.
    sigma : float
        The estimated noise standard deviation, pixels.
    success : bool
        Of the optimiser.
    lens : LensModel
        The refined lens (:class:`selfcal.lens.LensModel`: model, parameters, their covariance and the reasons
        of the choice).
    square_pixels : bool
        Whether ``fx = fy`` was imposed or chosen (then ``fx`` and ``fy`` share one parameter and their
        covariance entries are equal).
    choice : tuple of str
        The ladder's evidence, one line per candidate model.
    cluster_stddev : dict or None
        The per-view cluster-robust standard deviations by name (None unless ``covariance="cluster"``); the
        stated ``covariance`` is then, parameter by parameter, the larger of the model's (the Jacobian's at the
        robust residual scale) and these.
    """

    intrinsics: Intrinsics
    covariance: np.ndarray
    parameter_names: tuple[str, ...]
    stddev: dict
    rms: float
    determinacy: dict
    verdict: Verdict
    rotations: np.ndarray
    translations: np.ndarray
    points: np.ndarray
    errors: np.ndarray
    inliers: np.ndarray
    rms_per_view: np.ndarray
    sigma: float
    success: bool
    lens: LensModel = LensModel()
    square_pixels: bool = False
    choice: tuple[str, ...] = ()
    cluster_stddev: dict | None = None


def _project(Kp, kl, rvecs, ts, X, cam, pt, fisheye=False):
    R = Rotation.from_rotvec(rvecs[cam]).as_matrix()
    Xc = np.einsum("oij,oj->oi", R, X[pt]) + ts[cam]
    # the fisheye maps the ray itself (rays past 90 degrees project), the polynomial the pinhole point
    x = fisheye_project(Xc, kl) if fisheye else distort(Xc[:, :2] / Xc[:, 2:3], kl)
    u = Kp[0] * x[:, 0] + Kp[4] * x[:, 1] + Kp[2]
    v = Kp[1] * x[:, 1] + Kp[3]
    return np.column_stack([u, v])


def _skews(v):
    """``(M, 3, 3)`` cross-product matrices of ``(M, 3)`` vectors."""
    z = np.zeros(len(v))
    return np.stack(
        [
            np.stack([z, -v[:, 2], v[:, 1]], 1),
            np.stack([v[:, 2], z, -v[:, 0]], 1),
            np.stack([-v[:, 1], v[:, 0], z], 1),
        ],
        axis=1,
    )


def _right_jacobians(w):
    """``(V, 3, 3)`` right Jacobians of SO(3): ``exp([w + d]_x) ~ exp([w]_x) exp([J_r(w) d]_x)``."""
    th = np.linalg.norm(w, axis=1)
    W = _skews(w)
    small = th < 1e-6
    ths = np.where(small, 1.0, th)
    a = np.where(small, 0.5, (1 - np.cos(ths)) / ths**2)
    b = np.where(small, 1.0 / 6.0, (ths - np.sin(ths)) / ths**3)
    return np.eye(3) - a[:, None, None] * W + b[:, None, None] * (W @ W)


def _project_jacobian(Kp, A, kl, rvecs, ts, X, cam, pt, fisheye=False):
    """``(M, 2, k + l + 9)`` derivatives of each projection by the ``k`` free intrinsic parameters (the columns
    of ``A``: ``q = q_fixed + A p``), the ``l`` lens coefficients ``kl``, the view's rotation vector and
    translation, and the point."""
    R = Rotation.from_rotvec(rvecs).as_matrix()
    Ro = R[cam]
    Xw = X[pt]
    Xc = np.einsum("oij,oj->oi", Ro, Xw) + ts[cam]
    z = Xc[:, 2]
    one, zero = np.ones_like(z), np.zeros_like(z)
    if fisheye:
        xd = fisheye_project(Xc, kl)
        Dc, Dk = fisheye_project_jacobian(Xc, kl)  # (M, 2, 3) by the ray, (M, 2, l)
    else:
        xn = Xc[:, :2] / z[:, None]
        xd = distort(xn, kl)
        Dx, Dk = distort_jacobian(xn, kl)  # (M, 2, 2), (M, 2, l)
        # d xn / d Xc
        N = np.stack(
            [np.stack([1 / z, zero, -xn[:, 0] / z], axis=1), np.stack([zero, 1 / z, -xn[:, 1] / z], axis=1)],
            axis=1,
        )
        Dc = Dx @ N
    Jq = np.stack(
        [
            np.stack([xd[:, 0], zero], axis=1),
            np.stack([zero, xd[:, 1]], axis=1),
            np.stack([one, zero], axis=1),
            np.stack([zero, one], axis=1),
            np.stack([xd[:, 1], zero], axis=1),
        ],
        axis=2,
    )  # (M, 2, 5) by fx, fy, cx, cy, skew
    fx, fy, s = Kp[0], Kp[1], Kp[4]
    Kl = np.array([[fx, s], [0.0, fy]])
    A3 = np.einsum("ij,ojk->oik", Kl, Dc)  # (M, 2, 3) d(u, v) / d Xc
    dw = -np.einsum("oij,ojk,okl->oil", Ro, _skews(Xw), _right_jacobians(rvecs)[cam])
    return np.concatenate([Jq @ A, np.einsum("ij,ojk->oik", Kl, Dk), A3 @ dw, A3, A3 @ Ro], axis=2)


#: Options of ``lens=``: the ladder's rungs (see :data:`selfcal.lens.LENS_CHOICES`), the fisheye branch's
#: (:data:`selfcal.lens.FISHEYE_CHOICES`) and ``"auto"``.
LENS_OPTIONS = ("auto", *LENS_CHOICES, *FISHEYE_CHOICES)
#: An ordinary lens: every inlier observation within this many focal lengths of the principal point (37 degrees
#: off the axis through a pinhole, a diagonal field of view up to 74 degrees: a 28 mm full-frame lens or longer).
ORDINARY_RADIUS = 0.75
#: On an ordinary lens (:data:`ORDINARY_RADIUS`) the fisheye branch's winner replaces the best polynomial
#: candidate only on very strong evidence (BIC lower by at least this; Kass & Raftery 1995): there both
#: families image the observed rays alike, and OpenCV's and COLMAP's users read an ordinary lens as
#: ``plumb_bob`` / ``RADIAL`` (measured on strecha-entry-P10, 0.67 focal lengths: fisheye k1, k2 by 9.8 over
#: RADIAL3, the focal the same to 0.01 %).
FISHEYE_EVIDENCE = 10.0


def fisheye_earned(best, bic: dict, radius: float) -> bool:
    """Whether the candidate ``best`` (``(rung, square_pixels)``) of the scores ``bic`` stands: any polynomial
    candidate does, and a fisheye rung does on a view wider than :data:`ORDINARY_RADIUS` focal lengths (the
    largest inlier ``radius``) or where it beats every polynomial candidate's score by :data:`FISHEYE_EVIDENCE`.

    >>> bic = {("k1k2k3", False): 109.8, ("fisheye-k1k2", False): 100.0, ("none", False): 112.3}
    >>> fisheye_earned(("fisheye-k1k2", False), bic, 0.55)
    False
    >>> fisheye_earned(("fisheye-k1k2", False), bic, 0.8)  # a wide view: the fisheye stays
    True
    """
    if best[0] not in FISHEYE_CHOICES or radius > ORDINARY_RADIUS:
        return True
    poly = [bic[key] for key in bic if key[0] not in FISHEYE_CHOICES]
    return not poly or min(poly) - bic[best] >= FISHEYE_EVIDENCE


def _n_lens(rung: str) -> int:
    return len(rung_names(rung))


def _pinhole_radius(mask, cams, X) -> float:
    """The largest pinhole radius ``|X_c[:2]| / Z_c`` of the observations in ``mask`` in front of their view."""
    cam, pt = np.nonzero(mask)
    Xc = np.einsum("oij,oj->oi", Rotation.from_rotvec(cams[cam, :3]).as_matrix(), X[pt]) + cams[cam, 3:]
    front = Xc[:, 2] > 0
    r = np.hypot(Xc[front, 0], Xc[front, 1]) / Xc[front, 2]
    return float(np.nanmax(r, initial=1e-3))


def _image_radius(obs, mask, q) -> float:
    """The largest distance of an observation in ``mask`` from the principal point, in focal lengths."""
    K = Intrinsics.from_params(q)
    x = obs[mask]
    y = (x[:, 1] - K.cy) / K.fy
    return float(np.max(np.hypot((x[:, 0] - K.cx - K.skew * y) / K.fx, y), initial=0.0))


# ``lens="auto"``: the criterion is selfcal.lens's (bic_choice with BIC_MARGIN; check_lens_focal refuses a
# lens whose focal relative standard deviation exceeds MAX_LENS_FOCAL_REL_STD while the pinhole's does not).


def _intrinsic_map(free, square: bool):
    """``(names, A)``: the refined intrinsic parameter names and the ``(5, k)`` map ``q = q_fixed + A p``
    (with ``square``, ``fx`` and ``fy`` share the parameter ``"f"``)."""
    names, cols = [], []
    for n in INTRINSIC_NAMES:
        if n not in free or (square and n == "fy"):
            continue
        c = np.zeros(5)
        if square and n == "fx":
            c[:2] = 1.0
            names.append("f")
        else:
            c[INTRINSIC_NAMES.index(n)] = 1.0
            names.append(n)
        cols.append(c)
    A = np.array(cols).T if cols else np.zeros((5, 0))
    return tuple(names), A


def bundle_adjust(
    observations,
    K: Intrinsics,
    rotations,
    translations,
    points,
    *,
    free: tuple[str, ...] = ("fx", "fy", "cx", "cy"),
    lens: str = "none",
    square_pixels: bool | str = False,
    covariance: str = "model",
    loss_scale: float = 2.0,
    outlier_threshold: float | None = None,
    why: str = "",
    max_nfev: int = 100,
    image_size=None,
) -> BundleResult:
    """Refine shared intrinsics (the ``free`` ones), the lens, all poses and all points by minimising
    reprojection error.

    Parameters
    ----------
    observations : (V, N, 2) array
        Pixels (distorted, as observed), NaN where unseen.
    K : Intrinsics
        Starting intrinsics; the parameters not in ``free`` stay fixed.
    rotations, translations : (V, 3, 3), (V, 3) arrays
        Starting poses; view 0 must be ``(I, 0)`` (it fixes the gauge).
    points : (N, 3) array
        Starting points, NaN for points left out.
    free : tuple of str
        Refined intrinsic names from ``("fx", "fy", "cx", "cy", "skew")``.
    lens : {"none", "k1", "k1k2", "k1k2k3", "fisheye-k1", .., "fisheye-k1k2k3k4", "auto"}, default "none"
        The radial lens (:mod:`selfcal.lens`, started at 0): a pinhole, ``k1``, ``k1, k2``, ``k1, k2, k3``, a
        fisheye (``OPENCV_FISHEYE``) with its first 1-4 coefficients free (the others 0; started equidistant,
        k = 0, at ``K``'s focal), or the ladder's choice (below).
    square_pixels : bool or "auto", default False
        ``True`` imposes ``fx = fy`` (one focal parameter), ``"auto"`` tests it (below); only with ``fx`` and
        ``fy`` both free.
    covariance : {"model", "cluster"}, default "model"
        ``"model"``: the Jacobian's ``(J^T J)^-1`` at the robust residual scale (below). ``"cluster"``: also
        the cluster-robust covariance with the views as clusters
        (:func:`selfcal.motion._covariance.cluster_covariance`), each standard deviation raised to it where
        that is larger (the correlations kept): where the model holds the two agree up to sampling noise;
        where a misfit is shared by a view's residuals (a lens the model does not hold, a real camera's
        residual distortion) the sandwich grows with it.
    loss_scale : float
        Scale (pixels) of the soft-L1 loss of the robust pass.
    outlier_threshold : float or None
        Observations with a reprojection error above it after the robust pass are dropped; default
        ``max(3 loss_scale, 5 sigma)`` with ``sigma`` a robust (MAD) estimate of the noise.
    why : str
        Description of the configuration, quoted if the intrinsics turn out undetermined.
    max_nfev : int
        Evaluation budget of each pass.
    image_size : (width, height), optional
        The scale of the lengths for ``determinacy`` and the image for ``verdict``; default the extent of the
        observations (the largest coordinate seen, plus one).

    Model choice
    ------------
    The robust pass uses the richest candidate (``k1, k2`` and ``fx != fy`` under "auto"), so that the outliers
    are those of a model that can fit the lens; every candidate is then refined on the same inliers from that
    solution and scored by BIC on the refined residuals, ``RSS_m / s^2 + p_m ln(n)``, with ``n`` the number of
    residuals, ``p_m`` the candidate's intrinsic + lens parameter count (poses and points are common to all) and
    ``s^2`` the richest candidate's residual variance (as GRIC does). Every lens of the ladder is scored with
    the aspect free and with ``fx = fy``; the simplest candidate (fewest parameters, then the lower rung, then
    square pixels) whose score is within :data:`selfcal.lens.BIC_MARGIN` of the lowest wins (a richer model
    must earn its parameters: "positive evidence", Kass & Raftery 1995; :func:`selfcal.lens.bic_choice`), and
    ``choice`` lists every candidate's RMS, score and focal.

    The fisheye branch (``lens="auto"``) is tried when the polynomial ladder chose its top rung (``k1k2k3``: the
    series has not settled) or the view is wide (an inlier observation beyond
    :data:`selfcal.lens.WIDE_RADIUS` focal lengths from the principal point); otherwise it costs nothing. Its start is the richest polynomial fit with the lens
    turned into the fisheye that images the same rays at the same pixels (:func:`selfcal.lens.fisheye_from_radial`
    over the observed radii), so the fit starts where the polynomial holds. Its fisheye ``k1..k3`` rung is fitted
    first; the branch then goes down (``k1, k2``; ``k1``; each with ``fx = fy``) only while a rung below could
    still come within the margin (branch and bound: a rung fits no better than a richer one, so with ``p``
    parameters under a fit of residual sum ``RSS`` it scores at least ``RSS / s^2 + p ln(n)``), and up to ``k4``
    only when ``k1..k3`` wins; every fitted candidate of both branches is scored together, ``s^2`` then the
    smaller of the two richest fits' residual variances. Measured (benchmarks/lenses.py): a webcam lens (RADIAL3
    chosen) pays one fisheye fit; a polynomial lens the ladder holds with fewer coefficients pays nothing. On a
    view within :data:`ORDINARY_RADIUS` a fisheye winner must beat every polynomial candidate by
    :data:`FISHEYE_EVIDENCE` (:func:`fisheye_earned`), else the polynomials' own choice is kept.
    A chosen lens whose focal's relative standard
    deviation exceeds :data:`selfcal.lens.MAX_LENS_FOCAL_REL_STD` while the pinhole's does not is refused: the
    lens and the focal cannot be told apart.

    Uncertainty: ``(J^T J)^-1`` (points eliminated) is scaled by ``max(s_rms, s_mad)^2``, the larger of the
    residual variance ``|r|^2 / (m - n)`` and the robust scale ``(1.4826 median |r_i|)^2``; with
    ``covariance="cluster"`` each standard deviation is further raised to the per-view sandwich's where that is
    larger. Measured (benchmarks/lenses.py, benchmarks/real.py): a leave-one-view-out jackknife, used before,
    over-covered the simulated lenses (the 95 % interval held the truth in 100 % of the runs, rms z 0.46-0.98:
    the jackknife is biased upward, Efron-Stein) at V re-solves' cost; the sandwich keeps strecha-entry-P10's
    reference within 2.2 sigma.
    When ``square_pixels="auto"`` accepts ``fx = fy``, the stated standard deviations of ``fx`` and ``fy`` are
    at least the free-aspect fit's: the hypothesis was not rejected, which does not make it exact.

    Returns
    -------
    BundleResult

    Raises
    ------
    DegenerateError
        When the normal matrix is singular in the intrinsics or the lens (the views do not determine them):
        ``Reason.UNDETERMINED_PARAMETER``, the parameters named; a view left without inlier: ``Reason.TOO_FEW``;
        the lens and the focal cannot be told apart: ``Reason.LENS_DISTORTION``, both named.

    Examples
    --------
    >>> from selfcal.simulate import multi_view
    >>> s = multi_view(0, n_views=4, n_points=60, noise=0.5)
    >>> K0 = Intrinsics(s.K.fx * 1.05, s.K.fy * 0.95, s.K.cx + 5, s.K.cy - 5)
    >>> ba = bundle_adjust(s.observations, K0, s.rotations, s.translations, s.points, image_size=s.image_size)
    >>> bool(abs(ba.intrinsics.fx / s.K.fx - 1) < 0.02), bool(ba.rms < 0.8), ba.parameter_names
    (True, True, ('fx', 'fy', 'cx', 'cy'))

    Two views that only translate cannot tell the intrinsics from the points' depths:

    >>> X, t = s.points[:40], np.array([1.0, 0.2, 0.1])
    >>> obs = np.stack([s.K.project(X), s.K.project(X + t)])
    >>> bundle_adjust(obs, K0, [np.eye(3)] * 2, [np.zeros(3), t], X, why="pure translation")
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the views do not determine fx, fy, cx, cy (normal matrix rank-deficient, ...): pure translation

    ``exc.code`` is ``Reason.UNDETERMINED_PARAMETER`` and ``exc.parameters`` names them.
    """
    obs = np.asarray(observations, dtype=np.float64)
    Rs = np.asarray(rotations, dtype=np.float64)
    ts = np.asarray(translations, dtype=np.float64)
    X0 = np.asarray(points, dtype=np.float64)
    V, N = obs.shape[:2]
    if Rs.shape != (V, 3, 3) or ts.shape != (V, 3) or X0.shape != (N, 3):
        raise InputError(
            f"need rotations (V,3,3), translations (V,3), points (N,3) for observations {obs.shape}, "
            f"got {Rs.shape}, {ts.shape}, {X0.shape}"
        )
    if not (np.allclose(Rs[0], np.eye(3)) and np.allclose(ts[0], 0)):
        raise InputError("view 0 must be at the origin (R = I, t = 0): it fixes the gauge")
    bad = [f for f in free if f not in INTRINSIC_NAMES]
    if bad:
        raise InputError(f"free must be names from {INTRINSIC_NAMES}, got {free}")
    if lens not in LENS_OPTIONS:
        raise InputError(f"lens must be one of {LENS_OPTIONS}, got {lens!r}")
    if square_pixels not in (True, False, "auto"):
        raise InputError(f"square_pixels must be True, False or 'auto', got {square_pixels!r}")
    if covariance not in ("model", "cluster"):
        raise InputError(f"covariance must be 'model' or 'cluster', got {covariance!r}")
    can_square = "fx" in free and "fy" in free
    squares = (
        [False, True] if square_pixels == "auto" and can_square else [bool(square_pixels) and can_square]
    )
    rungs = list(LENS_CHOICES) if lens == "auto" else [lens]
    order = rungs + [r for r in FISHEYE_CHOICES if r not in rungs]  # the rungs' rank: polynomial first
    seen = np.isfinite(obs).all(axis=2) & np.isfinite(X0).all(axis=1)[None, :]
    # Scale gauge: hold the largest translation coordinate of the view farthest from view 0.
    far = 1 + int(np.argmax(np.linalg.norm(ts[1:], axis=1)))
    cam_free = np.ones((V, 6), dtype=bool)
    cam_free[0] = False
    cam_free[far, 3 + int(np.argmax(np.abs(ts[far])))] = False
    cams = np.hstack([Rotation.from_matrix(Rs).as_rotvec(), ts])
    q = K.params.copy()
    if squares[0]:
        q[:2] = np.sqrt(q[0] * q[1])

    # Robust pass with the richest candidate: its outliers are not the lens's periphery.
    rich = rungs[-1], squares[0]
    names, A = _intrinsic_map(free, rich[1])
    fish = rich[0] in FISHEYE_CHOICES
    # a fisheye asked for starts equidistant (k = 0) at the start's focal
    q, kl, cams, X, _ = _solve(
        obs,
        seen,
        q,
        A,
        np.zeros(_n_lens(rich[0])),
        cams,
        cam_free,
        X0,
        "soft_l1",
        loss_scale,
        max_nfev,
        fisheye=fish,
    )
    err = _errors(obs, q, kl, cams, X, fish)
    if outlier_threshold is None:
        # Median of a 2D Gaussian error norm is sigma sqrt(2 ln 2).
        sigma_r = np.nanmedian(err[seen]) / np.sqrt(2 * np.log(2))
        outlier_threshold = max(3.0 * loss_scale, 5.0 * sigma_r)
    inl = seen & (err < outlier_threshold)
    inl[:, inl.sum(axis=0) < 2] = False  # a point seen once is not determined
    X[~inl.any(axis=0)] = np.nan
    n_pts = int(inl.any(axis=0).sum())

    fits = {}

    def fit(rung, square, start, ftol=_CANDIDATE_FTOL):
        q0, kl0, cams0, X0_ = start
        q0 = q0.copy()
        if square:
            q0[:2] = np.sqrt(q0[0] * q0[1])
        kl0 = np.concatenate([kl0, np.zeros(4)])[: _n_lens(rung)]
        names, A = _intrinsic_map(free, square)
        out = _solve(
            obs,
            inl,
            q0,
            A,
            kl0,
            cams0,
            cam_free,
            X0_,
            "linear",
            loss_scale,
            max_nfev,
            ftol=ftol,
            fisheye=rung in FISHEYE_CHOICES,
        )
        fits[(rung, square)] = (names, A, *out)
        return out[:4]

    def rss(key):
        return float(np.sum(fits[key][-1].fun ** 2))

    def nested(inner, outer):
        """A model fits at least as well as one it contains: where ``outer`` fits worse, its fit stopped short
        (the inexact steps crawl along a valley) and it restarts from ``inner``'s solution, the better kept."""
        if rss(outer) <= rss(inner):
            return
        before = fits[outer]
        fit(*outer, fits[inner][2:6])
        if float(np.sum(before[-1].fun ** 2)) < rss(outer):
            fits[outer] = before

    def ladder(branch, start):
        """Down ``branch`` from ``start`` (a fit of its top rung), each from the richer rung's solution, then
        each rung with ``fx = fy``."""
        for rung in branch[-2::-1]:
            fit(rung, rich[1], start)
        for lower, upper in zip(branch, branch[1:], strict=False):
            nested((lower, rich[1]), (upper, rich[1]))
        for rung in branch:
            for sq in squares[1:]:
                fit(rung, sq, fits[(rung, rich[1])][2:6])
                nested((rung, sq), (rung, rich[1]))

    ladder(rungs, fit(rich[0], rich[1], (q, kl, cams, X)))
    n_res = 2 * int(inl.sum())

    def n_par(key):
        return len(fits[key][0]) + _n_lens(key[0])

    def choose(s2, keys=None):
        """The simplest of ``keys`` (default: every fit) within BIC_MARGIN of the lowest score
        (selfcal.lens.bic_choice)."""
        keys = list(fits) if keys is None else keys
        i, scores = bic_choice(
            [rss(key) for key in keys],
            [n_par(key) for key in keys],
            n_res,
            s2,
            rank=[(n_par(key), order.index(key[0]), not key[1]) for key in keys],
        )
        return keys[i], dict(zip(keys, scores, strict=True))

    def s2_of(key):  # the residual variance of a candidate
        return rss(key) / max(n_res - len(fits[key][-1].x), 1)

    s2_ref = s2_of(rich)
    best, bic = choose(s2_ref)
    fisheye_note = ()
    radius = _image_radius(obs, inl, fits[best][2])
    if lens == "auto" and (best[0] == rungs[-1] or radius > WIDE_RADIUS):
        # The fisheye branch, from the richest polynomial fit turned into the fisheye imaging its points alike.
        why_try = (
            f"the view is wide, an observation {radius:.2f} focal lengths from the principal point"
            if radius > WIDE_RADIUS
            else f"the polynomial ladder chose its top rung, {LENS_CHOICES[rungs[-1]]}"
        )
        branch = list(FISHEYE_CHOICES)
        probe = branch[-2], rich[1]  # k1..k3: k4 is tried only when k1..k3 wins (below)
        q_r, kl_r, cams_r, X_r = fits[rich][2:6]
        kl_f = fisheye_from_radial(kl_r, _pinhole_radius(inl, cams_r, X_r), _n_lens(probe[0]))
        fit(*probe, (q_r, kl_f, cams_r, X_r))
        s2_ref = min(s2_ref, s2_of(probe))
        best, bic = choose(s2_ref)
        # Branch and bound: a rung fits no better than a richer one (nested), so a candidate with p parameters
        # below a fit of residual sum `low` scores at least low / s2 + p ln(n); the branch goes down only while
        # some rung below could still come within the margin of the chosen one.
        fewest = min(len(_intrinsic_map(free, sq)[0]) for sq in squares) + 1

        def can_win(low, p):
            return low / s2_ref + p * np.log(n_res) - bic[best] <= BIC_MARGIN

        def with_square(rung):
            for sq in squares[1:]:
                if can_win(rss((rung, rich[1])), n_par((rung, rich[1])) - 1):
                    fit(rung, sq, fits[(rung, rich[1])][2:6])
                    nested((rung, sq), (rung, rich[1]))

        tried = [probe[0]]
        for rung in branch[-3::-1]:
            if not can_win(rss((tried[-1], rich[1])), fewest):
                break
            fit(rung, rich[1], fits[(tried[-1], rich[1])][2:6])
            nested((rung, rich[1]), (tried[-1], rich[1]))
            best, bic = choose(s2_ref)
            tried.append(rung)
        for rung in tried:
            with_square(rung)
        best, bic = choose(s2_ref)
        if best[0] == probe[0]:  # the branch's top chosen: one more coefficient
            fit(branch[-1], rich[1], fits[probe][2:6])
            nested(probe, (branch[-1], rich[1]))
            with_square(branch[-1])
            tried.insert(0, branch[-1])
            best, bic = choose(s2_ref)
        fisheye_note = (
            f"fisheye branch tried, {why_try}: {', '.join(rung_label(r) for r in tried)} fitted"
            + ("" if len(tried) == len(branch) else "; the other rungs could not come within the BIC margin"),
        )
        if not fisheye_earned(best, bic, radius):
            kept, _ = choose(s2_ref, [key for key in fits if key[0] not in FISHEYE_CHOICES])
            fisheye_note += (
                f"{rung_label(kept[0])} kept over {rung_label(best[0])} (BIC {bic[kept] - bic[best]:+.1f}): an ordinary "
                f"lens (every observation within {ORDINARY_RADIUS:g} focal lengths of the principal point) is "
                f"read as a fisheye only on a BIC lower by {FISHEYE_EVIDENCE:g}",
            )
            best = kept

    choice = tuple(
        f"{rung_label(r)}{', fx = fy' if sq else ''}: RMS {np.sqrt(rss((r, sq)) / n_res * 2):.3f} px, "
        f"BIC {bic[(r, sq)] - bic[best]:+.1f} against the chosen one, fx {fits[(r, sq)][2][0]:.2f} px, "
        f"fy {fits[(r, sq)][2][1]:.2f} px"
        for r, sq in sorted(fits, key=lambda key: (order.index(key[0]), key[1]))
    )

    fit(*best, fits[best][2:6], ftol=_FINAL_FTOL)  # the chosen model polished to the default tolerance
    names, A, q, kl, cams, X, res = fits[best]
    fish = best[0] in FISHEYE_CHOICES
    lens_names = rung_names(best[0])
    all_names = names + lens_names
    cov, sigma2 = parameter_covariance(res.jac, res.fun, all_names, n_points=n_pts, why=why)
    s_mad = 1.4826 * float(np.median(np.abs(res.fun)))
    scale2 = max(sigma2, s_mad**2)
    nk = len(all_names)
    cov = cov[:nk, :nk] * (scale2 / sigma2 if sigma2 > 0 else 1.0)
    sigma = float(np.sqrt(scale2))
    if len(rungs) > 1 and best[0] != "none" and "fx" in free:
        _lens_vs_focal(fits, best, cov, all_names, rungs, free, obs, inl, n_pts, why)

    clustered = {}
    if covariance == "cluster" and V > 2:
        cam_of_obs = np.nonzero(inl)[0]
        C = cluster_covariance(res.jac, res.fun, np.repeat(cam_of_obs, 2), n_points=n_pts)
        clustered = dict(zip(all_names, np.sqrt(np.clip(np.diag(C)[:nk], 0, None)), strict=True))
        sd = np.sqrt(np.diag(cov))
        raise_to = np.array(
            [max(1.0, clustered[n] / s) if s > 0 else 1.0 for n, s in zip(all_names, sd, strict=True)]
        )
        cov = cov * np.outer(raise_to, raise_to)

    # Back to the intrinsic names asked for (fx and fy share "f" under square pixels).
    k_int = len(names)
    rows = [INTRINSIC_NAMES.index(f) for f in free]
    Aq = A[rows]  # (len(free), k_int)
    cov_int = Aq @ cov[:k_int, :k_int] @ Aq.T
    lens_cov = cov[k_int:, k_int:].copy()
    if best[1] and len(squares) > 1:
        # fx = fy was accepted, not known: fx and fy keep at least the free-aspect fit's standard deviations
        names_a, A_a, *_, res_a = fits[(best[0], False)]
        cov_a, s2_a = parameter_covariance(
            res_a.jac, res_a.fun, names_a + lens_names, n_points=n_pts, why=why
        )
        s_a = max(s2_a, (1.4826 * float(np.median(np.abs(res_a.fun)))) ** 2) / s2_a
        cov_a = A_a[rows] @ cov_a[: len(names_a), : len(names_a)] @ A_a[rows].T * s_a
        up = np.sqrt(np.maximum(1.0, np.diag(cov_a) / np.maximum(np.diag(cov_int), 1e-300)))
        up[[i for i, f in enumerate(free) if f not in ("fx", "fy")]] = 1.0
        cov_int = cov_int * np.outer(up, up)
    err = _errors(obs, q, kl, cams, X, fish)
    e_in = np.where(inl, err, np.nan)
    counts = inl.sum(axis=1)
    if np.any(counts == 0):
        raise DegenerateError(
            f"views {np.flatnonzero(counts == 0).tolist()} keep no inlier observation", code=Reason.TOO_FEW
        )
    rms_v = np.sqrt(np.nansum(e_in**2, axis=1) / counts)
    R_out = Rotation.from_rotvec(cams[:, :3]).as_matrix()
    R_out[0] = np.eye(3)
    why_lens = (
        (f"lens {rung_label(best[0])} and {'square' if best[1] else 'free-aspect'} pixels chosen by BIC",)
        if len(fits) > 1
        else ()
    ) + fisheye_note
    if fish:  # an OPENCV_FISHEYE lens carries its four coefficients, those not fitted 0 (their variance too)
        n_k = len(kl)
        kl = np.concatenate([kl, np.zeros(4 - n_k)])
        lens_cov = np.pad(lens_cov, (0, 4 - n_k))
    Kf = Intrinsics.from_params(q)
    names = tuple(free)
    stddev = stddev_from(cov_int, names)
    size = _extent(obs) if image_size is None else as_image_size(image_size)
    levels = assess(stddev, Kf, size)
    return BundleResult(
        intrinsics=Kf,
        covariance=cov_int,
        parameter_names=names,
        stddev=stddev,
        rms=float(np.sqrt(np.nansum(e_in**2) / counts.sum())),
        determinacy=levels,
        verdict=verdict_from(levels, implausible=not principal_point_inside(Kf, size)),
        rotations=R_out,
        translations=cams[:, 3:].copy(),
        points=X,
        errors=err,
        inliers=inl,
        rms_per_view=rms_v,
        sigma=sigma,
        success=bool(res.success),
        lens=LensModel(
            rung_model(best[0]),
            tuple(kl),
            lens_cov if lens_names else None,
            why_lens + choice,
        ),
        square_pixels=bool(best[1]),
        choice=choice,
        cluster_stddev={n: float(v) for n, v in clustered.items()} if covariance == "cluster" else None,
    )


def _extent(obs) -> tuple[int, int]:
    """``(width, height)`` of the smallest image holding every observation (pixel centres from 0)."""
    with np.errstate(invalid="ignore"):
        top = np.nanmax(obs.reshape(-1, 2), axis=0)
    return int(np.ceil(top[0])) + 1, int(np.ceil(top[1])) + 1


def _lens_vs_focal(fits, best, cov, all_names, rungs, free, obs, inl, n_pts, why):
    """Refuse a lens the views cannot tell from the focal: its focal is loose while the pinhole's is not."""
    i_f = all_names.index("f" if best[1] else "fx")
    f = fits[best][2][0]
    rel = np.sqrt(cov[i_f, i_f]) / abs(f)
    if rel <= MAX_LENS_FOCAL_REL_STD:
        return
    names0, _, _, _, _, _, res0 = fits[("none", best[1])]
    cov0, _ = parameter_covariance(res0.jac, res0.fun, names0, n_points=n_pts, why=why)
    i0 = names0.index("f" if best[1] else "fx")
    rel0 = np.sqrt(cov0[i0, i0]) / abs(fits[("none", best[1])][2][0])
    check_lens_focal(rel, rel0, rung_names(best[0]), ("f",) if best[1] else ("fx", "fy"), why)


def _solve(
    obs, mask, q, A, kl0, cams0, cam_free, X0, loss, loss_scale, max_nfev, *, ftol=1e-8, fisheye=False
):
    """One ``least_squares`` pass over the observations in ``mask``; parameters: the free intrinsics
    ``p`` (``q = q_fixed + A p``), the lens coefficients, the free pose entries, then the points with an
    observation (the point columns last, as the Schur step expects)."""
    V, N = mask.shape
    k = A.shape[1] + len(kl0)
    k_int = A.shape[1]
    q = np.asarray(q, dtype=np.float64)
    p_int0 = np.linalg.lstsq(A, q, rcond=None)[0] if k_int else np.zeros(0)
    q_fixed = q - A @ p_int0
    pts = np.flatnonzero(mask.any(axis=0))
    col_of_pt = -np.ones(N, dtype=int)
    col_of_pt[pts] = np.arange(len(pts))
    n_cam = int(cam_free.sum())
    cam, pt = np.nonzero(mask)
    uv = obs[cam, pt]

    def unpack(p):
        qq = q_fixed + A @ p[:k_int]
        cams = cams0.copy()
        cams[cam_free] = p[k : k + n_cam]
        X = np.full((N, 3), np.nan)
        X[pts] = p[k + n_cam :].reshape(-1, 3)
        return qq, p[k_int:k], cams, X

    def fun(p):
        qq, kl, cams, X = unpack(p)
        return (_project(qq, kl, cams[:, :3], cams[:, 3:], X, cam, pt, fisheye) - uv).ravel()

    # Each observation's two residuals depend on the intrinsics and lens, its view's free entries and its point.
    col_cam = -np.ones((V, 6), dtype=int)
    col_cam[cam_free] = k + np.arange(n_cam)
    cc = col_cam[cam]
    pc = k + n_cam + 3 * col_of_pt[pt][:, None] + np.arange(3)
    cols_per_obs = np.hstack([np.tile(np.arange(k), (len(cam), 1)), cc, pc])  # (m, k + 6 + 3), -1 = none
    m, w = cols_per_obs.shape
    keep = np.broadcast_to((cols_per_obs >= 0)[:, None, :], (m, 2, w))
    rows = np.broadcast_to((2 * np.arange(m))[:, None, None] + np.arange(2)[None, :, None], (m, 2, w))[keep]
    cols = np.broadcast_to(cols_per_obs[:, None, :], (m, 2, w))[keep]
    n_par = k + n_cam + 3 * len(pts)

    def jac(p):
        qq, kl, cams, X = unpack(p)
        vals = _project_jacobian(qq, A, kl, cams[:, :3], cams[:, 3:], X, cam, pt, fisheye)[keep]
        return sp.csr_matrix((vals, (rows, cols)), shape=(2 * m, n_par))

    p0 = np.concatenate([p_int0, np.asarray(kl0, dtype=np.float64), cams0[cam_free], X0[pts].ravel()])
    res = least_squares(
        fun,
        p0,
        jac=jac,
        method="trf",
        x_scale="jac",
        loss=loss,
        f_scale=loss_scale,
        max_nfev=max_nfev,
        ftol=ftol,
        tr_options=_LSMR,
    )
    qq, kl, cams, X = unpack(res.x)
    return qq, np.asarray(kl).copy(), cams, X, res


def _errors(obs, q, kl, cams, X, fisheye=False):
    V, N = obs.shape[:2]
    cam, pt = np.meshgrid(np.arange(V), np.arange(N), indexing="ij")
    cam, pt = cam.ravel(), pt.ravel()
    with np.errstate(invalid="ignore", divide="ignore"):
        proj = _project(q, kl, cams[:, :3], cams[:, 3:], X, cam, pt, fisheye).reshape(V, N, 2)
    return np.linalg.norm(proj - obs, axis=2)
