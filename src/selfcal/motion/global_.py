"""Global self-calibration (Luong–Faugeras section 4.3, eq. 23): fundamental matrices of the view pairs, a
Kruppa start (MOUV-KRUPPA) or a default guess (MOUV), FACTOR motions, the joint minimisation of the symmetric
epipolar distances over the ``5 n + 4`` unknowns (``5 n + 2`` with the principal point fixed), then bundle
adjustment of the shared intrinsics, all poses and all points (section 5.3's multi-view variant).

(The module is ``global_`` because ``global`` is a Python keyword.)

Convention: view ``v`` maps world ``X`` to ``x ~ K (R_v X + t_v)``; view 0 is ``(I, 0)``; ``x_j^T F x_i = 0``.
"""

from __future__ import annotations

import inspect
import warnings
from dataclasses import dataclass

import cv2
import numpy as np

from .._validate import as_image_size, as_rng
from ..camera import Intrinsics
from ..errors import DegenerateError, InputError
from ..lens import LensModel
from ..linalg import null_vector, rotvec_from_rotation, skew_matrix
from .bundle import bundle_adjust
from .factor import factor, symmetric_epipolar_distances
from .reconstruction import incremental_poses, projection_matrices, reprojection_errors
from .refine import INTRINSIC_NAMES, refine_epipolar

__all__ = ["GlobalCalibration", "calibrate_global", "describe_configuration", "pair_fundamentals"]

# A focal (principal point) standard deviation above this fraction of the focal (image width) means the data
# do not determine it, even when noise keeps the normal matrix numerically regular.
_MAX_REL_STD = 0.25
# Standard deviation (pixels) under which no parameter is called weak, however it compares with the others.
_MIN_WEAK_STD = 0.5
# ... and relative standard deviation (of the focal, or of the image width) under which none is: a 0.3 % focal
# uncertainty is a determined focal, whatever the layout of the cameras.
_MIN_WEAK_REL = 0.005


@dataclass(frozen=True)
class GlobalCalibration:
    """Result of :func:`calibrate_global`.

    Attributes
    ----------
    intrinsics : Intrinsics
    stddev : dict
        Standard deviations (pixels) of the estimated parameters by name (``fx, fy, cx, cy, skew``; fixed ones
        absent).
    covariance : (k, k) array
        Covariance of the estimated parameters, in the order of ``parameters``, from the final Jacobian scaled by
        the residual variance.
    parameters, fixed : tuple of str
        Estimated and fixed intrinsic parameter names.
    poses : tuple of (R (3, 3), t (3,))
        Per view, ``x ~ K (R X + t)``; view 0 is ``(I, 0)``, the scale is arbitrary (see ``reconstruction``).
    points : (N, 3) array
        Reconstructed points, NaN where not triangulated (or rejected as outliers).
    rms : float
        Overall reprojection RMS (pixels) of the inlier observations.
    rms_per_view : (V,) array
    configuration : str
        From the final poses: ``"general"``, ``"two-views"``, ``"collinear-centres"``, ``"coplanar-centres"``,
        ``"planar-motion"`` (coplanar centres, rotation axes perpendicular to their plane: a critical motion
        for self-calibration), ``"ring: close to critical"`` (nearly so, e.g. a turntable or a ring of views)
        or ``"nearly-coplanar-centres"`` (see :func:`describe_configuration`).
    weak : tuple of str
        Estimated parameters the views determine poorly (large relative standard deviation, see
        ``warning``); empty when all are well determined.
    warning : str
        Which parameters are weakly determined and why (also issued as a ``UserWarning``), else "".
    initial : Intrinsics
        The start of eq. (23).
    init_method : str
        ``"kruppa"``, ``"guess"`` or ``"given"``.
    init_note : str
        Why the start is not the one asked for (e.g. the Kruppa equations had no admissible root), else "".
    epipolar_rms : float
        RMS symmetric epipolar distance (pixels) at the end of eq. (23).
    pairs : tuple of (int, int)
        The view pairs (displacements) used in eq. (23).
    inliers : (V, N) bool array
        Observations kept.
    bundle : bool
        Whether bundle adjustment produced the final estimate (else eq. 23 did).
    converged : bool
        Whether the final optimiser met its tolerance within its evaluation budget.
    lens : LensModel
        The radial lens of the bundle adjustment (``PINHOLE`` when none was asked for or chosen), with the
        evidence of the choice in ``lens.reasons``.
    square_pixels : bool
        Whether ``fx = fy`` was imposed or chosen.
    """

    intrinsics: Intrinsics
    stddev: dict
    covariance: np.ndarray
    parameters: tuple[str, ...]
    fixed: tuple[str, ...]
    poses: tuple
    points: np.ndarray
    rms: float
    rms_per_view: np.ndarray
    configuration: str
    initial: Intrinsics
    init_method: str
    init_note: str
    epipolar_rms: float
    pairs: tuple
    inliers: np.ndarray
    bundle: bool
    converged: bool
    weak: tuple[str, ...] = ()
    warning: str = ""
    lens: LensModel = LensModel()
    square_pixels: bool = False

    @property
    def rotations(self) -> np.ndarray:
        return np.array([R for R, _ in self.poses])

    @property
    def translations(self) -> np.ndarray:
        return np.array([t for _, t in self.poses])

    def interval95(self, name: str) -> tuple[float, float]:
        """The 95% confidence interval of an estimated parameter (Gaussian, +-1.96 sigma)."""
        v = getattr(self.intrinsics, name)
        return v - 1.96 * self.stddev[name], v + 1.96 * self.stddev[name]


def _twoview_fundamental():
    """``selfcal.twoview.fundamental`` where it exists, else ``None`` (then OpenCV is used)."""
    try:
        from .. import twoview
    except ImportError:
        return None
    f = getattr(twoview, "fundamental", None)
    return f if inspect.isfunction(f) else None


def _fundamental(x1, x2, threshold, rng):
    est = _twoview_fundamental()
    if est is not None:
        r = est(x1, x2, robust=True, threshold=threshold, rng=rng)
        return np.asarray(r.F), np.asarray(r.inliers, dtype=bool), str(r.configuration.value)
    seed = int(rng.integers(2**31))
    cv2.setRNGSeed(seed)
    F, mask = cv2.findFundamentalMat(x1, x2, cv2.FM_RANSAC, threshold, 0.9999, 5000)
    if F is None or F.shape != (3, 3):
        raise DegenerateError("OpenCV found no fundamental matrix for a pair")
    inl = mask.ravel().astype(bool)
    # Least-squares (normalised 8-point) re-fit on the inliers: RANSAC's model comes from a minimal sample.
    F2, _ = cv2.findFundamentalMat(x1[inl], x2[inl], cv2.FM_8POINT)
    return (F2 if F2 is not None and F2.shape == (3, 3) else F), inl, "general"


def _translation_only(x1, x2, F) -> bool:
    """True when a pure-translation model ``F = [e]_x`` fits as well as the general ``F`` (auto-epipolar)."""
    T = np.diag([1.0, 1.0, 1.0])
    scale = np.abs(np.vstack([x1, x2])).max()
    T[:2, :2] /= scale
    h1 = np.hstack([x1, np.ones((len(x1), 1))]) @ T.T
    h2 = np.hstack([x2, np.ones((len(x2), 1))]) @ T.T
    e = null_vector(np.cross(h1, h2))
    Fe = T.T @ skew_matrix(e) @ T
    d_skew = np.sqrt(np.mean(symmetric_epipolar_distances(Fe, x1, x2) ** 2))
    d_gen = np.sqrt(np.mean(symmetric_epipolar_distances(F, x1, x2) ** 2))
    return bool(d_skew <= 1.5 * d_gen + 1e-9 * scale)


def pair_fundamentals(
    observations, *, min_matches: int = 8, threshold: float = 3.0, max_partners: int = 4, rng=None
):
    """Fundamental matrices of view pairs ``(i, j)``, ``i < j``, sharing at least ``min_matches`` points.

    Each view is paired with the ``max_partners`` views it shares most points with (the union of these
    choices is used, so a view may have more), which keeps the cost linear in the number of views; with
    ``V <= max_partners + 1`` views every pair is used. Uses ``selfcal.twoview.fundamental`` (robust,
    MIN-DIST) where available, else OpenCV RANSAC + 8-point. Pairs whose matches a homography explains as
    well (planar scene, pure rotation: F is not unique) are left out.

    Returns
    -------
    list of ``(i, j, F, idx)``
        ``x_j^T F x_i = 0`` and ``idx`` the indices of the inlier points of the pair.
    dict
        Count of the pairs left out, by reason.
    """
    rng = as_rng(rng)
    obs = np.asarray(observations, dtype=np.float64)
    seen = np.isfinite(obs).all(axis=2)
    V = obs.shape[0]
    common_count = seen.astype(np.int64) @ seen.T.astype(np.int64)
    np.fill_diagonal(common_count, -1)
    chosen = set()
    for i in range(V):
        # Stable sort: ties go to the nearer index, i.e. to neighbours in a sequence.
        for j in np.argsort(-common_count[i], kind="stable")[:max_partners]:
            chosen.add((min(i, int(j)), max(i, int(j))))
    out, skipped = [], {}
    for i, j in sorted(chosen):
        common = np.flatnonzero(seen[i] & seen[j])
        if len(common) < min_matches:
            skipped["too few common points"] = skipped.get("too few common points", 0) + 1
            continue
        x1, x2 = obs[i, common], obs[j, common]
        try:
            F, inl, config = _fundamental(x1, x2, threshold, rng)
        except DegenerateError:
            config = "degenerate"
        if config != "general":
            skipped[config] = skipped.get(config, 0) + 1
        elif inl.sum() < min_matches:
            skipped["too few inliers"] = skipped.get("too few inliers", 0) + 1
        else:
            out.append((i, j, F, common[inl]))
    return out, skipped


def _without_outliers(obs, found):
    """``obs`` with NaN at the observations that the pairs' robust F estimation rejected more often than kept
    (both observations of a rejected match with two views): the start of the reconstruction must be clean, the
    robust bundle adjustment then revisits every observation."""
    seen = np.isfinite(obs).all(axis=2)
    good = np.zeros(seen.shape, dtype=int)
    bad = np.zeros(seen.shape, dtype=int)
    inlier = np.zeros(seen.shape[1], dtype=bool)
    for i, j, _, idx in found:
        common = seen[i] & seen[j]
        inlier[:] = False
        inlier[idx] = True
        for v in (i, j):
            good[v] += common & inlier
            bad[v] += common & ~inlier
    out = obs.copy()
    out[bad > good] = np.nan
    return out


def _pairwise_planar_motion(motions, tol_deg: float = 3.0) -> str:
    """``"planar-motion"`` when every relative rotation turns about one axis (each in its first camera's frame,
    which is that axis for rotations about parallel world axes) and every translation is perpendicular to it."""
    axes, ang = _rotation_axes([R for R, _ in motions])
    if len(motions) < 2 or np.any(ang < np.deg2rad(1.0)):
        return ""
    a0 = axes[np.argmax(ang)]
    t = np.array([t / np.linalg.norm(t) for _, t in motions])
    parallel = np.abs(axes @ a0) >= np.cos(np.deg2rad(tol_deg))
    perpendicular = np.abs(t @ a0) <= np.sin(np.deg2rad(tol_deg))
    return "planar-motion" if np.all(parallel & perpendicular) else ""


def _rotation_axes(Rs) -> tuple[np.ndarray, np.ndarray]:
    """Unit axes and angles (radians) of rotations: the null vector of ``R - I`` (stable near pi, where
    the rotation vector's direction is not), signed by the rotation vector."""
    axes, angles = [], []
    for R in Rs:
        a = null_vector(R - np.eye(3))
        w = rotvec_from_rotation(R)
        axes.append(a if a @ w >= 0 else -a)
        angles.append(np.linalg.norm(w))
    return np.array(axes).reshape(-1, 3), np.array(angles)


def describe_configuration(rotations, translations, *, tol: float = 0.02, near: float = 0.1) -> str:
    """Classify camera centres and rotation axes (see :class:`GlobalCalibration.configuration`).

    ``tol`` and ``near`` bound the ratio of the centres' smallest to largest spread (singular values): below
    ``tol`` the centres are collinear (coplanar); below ``near`` coplanar centres with rotation axes within
    10 degrees of the plane's normal are ``"ring: close to critical"`` (a camera turning about a common axis,
    e.g. a turntable or the Middlebury rings: close to Sturm's planar critical motion).
    """
    Rs = np.asarray(rotations)
    ts = np.asarray(translations)
    V = len(Rs)
    if V == 2:
        return "two-views"
    C = -np.einsum("vji,vj->vi", Rs, ts)
    _, s, Vt = np.linalg.svd(C - C.mean(axis=0))
    if s[1] <= tol * s[0]:
        return "collinear-centres"
    if V < 4 or s[2] > near * s[0]:
        return "general"
    normal = Vt[2]
    # Axes of the relative rotations R_0^T R_v: for R_v = M Q_v (a fixed mount M on a camera turning by Q_v
    # about a world axis) they are that world axis. Rotations under 2 degrees have no reliable axis.
    axes, ang = _rotation_axes([Rs[0].T @ R for R in Rs[1:]])
    big = ang >= np.deg2rad(2.0)
    cos_off = np.abs(axes[big] @ normal) if big.any() else np.zeros(0)
    if s[2] <= tol * s[0]:
        if cos_off.size and np.all(cos_off >= np.cos(np.deg2rad(3.0))):
            return "planar-motion"
        return "coplanar-centres"
    if cos_off.size and np.all(cos_off >= np.cos(np.deg2rad(10.0))):
        return "ring: close to critical"
    return "nearly-coplanar-centres"


_WHY = {
    "collinear-centres": "the camera centres are collinear",
    "coplanar-centres": "the camera centres are coplanar",
    "planar-motion": "planar motion: coplanar camera centres with rotation axes perpendicular to their plane "
    "(a critical motion for self-calibration)",
    "ring: close to critical": "the cameras turn about a common axis with nearly coplanar centres (a ring): "
    "close to the planar critical motion",
    "nearly-coplanar-centres": "the camera centres are nearly coplanar",
    "two-views": "a single displacement determines two intrinsic parameters only (fix the principal point)",
    "general": "",
}


def _check_determined(stddev: dict, K: Intrinsics, image_size, why: str) -> None:
    w = float(image_size[0])
    loose = [
        n
        for n, s in stddev.items()
        if (n in ("fx", "fy") and s > _MAX_REL_STD * abs(getattr(K, n))) or (n not in ("fx", "fy") and s > w)
    ]
    if loose:
        raise DegenerateError(
            f"the views do not determine {', '.join(loose)} (standard deviations "
            + ", ".join(f"{n} {stddev[n]:.3g} px" for n in loose)
            + ")"
            + (f": {why}" if why else "")
        )


def _weak_parameters(stddev: dict, K: Intrinsics, image_size, configuration: str) -> tuple[str, ...]:
    """Estimated parameters the views determine poorly, by relative standard deviation (focal: of the focal;
    principal point, skew: of the image width): above 5% anywhere, or, outside the general configuration,
    above 2.5 times the best-determined parameter's, ``_MIN_WEAK_STD`` px and ``_MIN_WEAK_REL`` (a near-critical motion leaves
    one direction weak while the noise keeps the normal matrix regular)."""
    if not stddev:
        return ()
    w = float(image_size[0])
    rel = {n: s / (abs(getattr(K, n)) if n in ("fx", "fy") else w) for n, s in stddev.items()}
    best = min(rel.values())
    special = configuration not in ("general", "two-views")
    return tuple(
        n
        for n, r in rel.items()
        if r > 0.05
        or (special and len(rel) > 1 and r > 2.5 * best and stddev[n] > _MIN_WEAK_STD and r > _MIN_WEAK_REL)
    )


def _weak_warning(weak, stddev, K, configuration, why) -> str:
    if not weak:
        return ""
    return (
        f"configuration {configuration!r}: the views determine {', '.join(weak)} weakly ("
        + ", ".join(f"{n} = {getattr(K, n):.1f} +- {stddev[n]:.2g} px" for n in weak)
        + ")"
        + (f": {why}" if why else "")
        + "; treat these values with their stated standard deviations, or fix them (e.g. "
        "fix_principal_point=True) or add views off the plane / about another axis"
    )


def _validate(observations, image_size):
    try:
        obs = np.asarray(observations, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"observations must be a numeric (V, N, 2) array: {exc}") from None
    if obs.ndim != 3 or obs.shape[2] != 2:
        raise InputError(f"observations must have shape (V, N, 2), got {obs.shape}")
    if obs.shape[0] < 2:
        raise InputError(f"observations must hold at least 2 views, got {obs.shape[0]}")
    if np.isinf(obs).any():
        raise InputError("observations contain infinite values (use NaN for unseen points)")
    if np.any(np.isnan(obs[..., 0]) != np.isnan(obs[..., 1])):
        raise InputError("observations must be NaN in both coordinates where a point is unseen")
    return obs, as_image_size(image_size)


def _initial(init, Fs, image_size, zero_skew, fix_principal_point):
    """Start of eq. (23) and how it was found (``"given"``, ``"kruppa"``, ``"guess"``) with a note."""
    w, h = image_size
    centre = ((w - 1) / 2.0, (h - 1) / 2.0)
    if isinstance(init, Intrinsics):
        return init, "given", ""
    if init not in (None, "kruppa", "guess"):
        raise InputError(f"init must be None, 'kruppa', 'guess' or an Intrinsics, got {init!r}")
    note = ""
    if init != "guess":
        try:
            from ..kruppa import calibrate as kruppa_calibrate
        except ImportError:
            if init == "kruppa":
                raise InputError("init='kruppa' needs selfcal.kruppa, which is not installed") from None
            kruppa_calibrate, note = None, "selfcal.kruppa is not installed"
        if kruppa_calibrate is not None:
            try:
                K = kruppa_calibrate(
                    Fs,
                    zero_skew=zero_skew,
                    image_size=(w, h),
                    principal_point=centre if fix_principal_point else None,
                ).intrinsics
                return K, "kruppa", ""
            except DegenerateError as exc:
                if init == "kruppa":
                    raise
                # MOUV (the default start) can still succeed where the Kruppa equations have no admissible root.
                note = f"Kruppa failed: {exc}"
    # MOUV's default start (the paper uses 800, 800, 255, 255 for 512x512); COLMAP's 1.2 max(w, h) here.
    f = 1.2 * max(w, h)
    return Intrinsics(f, f, *centre), "guess", note


def calibrate_global(
    observations,
    *,
    image_size,
    init=None,
    fix_principal_point: bool = False,
    zero_skew: bool = True,
    bundle: bool = True,
    min_matches: int = 8,
    threshold: float = 3.0,
    max_partners: int = 4,
    loss_scale: float = 2.0,
    lens: str = "none",
    square_pixels: bool | str = False,
    jackknife: bool = False,
    rng=None,
) -> GlobalCalibration:
    """Self-calibrate a moving camera with constant intrinsics from tracked points (eq. 23 then bundle adjustment).

    Parameters
    ----------
    observations : (V, N, 2) array
        Pixel positions of ``N`` scene points in ``V >= 2`` views, NaN where a point is not seen.
    image_size : (width, height)
        Image size in pixels (for the default start and the fixed principal point, the image centre).
    init : None, "kruppa", "guess" or Intrinsics
        Start of eq. (23): ``None``/``"kruppa"`` — ``selfcal.kruppa.calibrate`` on the pairs' F (MOUV-KRUPPA;
        ``None`` falls back to ``"guess"``, noted in ``init_note``, where the Kruppa equations fail or
        ``selfcal.kruppa`` is missing; ``"kruppa"`` raises instead); ``"guess"`` — focal
        ``1.2 max(w, h)``, principal point at the image centre (MOUV); an ``Intrinsics`` — that start.
    fix_principal_point : bool
        Hold ``(cx, cy)`` at the image centre (or at ``init``'s when given): ``5 n + 2`` unknowns.
    zero_skew : bool
        Hold the skew at 0 (at ``init``'s value when given); else estimate it too.
    bundle : bool
        Finish with bundle adjustment of intrinsics, poses and points (default); else eq. (23) is final.
    min_matches : int
        Pairs of views sharing fewer inlier points are not used as displacements (paper: 8).
    threshold : float
        Inlier threshold (pixels) of the robust fundamental-matrix estimation.
    max_partners : int
        Each view forms displacements with the views it shares most points with, this many (see
        :func:`pair_fundamentals`); all pairs when ``V <= max_partners + 1``.
    loss_scale : float
        Soft-L1 scale (pixels) of the robust bundle-adjustment pass.
    lens, square_pixels, jackknife
        Passed to :func:`selfcal.motion.bundle_adjust` (the lens ladder, the ``fx = fy`` test, the view
        jackknife of the covariance); need ``bundle=True`` unless left at their defaults.
    rng : numpy.random.Generator, int or None
        Seeds robust sampling.

    Returns
    -------
    GlobalCalibration

    Warns
    -----
    UserWarning
        When the views determine some parameters poorly (see ``GlobalCalibration.weak``): e.g. a ring of views
        about a common axis (close to planar motion) leaves the image of the axis' vanishing point weak (fy, cy
        for a vertical axis), collinear centres the focal lengths. The message names them with their
        standard deviations and the configuration.

    Raises
    ------
    InputError
        Malformed observations or options.
    DegenerateError
        No usable pair; pure translation (the Kruppa start is undefined, and no start determines the
        intrinsics); or the views do not determine a parameter (the reason names the configuration).

    Examples
    --------
    >>> from selfcal.simulate import multi_view
    >>> s = multi_view(0, n_views=4, n_points=80, noise=0.5, translation=(2.0, 3.0))
    >>> K0 = Intrinsics(700.0, 1000.0, 256.0, 256.0)
    >>> r = calibrate_global(s.observations, image_size=s.image_size, init=K0)
    >>> bool(abs(r.intrinsics.fx / s.K.fx - 1) < 0.03), r.parameters
    (True, ('fx', 'fy', 'cx', 'cy'))
    """
    obs, size = _validate(observations, image_size)
    rng = as_rng(rng)
    if not bundle and (lens != "none" or square_pixels is not False or jackknife):
        raise InputError("lens, square_pixels and jackknife need bundle=True (eq. 23 is a pinhole's)")
    free = tuple(
        n
        for n in INTRINSIC_NAMES
        if not ((n in ("cx", "cy") and fix_principal_point) or (n == "skew" and zero_skew))
    )
    fixed = tuple(n for n in INTRINSIC_NAMES if n not in free)

    found, skipped = pair_fundamentals(
        obs, min_matches=min_matches, threshold=threshold, max_partners=max_partners, rng=rng
    )
    if not found:
        reasons = ", ".join(f"{n} {why}" for why, n in skipped.items())
        raise DegenerateError(
            f"no pair of views determines a fundamental matrix ({reasons}); planar pairs mean a plane scene, "
            "panoramic ones a camera turning about its centre (see selfcal.rotating)"
        )
    translation = all(_translation_only(obs[i, idx], obs[j, idx], F) for i, j, F, idx in found)
    if translation and (init is None or init == "kruppa"):
        raise DegenerateError(
            "pure translation: every pair is explained by F = [e]_x (no rotation), so the Kruppa equations "
            "do not constrain the intrinsics"
        )
    why_translation = "pure translation (no pair has a rotation)" if translation else ""
    Fs = [F for _, _, F, _ in found]
    K0, how, note = _initial(init, Fs, size, zero_skew, fix_principal_point)
    if fix_principal_point and how != "given":
        K0 = Intrinsics(K0.fx, K0.fy, (size[0] - 1) / 2.0, (size[1] - 1) / 2.0, K0.skew)
    if zero_skew and how != "given":
        K0 = Intrinsics(K0.fx, K0.fy, K0.cx, K0.cy, 0.0)

    pairs, motions, used = [], [], []
    for i, j, F, idx in found:
        try:
            m = factor(F, K0, obs[i, idx], obs[j, idx])
        except DegenerateError:
            continue  # a pair whose F is inconsistent with K0 cannot start eq. (23)
        pairs.append((obs[i, idx], obs[j, idx]))
        motions.append((m.R, m.t))
        used.append((i, j))
    if not pairs:
        raise DegenerateError(
            "no pair's essential matrix puts the points in front of both cameras at the start"
        )

    best = int(np.argmax([len(a) for a, _ in pairs]))
    first = used[best]
    obs_init = _without_outliers(obs, found)

    def configuration_of(K, R, t):
        try:
            return describe_configuration(*incremental_poses(obs_init, K, first, R, t)[:2])
        except DegenerateError:
            return "general"

    # Centres' collinearity/coplanarity survive a wrong start, so the start already names the configuration.
    configuration = _pairwise_planar_motion(motions) or configuration_of(K0, *motions[best])
    why = why_translation or _WHY[configuration]
    fit = refine_epipolar(pairs, K0, motions, free=free, criterion="min-dist", why=why)
    Rs, ts, X = incremental_poses(obs_init, fit.intrinsics, first, fit.motions[best].R, fit.motions[best].t)
    configuration = _pairwise_planar_motion([(m.R, m.t) for m in fit.motions]) or describe_configuration(
        Rs, ts
    )
    why = why_translation or _WHY[configuration]
    lens_fit, square = LensModel(), False
    if not bundle:
        k = len(free)
        cov = fit.covariance[:k, :k]
        stddev = fit.stddev
        _check_determined(stddev, fit.intrinsics, size, why)
        Kf = fit.intrinsics
        err = reprojection_errors(obs, projection_matrices(Kf, Rs, ts), X)
        inliers = np.isfinite(err)
        with np.errstate(invalid="ignore"):
            rms_v = np.sqrt(np.nanmean(err**2, axis=1))
        rms = float(np.sqrt(np.nanmean(err**2)))
        converged = fit.success
    else:
        ba = bundle_adjust(
            obs,
            fit.intrinsics,
            Rs,
            ts,
            X,
            free=free,
            lens=lens,
            square_pixels=square_pixels,
            jackknife=jackknife,
            loss_scale=loss_scale,
            why=why,
        )
        lens_fit, square = ba.lens, ba.square_pixels
        Kf, cov, stddev = ba.intrinsics, ba.covariance, ba.stddev
        _check_determined(stddev, Kf, size, why)
        Rs, ts, X = ba.rotations, ba.translations, ba.points
        inliers, rms_v, rms, converged = ba.inliers, ba.rms_per_view, ba.rms, ba.success
        configuration = _pairwise_planar_motion([(m.R, m.t) for m in fit.motions]) or describe_configuration(
            Rs, ts
        )
        why = why_translation or _WHY[configuration]
    weak = _weak_parameters(stddev, Kf, size, configuration)
    message = _weak_warning(weak, stddev, Kf, configuration, why)
    if message:
        warnings.warn(message, UserWarning, stacklevel=2)
    return GlobalCalibration(
        intrinsics=Kf,
        stddev=stddev,
        covariance=cov,
        parameters=free,
        fixed=fixed,
        poses=tuple((Rs[v].copy(), ts[v].copy()) for v in range(len(Rs))),
        points=X,
        rms=rms,
        rms_per_view=rms_v,
        configuration=configuration,
        initial=K0,
        init_method=how,
        init_note=note,
        epipolar_rms=fit.rms,
        pairs=tuple(used),
        inliers=inliers,
        bundle=bool(bundle),
        converged=bool(converged),
        weak=weak,
        warning=message,
        lens=lens_fit,
        square_pixels=square,
    )
