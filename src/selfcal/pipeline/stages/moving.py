"""The moving-camera path: the Kruppa equations (all roots, then least squares) on the best-supported distinct
displacements give a start, then ``selfcal.motion.calibrate_global`` refines the intrinsics, the motions and the
scene (global refinement, then bundle adjustment) on the multi-view tracks of the pairs' inliers.

The view graph (:func:`view_graph`): an edge per pair with an accepted geometry (a general F, or a homography: a
plane seen by the moving camera, whose matches make tracks but give no F). Its largest connected component is
calibrated and the other views named in a ``Reason.NO_OVERLAP`` note. The initial solve takes the views joined
by general pairs; the others are registered onto it (``selfcal.motion.register_views``: PnP with the refined
intrinsics and lens, triangulation), then one bundle adjustment covers every registered view; a view that cannot
be registered is named in a ``Reason.TOO_FEW`` note and left out. A walk among planar facades, where too few
pairs are general for the Kruppa equations, is registered one view at a time, each followed by a pinhole bundle
adjustment that refines the focal, from several first pairs and focal lengths (:data:`PLANAR_START_FOCALS`),
the start that fits best going on (views of several planes, or of one plane from several poses, determine the
intrinsics once bundle-adjusted).

Pixels as OpenCV; ``x2^T F x1 = 0``; a camera maps ``X`` to ``x ~ K (R X + t)``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ... import kruppa, motion
from ...camera import Intrinsics
from ...errors import DegenerateError, SelfCalError
from ...lens import distort
from ...reasons import Note, Reason
from ...records import PARAMETER_NAMES, Configuration, PairGeometry
from ..choose import is_pure_translation
from ..correspondences import Correspondences
from ..options import CalibrateOptions
from ..progress import Progress
from ..tracks import build_tracks
from .answer import Answer

__all__ = [
    "MovingStage",
    "run",
    "view_graph",
    "check_plausible_start",
    "centre",
    "MAX_KRUPPA_PAIRS",
    "MAX_TRACKS",
    "MIN_EDGE_INLIERS",
]

#: Kruppa takes the fundamental matrices of the best-supported pairs, at most this many.
MAX_KRUPPA_PAIRS = 30
#: Bundle adjustment takes at most this many tracks (the longest ones; with more views, the longest of each view).
MAX_TRACKS = 1500
#: A pair is an edge of the view graph when its accepted geometry (F, or H for a plane seen by the moving
#: camera) keeps at least this many inliers.
MIN_EDGE_INLIERS = 15
#: A focal length outside this range of image diagonals (a field of view wider than ~170 degrees or narrower
#: than ~0.6 degrees for a pinhole) is not a camera but a root of a near-critical motion.
PLAUSIBLE_FOCAL = (0.05, 100.0)


@dataclass(frozen=True)
class MovingStage(Answer):
    """The moving path's :class:`~.answer.Answer` (with ``kruppa_candidates``, ``kruppa_residuals`` — per
    displacement given to Kruppa, the norm of the proportionality error at the Kruppa estimate —
    ``observations``, ``residuals``: the reprojection error of every inlier observation at the final estimate,
    and ``rms_per_view``).

    Attributes
    ----------
    start : str
        ``"kruppa"``, ``"focal guess"`` or ``"homographies"`` (a walk among planes: the focal sweep of
        :func:`_planar_start`): where the refinement started.
    bundle : bool
        Whether bundle adjustment gave the final estimate.
    """

    start: str = "kruppa"
    bundle: bool = False


def centre(size) -> tuple[float, float]:
    """The image centre, pixels (OpenCV's convention: the centre of the top-left pixel is ``(0, 0)``)."""
    return (size[0] - 1) / 2.0, (size[1] - 1) / 2.0


def focal_guess_intrinsics(options: CalibrateOptions, size) -> Intrinsics | None:
    """The prior camera of ``--focal-guess`` (principal point at the centre), or None."""
    f, aspect = options.priors.focal_guess, options.priors.aspect
    if f is None:
        return None
    return Intrinsics(float(f), float(f) / (aspect or 1.0), *centre(size))


def check_plausible_start(start: Intrinsics, size) -> None:
    """Refuse (``Reason.IMPLAUSIBLE``, the focal lengths named) a Kruppa start that is not a camera."""
    diagonal = float(np.hypot(*size))
    lo, hi = PLAUSIBLE_FOCAL[0] * diagonal, PLAUSIBLE_FOCAL[1] * diagonal
    bad = [(n, v) for n, v in (("fx", start.fx), ("fy", start.fy)) if not lo <= v <= hi]
    if bad:
        raise DegenerateError(
            f"the Kruppa equations give an implausible focal length ({', '.join(f'{n} {v:.1f} px' for n, v in bad)}"
            f" for a {size[0]}x{size[1]} image): the displacements are close to a critical motion (for example a "
            "ring of views about one axis) and do not determine the focal length; give --focal-guess",
            code=Reason.IMPLAUSIBLE,
            parameters=tuple(n for n, _ in bad),
        )


def run(
    corr: Correspondences,
    matches: dict,
    pairs: tuple[PairGeometry, ...],
    options: CalibrateOptions,
    rng,
    bar: Progress,
) -> MovingStage:
    """Kruppa for a start, then the global refinement and bundle adjustment, over the largest component of the
    view graph (the other views registered onto the initial solve).

    Raises
    ------
    DegenerateError
        The Kruppa equations refuse (and no focal guess is given), their start is implausible, too few
        consistent tracks, or the refinement refuses (each with its code).
    """
    size = corr.image_size
    fix_pp, zero_skew = options.priors.fix_principal_point, options.priors.zero_skew
    reasons: list[str] = []
    warnings: list[Note] = []
    general = [
        p
        for p in pairs
        if p.configuration is Configuration.GENERAL
        and p.F is not None
        and not is_pure_translation(p, threshold=options.two_view.threshold)
    ]
    edges = view_graph(pairs, corr.n_views, threshold=options.two_view.threshold)
    component = _largest_component(edges, corr.n_views)
    others = [v for v in range(corr.n_views) if v not in component]
    if others and len(component) >= 2:
        warnings.append(
            Note(
                Reason.NO_OVERLAP,
                f"{_names(corr, others)} share no accepted geometry with the largest group of overlapping views "
                f"({len(component)} of {corr.n_views}): left out",
            )
        )
    general = [p for p in general if p.i in component]
    general.sort(key=lambda p: -p.n_inliers)
    core = [v for v in _largest_component([(p, None) for p in general], corr.n_views) if v in component]
    planes = sum(p.configuration is Configuration.PLANAR for p, _ in edges if p.i in component)
    if (
        focal_guess_intrinsics(options, size) is None
        and len(core) < max(3, len(component) // 2)
        and planes >= 2
    ):
        return _planar_walk(corr, matches, edges, component, options, size, reasons, warnings, bar)
    # A ring or turntable repeats the same displacement between every pair of consecutive views: keep one of
    # each (the best supported, as sorted) rather than let the Kruppa stage refuse the repeats.
    covs_all = [p.F_covariance for p in general]
    try:
        distinct = kruppa.distinct_displacements(
            [p.F for p in general], covs_all if all(c is not None for c in covs_all) else None
        )
    except SelfCalError:  # a degenerate F among them: the Kruppa stage below names it
        distinct = list(range(len(general)))
    if len(distinct) < len(general):
        reasons.append(
            f"{len(general) - len(distinct)} of {len(general)} displacements repeat another one "
            "(the same motion between different views): one of each is used for the Kruppa equations"
        )
    use = [general[k] for k in distinct][:MAX_KRUPPA_PAIRS]
    init = focal_guess_intrinsics(options, size)
    if len(use) < (1 if fix_pp else 2) and init is None:
        # say what to do, not the Kruppa equations' count of displacements (one displacement determines the two
        # focal lengths only: with the principal point held)
        raise DegenerateError(
            f"a moving camera needs at least three overlapping views (this input gives {len(use)} usable "
            "displacement(s)): add views, give --focal-guess, or hold the principal point with "
            "--fix-principal-point",
            code=Reason.TOO_FEW,
        )
    covs = [p.F_covariance for p in use]
    start_how, candidates, kr_residuals = "kruppa", (), None
    try:
        with bar.stage("Kruppa equations"):
            kr = kruppa.calibrate(
                [p.F for p in use],
                zero_skew=zero_skew,
                image_size=size,
                init=init,
                covariances=covs if all(c is not None for c in covs) else None,
                principal_point=centre(size) if fix_pp else None,
                rng=rng,
            )
        start = kr.intrinsics
        check_plausible_start(start, size)
        candidates, kr_residuals = tuple(kr.candidates), np.asarray(kr.residuals, dtype=np.float64)
        reasons.append(f"Kruppa equations ({kr.method}) on {len(use)} fundamental matrices gave the start")
    except DegenerateError as exc:
        if init is None:
            raise
        warnings.append(
            Note(
                Reason.FALLBACK,
                f"the Kruppa equations did not determine the intrinsics ({exc}); started from the focal guess",
                parameters=exc.parameters,
            )
        )
        start, start_how = init, "focal guess"
    if fix_pp:
        start = Intrinsics(start.fx, start.fy, *centre(size), start.skew)
    inl = {(p.i, p.j): matches[(p.i, p.j)][mask] for p, mask in edges if p.i in component}
    obs_all = build_tracks(corr.keypoints, inl, min_length=2)
    # the initial solve: the views joined by general pairs (the other edges, planes seen by the moving camera,
    # carry tracks but no fundamental matrix); the rest of the component is registered onto it
    core = core or sorted(component)
    # the initial solve takes the longest tracks among its views (as it always has)
    length = np.sum(np.all(np.isfinite(obs_all[core]), axis=2), axis=0)
    cols = np.flatnonzero(length >= 2)
    cols = np.sort(cols[np.argsort(-length[cols], kind="stable")][:MAX_TRACKS])
    obs = obs_all[:, cols]
    if obs.shape[1] < 8:
        raise DegenerateError(
            f"too few consistent tracks across views ({obs.shape[1]}) for the global refinement",
            code=Reason.TOO_FEW,
        )
    seen = np.zeros(corr.n_views, bool)
    seen[core] = np.any(np.all(np.isfinite(obs[core]), axis=2), axis=1)
    obs_used = obs[seen]
    lens_option = "auto" if options.distortion == "auto" else "none"
    with bar.stage("global refinement"):
        gl = motion.calibrate_global(
            obs_used,
            image_size=size,
            init=start,
            fix_principal_point=fix_pp,
            zero_skew=zero_skew,
            lens=lens_option,
            square_pixels=square_pixels(options.priors.aspect),
            covariance="cluster",
            rng=rng,
        )
    warnings.extend(gl.warnings)
    reasons.append(f"global refinement over {obs_used.shape[0]} views and {obs_used.shape[1]} tracks")
    reasons.append(f"global layout of the views: {gl.layout}")
    reasons.append(
        f"moving camera: started from the {'Kruppa equations' if start_how == 'kruppa' else 'focal guess'}, "
        "then global refinement" + (" and bundle adjustment" if gl.bundle else "")
    )
    views = [int(v) for v in np.nonzero(seen)[0]]
    rest = [v for v in sorted(component) if v not in views]
    fit = _Fit(
        gl.intrinsics,
        gl.stddev,
        gl.covariance,
        gl.parameter_names,
        gl.rms,
        gl.poses,
        gl.points,
        obs_used,
        gl.inliers,
        gl.rms_per_view,
        gl.lens,
        gl.square_pixels,
    )
    if rest:
        with bar.stage("registration of the other views"):
            fit, views, notes, said = _grow(corr, obs_all, cols, views, rest, fit, options, lens_option, size)
        warnings.extend(notes)
        reasons.extend(said)
    return _answer(fit, views, reasons, warnings, options, start_how, gl.bundle, candidates, kr_residuals)


@dataclass(frozen=True)
class _Fit:
    """What the stage answers from: the initial solve's, or the bundle adjustment's over the grown graph."""

    intrinsics: Intrinsics
    stddev: dict
    covariance: np.ndarray
    parameter_names: tuple
    rms: float
    poses: tuple
    points: np.ndarray
    observations: np.ndarray
    inliers: np.ndarray
    rms_per_view: np.ndarray
    lens: object
    square_pixels: bool


def _answer(
    fit, views, reasons, warnings, options, start_how, bundle, candidates, kr_residuals
) -> MovingStage:
    """The stage's answer from the final fit over the registered ``views``."""
    if options.distortion == "auto":
        reasons.extend(fit.lens.reasons)
    else:
        reasons.append("pinhole camera, as asked (--distortion none)")
    if fit.square_pixels and options.priors.aspect is None:
        reasons.append("square pixels (fx = fy): the evidence does not support a separate fy")
    reasons.append(
        "the stated standard deviations are the larger of the covariance's (at the robust residual scale) and "
        "the per-view cluster-robust (sandwich) covariance's"
    )
    poses = tuple((np.asarray(R), np.asarray(t)) for R, t in fit.poses)
    return MovingStage(
        intrinsics=fit.intrinsics,
        stddev={k: float(v) for k, v in fit.stddev.items()},
        covariance=_cov_by_names(fit.covariance, fit.parameter_names),
        rms=float(fit.rms),
        poses=poses,
        points=fit.points,
        views=tuple(views),
        reasons=tuple(reasons),
        warnings=tuple(warnings),
        start=start_how,
        bundle=bool(bundle),
        kruppa_candidates=candidates,
        kruppa_residuals=kr_residuals,
        # the observations the adjustment kept: an outlier it rejected is no part of a track (COLMAP's
        # points3D.txt, the tracks' reprojection errors)
        observations=np.where(np.asarray(fit.inliers, bool)[..., None], fit.observations, np.nan),
        residuals=reprojection_errors(
            fit.intrinsics, poses, fit.points, fit.observations, fit.inliers, fit.lens
        ),
        rms_per_view=np.asarray(fit.rms_per_view, dtype=np.float64),
        lens=fit.lens,
    )


def view_graph(pairs, n_views: int, *, threshold: float = 1.0) -> list:
    """The edges of the view graph: ``(pair, inlier mask)`` of every pair with an accepted geometry — a general
    epipolar geometry (F, not a pure translation) or a homography (a plane seen by the moving camera, which
    carries tracks but no F) — keeping at least :data:`MIN_EDGE_INLIERS` inliers.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.records import PairGeometry
    >>> x = np.zeros((20, 2))
    >>> p = PairGeometry(0, 1, x, x, Configuration.PLANAR, H=np.eye(3), H_inliers=np.ones(20, bool))
    >>> [(e.i, e.j, int(m.sum())) for e, m in view_graph([p], 3)]
    [(0, 1, 20)]
    """
    edges = []
    for p in pairs:
        if not (0 <= p.i < n_views and 0 <= p.j < n_views):
            continue
        if p.configuration is Configuration.GENERAL and p.F is not None and p.F_inliers is not None:
            if is_pure_translation(p, threshold=threshold):
                continue
            mask = np.asarray(p.F_inliers, bool)
        elif p.configuration in (Configuration.PLANAR, Configuration.PANORAMIC) and p.H_inliers is not None:
            mask = np.asarray(p.H_inliers, bool)
        else:
            continue
        if mask.sum() >= MIN_EDGE_INLIERS:
            edges.append((p, mask))
    return edges


def _largest_component(edges, n_views: int) -> list:
    """The views of the largest connected component of the edges (the most inliers on a tie), sorted."""
    if not edges:
        return []
    ij = np.array([(p.i, p.j) for p, _ in edges])
    graph = coo_matrix((np.ones(len(ij)), (ij[:, 0], ij[:, 1])), shape=(n_views, n_views))
    _, label = connected_components(graph, directed=False)
    support = np.zeros(n_views)
    for p, _ in edges:
        support[label[p.i]] += p.n_inliers
    size = np.bincount(label[ij.ravel()], minlength=n_views)
    best = max(set(label[ij.ravel()].tolist()), key=lambda c: (size[c], support[c]))
    return [int(v) for v in np.flatnonzero(label == best)]


def _names(corr, views) -> str:
    return ", ".join(str(corr.names[v]) for v in views)


def _select_tracks(obs, views, limit: int) -> np.ndarray:
    """Columns of about ``limit`` tracks seen at least twice among ``views``: the longest half of them, and the
    longest of each view for the other half (so that a view at the end of a long walk keeps its share)."""
    seen = np.all(np.isfinite(obs[views]), axis=2)
    length = seen.sum(axis=0)
    ok = np.flatnonzero(length >= 2)
    order = ok[np.argsort(-length[ok], kind="stable")]
    keep = set(order[: limit // 2].tolist())
    quota = max(limit // (2 * max(len(views), 1)), 20)
    for r in range(len(views)):
        keep.update(order[seen[r, order]][:quota].tolist())
    return np.array(sorted(keep), dtype=np.int64)


def _grow(corr, obs_all, cols, views, rest, fit: _Fit, options, lens_option, size):
    """Register the views of ``rest`` onto the initial solve (its tracks the columns ``cols``; PnP with its K and lens, triangulation), then
    bundle-adjust every registered view: ``(fit, views, notes, reasons)``; views that cannot be placed are
    named in a ``Reason.TOO_FEW`` note and left out."""
    V, N = obs_all.shape[:2]
    Rs, ts = np.full((V, 3, 3), np.nan), np.full((V, 3), np.nan)
    for v, (R, t) in zip(views, fit.poses, strict=True):
        Rs[v], ts[v] = R, t
    X = np.full((N, 3), np.nan)
    X[cols] = np.where(fit.inliers.sum(axis=0)[:, None] >= 2, fit.points, np.nan)
    want = sorted([*views, *rest])
    reg = motion.register_views(obs_all[want], fit.intrinsics, Rs[want], ts[want], X, lens=fit.lens)
    notes, said = [], []
    failed = [want[r] for r in sorted(reg.failed)]
    if failed:
        notes.append(
            Note(
                Reason.TOO_FEW,
                f"{_names(corr, failed)} could not be registered onto the others "
                f"({'; '.join(reg.failed[r] for r in sorted(reg.failed))}): left out",
            )
        )
    placed = sorted(want[r] for r in reg.registered)
    if not reg.added:  # nothing new: the initial solve stands
        return fit, views, notes, said
    Rs[want], ts[want] = reg.rotations, reg.translations
    X = reg.points
    said.append(
        f"{len(placed) - len(views)} more view(s) registered by PnP with the refined intrinsics and lens, "
        f"their points triangulated, then bundle adjustment over all {len(placed)} registered views"
    )
    fit, more_notes, more_said = _final_bundle(
        obs_all, placed, Rs, ts, X, fit.intrinsics, fit.parameter_names, options, lens_option, size
    )
    return fit, placed, notes + more_notes, said + more_said


def _final_bundle(obs_all, placed, Rs, ts, X, K, free, options, lens_option, size):
    """Bundle adjustment (the lens ladder, the per-view covariance) over the registered views ``placed`` from poses
    ``Rs, ts`` (indexed by view) and points ``X``, judged as ``calibrate_global`` judges its own:
    ``(fit, notes, reasons)``."""
    # gauge of the bundle adjustment: the first registered view at (I, 0)
    R0, t0 = Rs[placed[0]].copy(), ts[placed[0]].copy()
    Rg = Rs[placed] @ R0.T
    tg = ts[placed] - np.einsum("vij,j->vi", Rg, t0)
    Xg = X @ R0.T + t0
    obs = np.where(np.isfinite(Xg).all(axis=1)[None, :, None], obs_all[placed], np.nan)
    cols = _select_tracks(obs, list(range(len(placed))), MAX_TRACKS)
    obs = obs[:, cols]
    ba = motion.bundle_adjust(
        obs,
        K,
        Rg,
        tg,
        Xg[cols],
        free=free,
        lens=lens_option,
        square_pixels=square_pixels(options.priors.aspect),
        covariance="cluster",
        image_size=size,
    )
    layout, _, weak = motion.judge_layout(ba.stddev, ba.intrinsics, size, ba.rotations, ba.translations)
    fit = _Fit(
        ba.intrinsics,
        ba.stddev,
        ba.covariance,
        ba.parameter_names,
        ba.rms,
        tuple(zip(ba.rotations, ba.translations, strict=True)),
        ba.points,
        obs,
        ba.inliers,
        ba.rms_per_view,
        ba.lens,
        ba.square_pixels,
    )
    return fit, list(weak), [f"layout of the {len(placed)} registered views: {layout}"]


#: Focal lengths (in image widths) the start of a plane-dominated walk is tried from (see :func:`_planar_start`).
PLANAR_START_FOCALS = (0.5, 0.7, 1.0, 1.5)
#: Each start grows to this many views; the one that fits best goes on to every view.
PLANAR_PROBE_VIEWS = 6
#: The start's focal is refined once this many views are placed (fewer do not determine it).
PLANAR_FOCAL_VIEWS = 4
#: The start's bundle adjustments take this many tracks (the longest of each view) and evaluations; where that
#: leaves a view without inliers (closing a loop: the views at its two ends have drifted apart), the second.
PLANAR_START_BUDGETS = ((300, 15), (1000, 50))


def _planar_walk(corr, matches, edges, component, options, size, reasons, warnings, bar) -> MovingStage:
    """The moving path of a walk among planes (few pairs with a general epipolar geometry, homographies
    joining the views): :func:`_planar_start`, every view registered, then the full bundle adjustment."""
    fix_pp, zero_skew = options.priors.fix_principal_point, options.priors.zero_skew
    free = tuple(
        n
        for n in motion.INTRINSIC_NAMES
        if not ((n in ("cx", "cy") and fix_pp) or (n == "skew" and zero_skew))
    )
    inl = {(p.i, p.j): matches[(p.i, p.j)][mask] for p, mask in edges if p.i in component}
    obs_all = build_tracks(corr.keypoints, inl, min_length=2)
    with bar.stage("start from the homographies"):
        found = _planar_start(obs_all, component, edges, size)
    if found is None:
        raise DegenerateError(
            "a moving camera among planes: no focal length places three views from the pairs' homographies "
            "(too few general pairs for the Kruppa equations); give --focal-guess",
            code=Reason.TOO_FEW,
        )
    K, Rs, ts, placed, _ = found
    # the start's adjustment held a few tracks: every track of the registered views, triangulated at its poses,
    # and a longer pinhole adjustment before the lens ladder (which starts from it)
    X = motion.triangulate(obs_all[placed], motion.projection_matrices(K, Rs[placed], ts[placed]))
    obs = np.where(np.isfinite(X).all(axis=1)[None, :, None], obs_all[placed], np.nan)
    cols = _select_tracks(obs, list(range(len(placed))), MAX_TRACKS // 2)
    with bar.stage("pinhole bundle adjustment"):
        ba = motion.bundle_adjust(
            obs[:, cols], K, Rs[placed], ts[placed], X[cols], free=free, max_nfev=100, image_size=size
        )
    K = ba.intrinsics
    Rs[placed], ts[placed] = ba.rotations, ba.translations
    X = motion.triangulate(obs_all[placed], motion.projection_matrices(K, Rs[placed], ts[placed]))
    reasons.append(
        f"{len(placed)} views joined mostly by homographies (planes seen by the moving camera, too few general "
        "pairs for the Kruppa equations): registered one at a time, each followed by a pinhole bundle adjustment, "
        f"from the start among {', '.join(f'{r:g}' for r in PLANAR_START_FOCALS)} image widths that fit "
        f"{PLANAR_PROBE_VIEWS} views best ({K.fx:.1f} px after it)"
    )
    lens_option = "auto" if options.distortion == "auto" else "none"
    rest = [v for v in component if v not in placed]
    notes = []
    if rest:
        notes.append(
            Note(Reason.TOO_FEW, f"{_names(corr, rest)} could not be registered onto the others: left out")
        )
    with bar.stage("bundle adjustment"):
        fit, more, said = _final_bundle(obs_all, placed, Rs, ts, X, K, free, options, lens_option, size)
    warnings.extend([*notes, *more])
    reasons.extend(said)
    return _answer(fit, placed, reasons, warnings, options, "homographies", True, (), None)


@dataclass(frozen=True)
class _Growth:
    """A start being grown view by view: the intrinsics, the poses (by view, NaN where not placed; in the gauge
    of the first placed view), the views placed in order, those that failed, and the RMS of the last
    adjustment."""

    K: Intrinsics
    Rs: np.ndarray
    ts: np.ndarray
    placed: tuple
    failed: tuple
    rms: float


def _planar_start(obs_all, component, edges, size):
    """A start where too few pairs have a general epipolar geometry for the Kruppa equations but homographies
    join the views (planar facades seen by a moving camera, which determine the intrinsics once several planes
    or views are bundle-adjusted). From the best-supported pair and the best-supported general pair (if
    another), at each focal of :data:`PLANAR_START_FOCALS` (square pixels, principal point at the centre): the
    pair's essential matrix, then views added one at a time (:func:`_grow_start`) up to
    :data:`PLANAR_PROBE_VIEWS`; the start that fits best (lowest RMS, fewer views placed counting against it)
    goes on to every view. Returns ``(K, Rs, ts, placed, score)`` or None when no start places three views.

    Why one at a time with re-refinement (measured on the courtyard walk, ``courtyard_sequence(0)``, true
    focal 384 px): registered all at once from one start, the views drifted by up to 38 degrees round the loop
    and the bundle adjustment settled at fx 9.7 % off (RMS 0.34 px; the truth's 0.13 px). Grown one at a time
    with the focal refined from the fourth view on, the starts came to the truth's basin or stayed in a wrong
    one depending on the pair and the focal (after six views: 0.123 px from the best pair at 1.67 times the
    focal, 0.14-0.16 px from the general pair at 0.83, 1.17 and 2.5 times but 0.50 px at 1.67, 0.24 px from the
    best pair at 1.17 times):
    hence several starts, judged on their fit.
    """
    # The first pair: the best-supported one, and the best-supported general one (the essential matrix of a pair
    # dominated by one plane has two solutions, and recoverPose may keep the wrong one).
    inside = [e for e, _ in edges if e.i in component and e.j in component]
    general = [e for e in inside if e.configuration is Configuration.GENERAL]
    top = max(inside, key=lambda e: e.n_inliers)
    firsts = {(top.i, top.j)}
    if general:
        best_general = max(general, key=lambda e: e.n_inliers)
        firsts.add((best_general.i, best_general.j))
    V = obs_all.shape[0]
    probes = []
    for (a, b), ratio in itertools.product(sorted(firsts), PLANAR_START_FOCALS):
        both = np.all(np.isfinite(obs_all[[a, b]]), axis=(0, 2))
        if both.sum() < 8:
            continue
        f = ratio * size[0]
        K = Intrinsics(f, f, *centre(size))
        x1, x2 = obs_all[a, both], obs_all[b, both]
        E, mask = cv2.findEssentialMat(x1, x2, K.K, method=cv2.RANSAC, prob=0.999, threshold=1.0)
        if E is None or E.shape != (3, 3):
            continue
        _, R, t, _ = cv2.recoverPose(E, x1, x2, K.K, mask=mask)
        Rs, ts = np.full((V, 3, 3), np.nan), np.full((V, 3), np.nan)
        Rs[a], ts[a], Rs[b], ts[b] = np.eye(3), np.zeros(3), R, t.ravel()
        grown = _refine_start(obs_all, _Growth(K, Rs, ts, (a, b), (), np.inf), size)
        if grown is None:
            continue
        grown = _grow_start(obs_all, component, grown, min(PLANAR_PROBE_VIEWS, len(component)), size)
        if len(grown.placed) >= 3:
            probes.append(grown)
    if not probes:
        return None

    def score(g):  # a start that places fewer views is worse
        return g.rms * (1.0 + (min(PLANAR_PROBE_VIEWS, len(component)) - len(g.placed)))

    best = _grow_start(obs_all, component, min(probes, key=score), len(component), size)
    return best.K, best.Rs, best.ts, sorted(best.placed), best.rms * (1.0 + len(component) - len(best.placed))


def _grow_start(obs_all, component, g: _Growth, until: int, size) -> _Growth:
    """Add the views of ``component`` to ``g`` one at a time until ``until`` are placed or none can be: the
    view seeing the most triangulated points is placed by PnP at the current intrinsics, then the placed views
    are bundle-adjusted (:func:`_refine_start`); a view that fails (PnP, or its adjustment) is tried again
    after the next one is placed."""
    failed = list(g.failed)
    seen = np.all(np.isfinite(obs_all), axis=2)
    while len(g.placed) < until:
        todo = [v for v in component if v not in g.placed and v not in failed]
        if not todo:
            break
        idx = sorted(g.placed)
        X = motion.triangulate(obs_all[idx], motion.projection_matrices(g.K, g.Rs[idx], g.ts[idx]))
        known = np.all(np.isfinite(X), axis=1)
        v = max(todo, key=lambda u: int(np.sum(seen[u] & known)))
        sel = sorted([*g.placed, v])
        try:
            reg = motion.register_views(obs_all[sel], g.K, g.Rs[sel], g.ts[sel], X)
        except DegenerateError:
            reg = None
        if reg is None or not reg.added:
            failed.append(v)
            continue
        Rs, ts = g.Rs.copy(), g.ts.copy()
        Rs[sel], ts[sel] = reg.rotations, reg.translations
        grown = _refine_start(obs_all, _Growth(g.K, Rs, ts, (*g.placed, v), (), g.rms), size)
        if grown is None:
            failed.append(v)
            continue
        g, failed = grown, []  # the new view's points give the views that failed another try
    return _Growth(g.K, g.Rs, g.ts, g.placed, tuple(failed), g.rms)


def _refine_start(obs_all, g: _Growth, size) -> _Growth | None:
    """The pinhole bundle adjustment of the start's placed views (within :data:`PLANAR_START_BUDGETS`): the
    poses and points, and one focal (square pixels, the principal point held) once :data:`PLANAR_FOCAL_VIEWS`
    views are placed. None when it refuses (a view left without inliers) at every budget."""
    placed = sorted(g.placed)
    X = motion.triangulate(obs_all[placed], motion.projection_matrices(g.K, g.Rs[placed], g.ts[placed]))
    R0, t0 = g.Rs[placed[0]].copy(), g.ts[placed[0]].copy()
    Rg = g.Rs[placed] @ R0.T
    tg = g.ts[placed] - np.einsum("vij,j->vi", Rg, t0)
    Xg = X @ R0.T + t0
    obs = np.where(np.isfinite(Xg).all(axis=1)[None, :, None], obs_all[placed], np.nan)
    free = ("fx", "fy") if len(placed) >= PLANAR_FOCAL_VIEWS else ()
    for n_tracks, nfev in PLANAR_START_BUDGETS:
        cols = _select_tracks(obs, list(range(len(placed))), n_tracks)
        try:
            ba = motion.bundle_adjust(
                obs[:, cols],
                g.K,
                Rg,
                tg,
                Xg[cols],
                free=free,
                square_pixels=bool(free),
                max_nfev=nfev,
                image_size=size,
            )
        except DegenerateError:
            continue
        Rs, ts = np.full_like(g.Rs, np.nan), np.full_like(g.ts, np.nan)
        Rs[placed], ts[placed] = ba.rotations, ba.translations
        return _Growth(ba.intrinsics, Rs, ts, g.placed, g.failed, float(ba.rms))
    return None


def square_pixels(aspect):
    """``square_pixels`` of the bundle adjustment: tested (``"auto"``) unless a known aspect says."""
    if aspect is None:
        return "auto"
    return bool(np.isclose(aspect, 1.0))


def reprojection_errors(K: Intrinsics, poses, points, observations, inliers, lens=None) -> np.ndarray:
    """``|x - pi(K d(R X + t))|`` (pixels, ``d`` the radial ``lens`` on normalised coordinates, none when None)
    of every inlier observation with a triangulated point in front."""
    X = np.asarray(points, dtype=np.float64)
    out = []
    for v, (R, t) in enumerate(poses):
        keep = np.asarray(inliers[v], bool) & np.all(np.isfinite(observations[v]), axis=1)
        keep &= np.all(np.isfinite(X), axis=1)
        c = X[keep] @ np.asarray(R).T + np.asarray(t)
        front = c[:, 2] > 0
        xn = c[front, :2] / c[front, 2:]
        if lens is not None:
            xn = distort(xn, lens)  # a LensModel of either branch
        pix = xn @ K.K[:2, :2].T + K.K[:2, 2]
        out.append(np.linalg.norm(pix - observations[v][keep][front], axis=1))
    return np.concatenate(out) if out else np.zeros(0)


def _cov_by_names(cov, names) -> np.ndarray | None:
    """The covariance of the named parameters placed in the 5x5 of ``PARAMETER_NAMES`` (0 for fixed ones)."""
    if cov is None:
        return None
    out = np.zeros((5, 5))
    idx = [PARAMETER_NAMES.index(n) for n in names]
    out[np.ix_(idx, idx)] = np.asarray(cov, dtype=np.float64)
    return out
