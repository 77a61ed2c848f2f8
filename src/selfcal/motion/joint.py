"""Joint refinement of the intrinsics and the motions (Luong–Faugeras section 4.3, eq. 23): fundamental matrices
of the view pairs, a Kruppa start (MOUV-KRUPPA) or a default guess (MOUV), FACTOR motions, the joint minimisation
of the symmetric epipolar distances over the ``5 n + 4`` unknowns (``5 n + 2`` with the principal point fixed),
then bundle adjustment of the shared intrinsics, all poses and all points (section 5.3's multi-view variant); the
camera layout (collinear, coplanar centres, planar motion, a ring) and what it leaves weak.

Convention: view ``v`` maps world ``X`` to ``x ~ K (R_v X + t_v)``; view 0 is ``(I, 0)``; ``x_j^T F x_i = 0``.
"""

from __future__ import annotations

import dataclasses
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .._validate import as_image_size, as_rng
from ..camera import Intrinsics
from ..determinacy import (
    Determinacy,
    assess,
    parameters_at,
    principal_point_inside,
    require_determined,
    verdict_from,
)
from ..errors import DegenerateError, InputError
from ..kruppa import calibrate as kruppa_calibrate
from ..lens import LensModel
from ..linalg import null_vector, rotvec_from_rotation, skew_matrix
from ..reasons import Note, Reason
from ..records import Verdict
from ..twoview import fundamental
from .bundle import bundle_adjust
from .factor import factor, symmetric_epipolar_distances
from .reconstruction import incremental_poses, projection_matrices, reprojection_errors
from .refine import INTRINSIC_NAMES, refine_epipolar

__all__ = [
    "GlobalCalibration",
    "calibrate_global",
    "describe_layout",
    "judge_layout",
    "pair_fundamentals",
    "LAYOUTS",
]

#: The camera layouts :func:`describe_layout` names, with what each leaves open (the words of the notes).
LAYOUTS = {
    "general": "",
    "two-views": "a single displacement determines two intrinsic parameters only (fix the principal point)",
    "collinear-centres": "the camera centres are collinear",
    "coplanar-centres": "the camera centres are coplanar",
    "planar-motion": "planar motion: coplanar camera centres with rotation axes perpendicular to their plane "
    "(a critical motion for self-calibration)",
    "ring: close to critical": "the cameras turn about a common axis with nearly coplanar centres (a ring): "
    "close to the planar critical motion",
    "nearly-coplanar-centres": "the camera centres are nearly coplanar",
}
#: The focal lengths (times the image's longer side) of the guessed starts: COLMAP's default, then the shorter
#: focals of wide lenses (a 180-degree equidistant lens on 800x600: 0.4).
GUESS_FOCALS = (1.2, 0.6, 0.3)
#: A rejected observation counts as an error of this many times the best start's RMS (:func:`_truncated_cost`).
CAP_RMS = 5.0
# Layouts that are (close to) a critical motion: a refusal there says CRITICAL_MOTION.
_CRITICAL = ("planar-motion", "ring: close to critical")
# Layouts where the near-critical rule of the determinacy policy applies (one direction weak while the noise keeps
# the normal matrix regular): all but the general one and a single displacement.
_REGULAR = ("general", "two-views")


@dataclass(frozen=True)
class GlobalCalibration:
    """Result of :func:`calibrate_global`.

    Attributes
    ----------
    intrinsics : Intrinsics
    covariance : (k, k) array
        Covariance of the estimated parameters, in the order of ``parameter_names``, from the final Jacobian
        scaled by the residual variance.
    parameter_names : tuple of str
        The estimated intrinsic parameters (among ``fx, fy, cx, cy, skew``).
    stddev : dict
        Standard deviations (pixels) of the estimated parameters by name (fixed ones absent).
    rms : float
        Reprojection RMS (pixels) of the inlier observations at the final estimate (after eq. 23 alone when
        ``bundle=False``).
    determinacy : dict
        Parameter name -> :class:`selfcal.determinacy.Determinacy`, from the policy (with its near-critical rule
        outside the general layout and a single displacement).
    verdict : Verdict
        ``IMPLAUSIBLE`` (principal point outside the image), ``WEAK`` (a parameter weak or worse) or ``GOOD``.
    warnings : tuple of Note
        A ``Reason.WEAK_PARAMETER`` note naming the parameters the views determine poorly (``parameters``), with
        their standard deviations and the layout; empty when all are determined.
    fixed : tuple of str
        Intrinsic parameters held fixed.
    poses : tuple of (R (3, 3), t (3,))
        Per view, ``x ~ K (R X + t)``; view 0 is ``(I, 0)``, the scale is arbitrary (see ``reconstruction``).
    points : (N, 3) array
        Reconstructed points, NaN where not triangulated (or rejected as outliers).
    rms_per_view : (V,) array
    layout : str
        The camera layout, from the final poses: ``"general"``, ``"two-views"``, ``"collinear-centres"``,
        ``"coplanar-centres"``, ``"planar-motion"`` (coplanar centres, rotation axes perpendicular to their
        plane: a critical motion for self-calibration), ``"ring: close to critical"`` (nearly so, e.g. a
        turntable or a ring of views) or ``"nearly-coplanar-centres"`` (see :func:`describe_layout`).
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
    covariance: np.ndarray
    parameter_names: tuple[str, ...]
    stddev: dict
    rms: float
    determinacy: dict
    verdict: Verdict
    fixed: tuple[str, ...]
    poses: tuple
    points: np.ndarray
    rms_per_view: np.ndarray
    layout: str
    initial: Intrinsics
    init_method: str
    init_note: str
    epipolar_rms: float
    pairs: tuple
    inliers: np.ndarray
    bundle: bool
    converged: bool
    warnings: tuple[Note, ...] = ()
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


def _fundamental(x1, x2, threshold, rng):
    r = fundamental(x1, x2, robust=True, threshold=threshold, rng=rng)
    return np.asarray(r.F), np.asarray(r.inliers, dtype=bool), str(r.configuration.value)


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
            if j != i:  # the diagonal (-1) sorts last, but is among the first when V <= max_partners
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


def describe_layout(rotations, translations, *, tol: float = 0.02, near: float = 0.1) -> str:
    """Classify camera centres and rotation axes: the camera layout (see :attr:`GlobalCalibration.layout`).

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


def _refusal_code(layout: str, translation: bool) -> Reason:
    """The code of a refusal for lack of information: the motion's where it is (close to) critical."""
    if translation:
        return Reason.PURE_TRANSLATION
    return Reason.CRITICAL_MOTION if layout in _CRITICAL else Reason.UNDETERMINED_PARAMETER


def _weak_note(weak, stddev, K, layout, why) -> tuple[Note, ...]:
    if not weak:
        return ()
    message = (
        f"layout {layout!r}: the views determine {', '.join(weak)} weakly ("
        + ", ".join(f"{n} = {getattr(K, n):.1f} +- {stddev[n]:.2g} px" for n in weak)
        + ")"
        + (f": {why}" if why else "")
        + "; treat these values with their stated standard deviations, or fix them (e.g. "
        "fix_principal_point=True) or add views off the plane / about another axis"
    )
    return (Note(Reason.WEAK_PARAMETER, message, parameters=tuple(weak)),)


def judge_layout(stddev, K: Intrinsics, image_size, rotations, translations):
    """The determinacy of intrinsics refined over views of the given poses, as :func:`calibrate_global` judges
    its own: ``(layout, levels, warnings)``, a ``Reason.WEAK_PARAMETER`` note naming the weak parameters.

    Raises ``DegenerateError`` when a parameter is without information (``Reason.CRITICAL_MOTION`` for a
    planar motion or a ring, else ``Reason.UNDETERMINED_PARAMETER``; the parameters named).

    Examples
    --------
    >>> from selfcal.motion.joint import judge_layout
    >>> from selfcal.simulate import multi_view
    >>> s = multi_view(0, n_views=4)
    >>> sd = {"fx": 2.0, "fy": 2.0, "cx": 1.5, "cy": 1.5}
    >>> layout, levels, notes = judge_layout(sd, s.K, s.image_size, s.rotations, s.translations)
    >>> layout, sorted(v.name for v in levels.values()), notes
    ('general', ['DETERMINED', 'DETERMINED', 'DETERMINED', 'DETERMINED'], ())
    >>> judge_layout({**sd, "fx": 1e6}, s.K, s.image_size, s.rotations, s.translations)
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the data do not determine fx (±1e+06 px on 640.1, over 5%)
    """
    layout = describe_layout(rotations, translations)
    why = LAYOUTS[layout]
    require_determined(
        stddev, K, image_size, at_least=Determinacy.UNCONSTRAINED, why=why, code=_refusal_code(layout, False)
    )
    levels = assess(stddev, K, image_size, near_critical=layout not in _REGULAR)
    return layout, levels, _weak_note(parameters_at(levels, Determinacy.WEAK), stddev, K, layout, why)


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
            # MOUV (the default start) can still succeed where the Kruppa equations do not give a start.
            note = f"Kruppa failed: {exc}"
    return _guess(image_size, GUESS_FOCALS[0]), "guess", note


def _guess(image_size, scale: float) -> Intrinsics:
    """MOUV's default start (the paper uses 800, 800, 255, 255 for 512x512): focal ``scale max(w, h)``,
    principal point at the image centre."""
    w, h = image_size
    f = scale * max(w, h)
    return Intrinsics(f, f, (w - 1) / 2.0, (h - 1) / 2.0)


def _truncated_cost(result: GlobalCalibration, n_observations: int, cap: float) -> float:
    """Sum of squared reprojection errors, each capped at ``cap`` pixels: the inliers' (their RMS) and
    ``cap^2`` for every observation the refinement rejected, so that fits with different inlier sets compare."""
    n_in = int(np.sum(result.inliers))
    return result.rms**2 * n_in + cap**2 * max(n_observations - n_in, 0)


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
    covariance: str = "model",
    rng=None,
) -> GlobalCalibration:
    """Self-calibrate a moving camera with constant intrinsics from tracked points (eq. 23 then bundle adjustment).

    Parameters
    ----------
    observations : (V, N, 2) array
        Pixel positions of ``N`` scene points in ``V >= 2`` views, NaN where a point is not seen.
    image_size : (width, height)
        Image size in pixels (for the default start, the fixed principal point and the determinacy policy).
    init : None, "kruppa", "guess" or Intrinsics
        Start of eq. (23): ``None``/``"kruppa"`` — ``selfcal.kruppa.calibrate`` on the pairs' F (MOUV-KRUPPA;
        ``None`` falls back to ``"guess"``, noted in ``init_note``, where the Kruppa equations give no start;
        ``"kruppa"`` raises instead); ``"guess"`` — focal ``1.2 max(w, h)``, principal point at the image
        centre (MOUV); an ``Intrinsics`` — that start. With ``None``, where the Kruppa start is refused or
        there is none, the refinement also runs from the guesses of :data:`GUESS_FOCALS` and keeps the answer
        of the lowest truncated reprojection error (:func:`_truncated_cost`), noted in ``init_note``: a wide
        lens's focal is a fraction of the image size, and from 1.2 max(w, h) its bundle adjustment can stop in
        a local minimum (measured on rendered fisheyes: rms 1.6 px at 0.5 px noise, focal +1.7 %, centre
        82 px off) or in a rank-deficient one (refused).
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
    lens, square_pixels, covariance
        Passed to :func:`selfcal.motion.bundle_adjust` (the lens ladder, the ``fx = fy`` test, the per-view
        cluster-robust covariance); need ``bundle=True`` unless left at their defaults.
    rng : numpy.random.Generator, int or None
        Seeds robust sampling.

    Returns
    -------
    GlobalCalibration
        With a ``Reason.WEAK_PARAMETER`` note in ``warnings`` when the views determine some parameters poorly
        (:mod:`selfcal.determinacy`): e.g. a ring of views about a common axis (close to planar motion) leaves
        the image of the axis' vanishing point weak (fy, cy for a vertical axis), collinear centres the focal
        lengths. No Python warning is issued.

    Raises
    ------
    InputError
        Malformed observations or options.
    DegenerateError
        No usable pair (``Reason.NO_OVERLAP``, ``PLANAR_SCENE``, ...); pure translation (``PURE_TRANSLATION``:
        the Kruppa start is undefined, and no start determines the intrinsics); or the views leave a parameter
        without information — its standard deviation beyond the image, or a singular normal matrix
        (``UNDETERMINED_PARAMETER``, or ``CRITICAL_MOTION`` for a planar motion or a ring; the parameters in
        ``exc.parameters``, the layout in the message).

    Examples
    --------
    >>> from selfcal.simulate import multi_view
    >>> s = multi_view(0, n_views=4, n_points=80, noise=0.5, translation=(2.0, 3.0))
    >>> K0 = Intrinsics(700.0, 1000.0, 256.0, 256.0)
    >>> r = calibrate_global(s.observations, image_size=s.image_size, init=K0)
    >>> bool(abs(r.intrinsics.fx / s.K.fx - 1) < 0.03), r.parameter_names, r.layout
    (True, ('fx', 'fy', 'cx', 'cy'), 'general')

    Two views give one displacement, which determines two intrinsic parameters only:

    >>> calibrate_global(s.observations[:2], image_size=s.image_size, init=K0)
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the views do not determine ... a single displacement determines two intrinsic parameters only (fix the principal point)
    """
    obs, size = _validate(observations, image_size)
    rng = as_rng(rng)
    if not bundle and (lens != "none" or square_pixels is not False or covariance != "model"):
        raise InputError("lens, square_pixels and covariance need bundle=True (eq. 23 is a pinhole's)")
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
            "panoramic ones a camera turning about its centre (see selfcal.rotating)",
            code=_SKIP_CODES.get(max(skipped, key=skipped.get), Reason.OTHER) if skipped else Reason.TOO_FEW,
        )
    translation = all(_translation_only(obs[i, idx], obs[j, idx], F) for i, j, F, idx in found)
    if translation and (init is None or init == "kruppa"):
        raise DegenerateError(
            "pure translation: every pair is explained by F = [e]_x (no rotation), so the Kruppa equations "
            "do not constrain the intrinsics",
            code=Reason.PURE_TRANSLATION,
        )
    why_translation = "pure translation (no pair has a rotation)" if translation else ""
    Fs = [F for _, _, F, _ in found]
    K0, how, note = _initial(init, Fs, size, zero_skew, fix_principal_point)

    def solve(K0, how, note):
        return _from_start(
            obs=obs,
            found=found,
            size=size,
            K0=K0,
            how=how,
            note=note,
            free=free,
            fixed=fixed,
            zero_skew=zero_skew,
            fix_principal_point=fix_principal_point,
            translation=translation,
            why_translation=why_translation,
            bundle=bundle,
            lens=lens,
            square_pixels=square_pixels,
            covariance=covariance,
            loss_scale=loss_scale,
        )

    if init is not None:
        return solve(K0, how, note)
    answers, refusal = [], None
    try:
        answers.append(solve(K0, how, note))
    except DegenerateError as exc:
        refusal = exc
    if answers and how == "kruppa":
        return answers[0]
    tried = f"Kruppa start refused ({refusal})" if how == "kruppa" else note
    for scale in GUESS_FOCALS[1 if how == "guess" else 0 :]:
        try:
            answers.append(solve(_guess(size, scale), "guess", ""))
        except DegenerateError as exc:
            refusal = refusal or exc
    if not answers:
        raise refusal
    n_obs = int(np.isfinite(obs[..., 0]).sum())
    cap = CAP_RMS * min(a.rms for a in answers)
    best = min(answers, key=lambda a: _truncated_cost(a, n_obs, cap))
    starts = ", ".join(f"{f:g}" for f in GUESS_FOCALS)
    why_best = (
        f"{tried}; of the starts at focal {starts} max(w, h) ({len(answers)} answered), the one of the lowest "
        f"truncated reprojection error (focal {best.initial.fx:.1f} px, rms {best.rms:.3g} px)"
    )
    return dataclasses.replace(best, init_note=why_best.lstrip("; "))


def _from_start(
    *,
    obs,
    found,
    size,
    K0,
    how,
    note,
    free,
    fixed,
    zero_skew,
    fix_principal_point,
    translation,
    why_translation,
    bundle,
    lens,
    square_pixels,
    covariance,
    loss_scale,
):
    """:func:`calibrate_global` from the start ``K0`` (found by ``how``, with ``note``): eq. (23), then the
    bundle adjustment and the checks."""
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
            "no pair's essential matrix puts the points in front of both cameras at the start",
            code=Reason.INCONSISTENT,
        )

    best = int(np.argmax([len(a) for a, _ in pairs]))
    first = used[best]
    obs_init = _without_outliers(obs, found)

    def layout_of(K, R, t):
        try:
            return describe_layout(*incremental_poses(obs_init, K, first, R, t)[:2])
        except DegenerateError:
            return "general"

    # Centres' collinearity/coplanarity survive a wrong start, so the start already names the layout.
    layout = _pairwise_planar_motion(motions) or layout_of(K0, *motions[best])
    why = why_translation or LAYOUTS[layout]
    with _refusing(layout, translation):
        fit = refine_epipolar(pairs, K0, motions, free=free, criterion="min-dist", why=why)
    Rs, ts, X = incremental_poses(obs_init, fit.intrinsics, first, fit.motions[best].R, fit.motions[best].t)
    layout = _pairwise_planar_motion([(m.R, m.t) for m in fit.motions]) or describe_layout(Rs, ts)
    why = why_translation or LAYOUTS[layout]
    lens_fit, square = LensModel(), False
    if not bundle:
        Kf, cov, stddev = fit.intrinsics, fit.intrinsic_covariance, fit.stddev
        err = reprojection_errors(obs, projection_matrices(Kf, Rs, ts), X)
        inliers = np.isfinite(err)
        with np.errstate(invalid="ignore"):
            rms_v = np.sqrt(np.nanmean(err**2, axis=1))
        rms = float(np.sqrt(np.nanmean(err**2)))
        converged = fit.success
    else:
        with _refusing(layout, translation):
            ba = bundle_adjust(
                obs,
                fit.intrinsics,
                Rs,
                ts,
                X,
                free=free,
                lens=lens,
                square_pixels=square_pixels,
                covariance=covariance,
                loss_scale=loss_scale,
                why=why,
                image_size=size,
            )
        lens_fit, square = ba.lens, ba.square_pixels
        Kf, cov, stddev = ba.intrinsics, ba.covariance, ba.stddev
        Rs, ts, X = ba.rotations, ba.translations, ba.points
        inliers, rms_v, rms, converged = ba.inliers, ba.rms_per_view, ba.rms, ba.success
    # Only a parameter without information refuses, a weak or undetermined one is returned, stated; but no
    # start determines the intrinsics of a pure translation, so there an undetermined one refuses too (with
    # noise its deviation stays under the image's side: 0.5 px, three views, fx 295 +- 175 px).
    require_determined(
        stddev,
        Kf,
        size,
        at_least=Determinacy.UNDETERMINED if translation else Determinacy.UNCONSTRAINED,
        why=why,
        code=_refusal_code(layout, translation),
    )
    if bundle:
        layout = _pairwise_planar_motion([(m.R, m.t) for m in fit.motions]) or describe_layout(Rs, ts)
        why = why_translation or LAYOUTS[layout]
    levels = assess(stddev, Kf, size, near_critical=layout not in _REGULAR)
    weak = parameters_at(levels, Determinacy.WEAK)
    return GlobalCalibration(
        intrinsics=Kf,
        covariance=cov,
        parameter_names=free,
        stddev=stddev,
        rms=rms,
        determinacy=levels,
        verdict=verdict_from(levels, implausible=not principal_point_inside(Kf, size)),
        warnings=_weak_note(weak, stddev, Kf, layout, why),
        fixed=fixed,
        poses=tuple((Rs[v].copy(), ts[v].copy()) for v in range(len(Rs))),
        points=X,
        rms_per_view=rms_v,
        layout=layout,
        initial=K0,
        init_method=how,
        init_note=note,
        epipolar_rms=fit.rms,
        pairs=tuple(used),
        inliers=inliers,
        bundle=bool(bundle),
        converged=bool(converged),
        lens=lens_fit,
        square_pixels=square,
    )


# The code of "no usable pair", from the commonest reason the pairs were left out.
_SKIP_CODES = {
    "too few common points": Reason.NO_OVERLAP,
    "too few inliers": Reason.NO_OVERLAP,
    "planar": Reason.PLANAR_SCENE,
    "panoramic": Reason.DEGENERATE_GEOMETRY,
    "degenerate": Reason.DEGENERATE_GEOMETRY,
}


@contextmanager
def _refusing(layout: str, translation: bool):
    """Re-raise a refinement's "undetermined" refusal with the layout's code (critical motion, translation)."""
    try:
        yield
    except DegenerateError as exc:
        code = _refusal_code(layout, translation)
        if exc.code is not Reason.UNDETERMINED_PARAMETER or code is Reason.UNDETERMINED_PARAMETER:
            raise
        raise DegenerateError(str(exc), code=code, parameters=exc.parameters) from exc
