"""The rotating/zooming camera path (Seo–Hong, ``selfcal.rotating``): the homographies from view 0 to every view
it reaches, the model the number of homographies and the priors allow, the weighted fit, then the
maximum-likelihood refinement on the matches, and the refusal of a planar scene that a moving camera saw.

Homographies that are not conjugate rotations (``Configuration.PLANAR``) come from a zooming camera or from a
plane (a facade, a floor) seen by a moving camera; only one rotating camera explaining them tells the two apart.
So on PLANAR evidence the fit is accepted only when (:func:`check_rotating_camera`) it is a real camera (its
``selfcal.rotating`` verdict is neither ``IMPLAUSIBLE`` nor ``INCONSISTENT``, and it has a positive focal) and
its homographies ``K_j R_j R_i^T K_i^-1`` transfer the inliers of every pair (i, j) within
:data:`TRANSFER_FACTOR` times that pair's own homography fit's RMS (measured: 1.0-1.2x on rendered zooming
cameras, 5.7x for a rotating camera fitted to a rendered moving one); otherwise ``Reason.PLANAR_SCENE``, and ``selfcal.calibrate`` tries the moving
path.

With ``--distortion auto`` the maximum-likelihood refinement on the matches estimates the radial lens with the
per-frame intrinsics (``selfcal.rotating.calibrate(lens="auto")``: the lens ladder chosen by BIC, ``k1``
following the zoom when the evidence asks); the lens goes into ``CalibrationResult.lens`` (frame 0's) and
``frame_lenses``, and the transfer checks undistort the matches first. ``--distortion none`` holds a pinhole
(``lens`` stays None, as without the maximum-likelihood refinement).

``x_k ~ H_k x_0`` with ``H_k = K_k R_k K_0^-1``; pixels as OpenCV.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from ... import rotating
from ...errors import DegenerateError, SelfCalError
from ...lens import LENS_CHOICES, bic_choice, undistort_pixels
from ...reasons import Note, Reason
from ...records import Configuration, PairGeometry, Verdict
from ...rotating.lens_fit import ZOOM_MIN
from ...twoview.transfer import transfer_errors
from ..correspondences import Correspondences
from ..geometry import MIN_MATCHES, add_homography, wide_homography
from ..options import CalibrateOptions
from ..progress import Progress
from .answer import Answer

__all__ = [
    "RotatingStage",
    "run",
    "choose_model",
    "frame_stddev",
    "check_rotating_camera",
    "pair_transfer_rms",
    "PLANAR_RMS",
    "TRANSFER_FACTOR",
    "TRANSFER_FLOOR",
    "MAX_ML_MATCHES",
]

#: :func:`_test_zoom_principal_point` keeps the principal point on the zoom line unless the per-frame ones' fit
#: is better at this significance (chi-square test of the nested models).
ZOOM_PP_LEVEL = 0.01
#: A weighted rotating fit of PLANAR-looking homographies whose whitened residual RMS exceeds this is a plane.
PLANAR_RMS = 3.0
#: On PLANAR evidence, the rotating camera's homography of a pair may transfer its inliers with an RMS of at most
#: this many times the pair's own homography fit (``PairGeometry.H_rms``, never below :data:`TRANSFER_FLOOR` px).
TRANSFER_FACTOR = 2.0
TRANSFER_FLOOR = 0.1
#: With a lens, the maximum-likelihood refinement takes a pair's matches within this many times the two-view
#: threshold of its (pinhole) homography, not only its inliers: the pinhole's RANSAC drops the distorted
#: periphery that determines the lens.
LENS_MATCH_FACTOR = 3.0
#: Inlier matches per homography given to the maximum-likelihood refinement of a rotating camera (a random,
#: seeded subset: its cost grows with the number of scene points, and a few hundred per frame pin the intrinsics).
MAX_ML_MATCHES = 400


@dataclass(frozen=True)
class RotatingStage(Answer):
    """The rotating path's :class:`~.answer.Answer` (with ``frame_stddev``: per frame, the standard deviations
    ``fx, fy, cx, cy`` the model estimates; ``residuals``: the transfer error ``|x_k - H_k x_0|``, pixels, of the
    inlier matches of the direct pairs (0, k) under the model's homographies).

    Attributes
    ----------
    model : str
        The ``selfcal.rotating`` model fitted.
    """

    model: str = ""


def homographies_from_first(pairs, n_views):
    """``H_k`` with ``x_k ~ H_k x_0`` for every view reachable from view 0, by the fewest-hop chain of pairs with a
    homography; the covariance of ``H_k`` where the pair (0, k) was fitted directly."""
    graph: dict[int, list] = {v: [] for v in range(n_views)}
    for p in pairs:
        if p.H is not None and p.configuration is not Configuration.DEGENERATE:
            graph[p.i].append((p.j, p.H, p))
            graph[p.j].append((p.i, np.linalg.inv(p.H), p))
    H0 = {0: np.eye(3)}
    direct = {}
    queue = deque([0])
    while queue:
        u = queue.popleft()
        for v, H, p in sorted(graph[u], key=lambda e: -e[2].n_inliers):
            if v not in H0:
                H0[v] = H @ H0[u]
                H0[v] /= np.linalg.norm(H0[v])
                if u == 0 and p.i == 0:
                    direct[v] = p.H_covariance
                queue.append(v)
    return H0, direct


def frame_stddev(sd: dict, k: int) -> dict:
    """Frame ``k``'s standard deviations ``fx, fy, cx, cy`` from a rotating model's parameter names (``f[k]``,
    ``fx[k]``, a shared ``cx``, ...); a name the model does not estimate is absent."""
    out = {}
    for name, keys in (
        ("fx", (f"fx[{k}]", "fx", f"f[{k}]", "f")),
        ("fy", (f"fy[{k}]", "fy", f"f[{k}]", "f")),
        ("cx", (f"cx[{k}]", "cx")),
        ("cy", (f"cy[{k}]", "cy")),
    ):
        for key in keys:
            if key in sd:
                out[name] = float(sd[key])
                break
    return out


def choose_model(n_h: int, options: CalibrateOptions) -> tuple[str, str]:
    """The ``selfcal.rotating`` model for ``n_h`` homographies and the priors, and why (words)."""
    fix_pp, aspect = options.priors.fix_principal_point, options.priors.aspect
    if fix_pp and aspect is not None:
        model = "shared-pp-known-aspect"
    elif fix_pp or 2 <= n_h < 4:
        model = "shared-pp" if n_h >= 2 else "shared-pp-known-aspect"
    elif n_h >= 4:
        # square pixels first (the hypothesis run() tests against a per-frame aspect): a free aspect leaves each
        # homography one constraint on the cameras and the focal lengths to the small tilts
        model = "varying-known-aspect"
    else:
        model = "shared-pp-known-aspect"
    why = {
        "varying": f"{n_h} homographies: every frame's focal, aspect and principal point (Seo–Hong sections 3, 6)",
        "varying-known-aspect": f"{n_h} homographies: every frame's focal and principal point, "
        + ("square pixels (to be tested)" if aspect is None else f"aspect {aspect:g}"),
        "shared-pp": f"{n_h} homographies: one principal point shared by the frames, focal and aspect per frame",
        "shared-pp-known-aspect": f"{n_h} homograph{'y' if n_h == 1 else 'ies'}: one principal point shared by "
        "the frames and a known aspect, focal per frame",
    }[model]
    return model, f"rotating model {model!r}: {why}"


def _ml_matches(pairs, views, rng, loose: float = 0.0):
    """``{(a, b): (x_a, x_b)}`` (frame indices in ``views``) of every pair of two modelled views with a
    homography: its inliers, or with ``loose`` > 0 the matches within ``loose`` px (symmetric transfer) of its
    homography, at most :data:`MAX_ML_MATCHES` each; ``None`` when a view is in no such pair."""
    frame = {v: k for k, v in enumerate(views)}
    out = {}
    for p in pairs:
        if p.i not in frame or p.j not in frame or p.H_inliers is None:
            continue
        keep = p.H_inliers if not loose else transfer_errors(p.H, p.x1, p.x2).max(axis=1) < loose
        if keep.sum() < MIN_MATCHES:
            continue
        idx = np.nonzero(keep)[0]
        if len(idx) > MAX_ML_MATCHES:
            idx = np.sort(rng.choice(idx, MAX_ML_MATCHES, replace=False))
        out[(frame[p.i], frame[p.j])] = (p.x1[idx], p.x2[idx])
    seen = {v for key in out for v in key}
    return out if len(seen) == len(views) else None


def _bic_against(rr, alt) -> tuple[bool, float]:
    """Whether the richer fit ``alt`` wins over ``rr`` by :func:`selfcal.lens.bic_choice` on the refined
    residuals (the noise variance from ``alt``'s), and ``alt``'s BIC less ``rr``'s."""
    dof = max(alt.n_residuals - alt.n_parameters, 1)
    i, bic = bic_choice(
        [rr.ssr, alt.ssr], [rr.n_parameters, alt.n_parameters], alt.n_residuals, max(alt.ssr / dof, 1e-300)
    )
    return i == 1, float(bic[1] - bic[0])


def _refit(rr, model: str, Hs, size, ml, lens: str):
    """The maximum-likelihood fit of another ``model`` with ``rr``'s lens rung and variation (``"auto"`` for the
    fisheye branch, which no polynomial rung names; ``"none"`` for a pinhole)."""
    rung = (
        next((k for k, v in LENS_CHOICES.items() if v == rr.lens.model), "auto") if lens != "none" else "none"
    )
    return rotating.calibrate(
        Hs, model=model, image_size=size, matches=ml, refine="ml", lens=rung, lens_variation=rr.lens_variation
    )


def _test_square_pixels(rr, Hs, size, ml, lens):
    """Square pixels (``rr``, model ``"varying-known-aspect"``) against a per-frame aspect (``"varying"``, the
    same lens rung and variation) by :func:`selfcal.lens.bic_choice` on the refined residuals: ``(result, model,
    why)``; the free aspect must earn its parameters."""
    try:
        free = _refit(rr, "varying", Hs, size, ml, lens)
    except SelfCalError as exc:
        return rr, "varying-known-aspect", f"square pixels kept: a per-frame aspect fails ({exc})"
    wins, delta = _bic_against(rr, free)
    words = f"BIC {delta:+.1f} for a per-frame aspect against square pixels"
    if wins:
        return free, "varying", f"a per-frame aspect chosen ({words})"
    return rr, "varying-known-aspect", f"square pixels (fx = fy) chosen ({words})"


def _test_zoom_principal_point(rr, Hs, size, ml, lens):
    """Per-frame principal points (``rr``, model ``"varying-known-aspect"``) against one following the zoom
    linearly in the focal length (``"zoom-pp-known-aspect"``, nested in it: ``N + 4`` parameters against ``3N``;
    the same lens rung and variation) by a likelihood-ratio test on the refined residuals: ``(result, model,
    why)``. The zoom line is kept unless the per-frame points lower the squared residuals, in units of
    ``rr``'s noise variance, by more than chi-square's :data:`ZOOM_PP_LEVEL` quantile for the parameters they
    add (a principal point that wanders from frame to frame, not along the zoom, is rejected: measured on
    sequences whose principal point walks 3 px a frame, p < 1e-3 on every seed tried). A zoom lens's
    decentring follows its zoom mechanically, and the long end's principal point, nearly a rotation over its
    narrow field, is pooled along the line (measured: the worst frame's error 15 against 31 px median at zoom
    3x, ``tests/rotating/test_params.py``). A zoom under :data:`selfcal.rotating.lens_fit.ZOOM_MIN` keeps ``rr``."""
    f = np.array([K.fy for K in rr.intrinsics])
    if f.max() / f.min() - 1.0 <= ZOOM_MIN:
        return rr, "varying-known-aspect", None
    try:
        line = _refit(rr, "zoom-pp-known-aspect", Hs, size, ml, lens)
    except SelfCalError as exc:
        return (
            rr,
            "varying-known-aspect",
            f"per-frame principal points kept: one following the zoom fails ({exc})",
        )
    dof = rr.n_parameters - line.n_parameters
    sigma2 = max(rr.ssr / max(rr.n_residuals - rr.n_parameters, 1), 1e-300)
    stat = (line.ssr - rr.ssr) / sigma2
    p = float(chi2.sf(max(stat, 0.0), max(dof, 1)))
    words = f"likelihood ratio {stat:.1f} on {dof} parameters, p = {p:.2g}"
    if dof > 0 and p > ZOOM_PP_LEVEL:
        return line, "zoom-pp-known-aspect", f"the principal point follows the zoom ({words})"
    return (
        rr,
        "varying-known-aspect",
        f"per-frame principal points chosen over one following the zoom ({words})",
    )


def _missing_lens(rr, Hs, size, ml, model, aspect) -> DegenerateError | None:
    """``--distortion none``: the refusal (``Reason.LENS_DISTORTION``) when the matches ask for a radial lens, a
    shared ``k1`` winning over the pinhole ``rr`` by :func:`selfcal.lens.bic_choice`: the pinhole's focal lengths
    would be biased (measured: 15 % at a stated 2.7 % through k1 -0.2 -> 0 on a zoom); else None."""
    try:
        k1 = rotating.calibrate(
            Hs,
            model=model,
            image_size=size,
            aspect=aspect,
            matches=ml,
            refine="ml",
            lens="k1",
            lens_variation="shared",
        )
    except SelfCalError:
        return None
    wins, delta = _bic_against(rr, k1)
    if not wins:
        return None
    focal = tuple(n for n in rr.parameter_names if n.startswith(("f[", "fx[", "fy[")))
    return DegenerateError(
        f"the matches ask for a radial lens (k1 {k1.lens.params[0]:+.3g}, BIC {-delta:+.1f} over the "
        "pinhole) that --distortion none leaves out: the focal lengths would be biased (try --distortion auto)",
        code=Reason.LENS_DISTORTION,
        parameters=("k1", *focal),
    )


def _pinhole(x, K, lens):
    """Pixels ``x`` of a frame through ``lens`` (a ``selfcal.lens.LensModel`` or None) as its pinhole ``K``'s."""
    return x if lens is None or not lens.params else undistort_pixels(x, K, lens)


def _transfer_errors(pairs, views, Hs_model, frames=None, lenses=None) -> np.ndarray:
    """``|x_k - H_k x_0|`` of the inliers of each direct pair (0, k), pixels (undistorted by the frames' lenses
    first when ``lenses`` are given; ``frames``, ``lenses`` follow ``[0, *views]``)."""
    direct = {p.j: p for p in pairs if p.i == 0 and p.H_inliers is not None}
    out = []
    for k, (v, H) in enumerate(zip(views, Hs_model, strict=True)):
        p = direct.get(v)
        if p is None:
            continue
        a, b = p.x1[p.H_inliers], p.x2[p.H_inliers]
        if lenses is not None:
            a, b = _pinhole(a, frames[0], lenses[0]), _pinhole(b, frames[k + 1], lenses[k + 1])
        q = np.c_[a, np.ones(len(a))] @ np.asarray(H).T
        out.append(np.linalg.norm(q[:, :2] / q[:, 2:] - b, axis=1))
    return np.concatenate(out) if out else np.zeros(0)


def pair_transfer_rms(pairs, views, intrinsics, rotations, lenses=None) -> list[tuple[PairGeometry, float]]:
    """``[(pair, rms), ...]``: for every pair (i, j) of two modelled views with homography inliers, the RMS of the
    forward and backward transfer distances (pixels, as ``PairGeometry.H_rms``) of its inliers under the rotating
    camera's homography ``K_j R_j R_i^T K_i^-1`` (``intrinsics``, ``rotations`` and the optional per-frame
    ``lenses``, by which the inliers are undistorted first, follow ``views``)."""
    frame = {v: k for k, v in enumerate(views)}
    out = []
    for p in pairs:
        if p.i not in frame or p.j not in frame or p.H_inliers is None or p.H_inliers.sum() < MIN_MATCHES:
            continue
        a, b = frame[p.i], frame[p.j]
        H = intrinsics[b].K @ rotations[b] @ rotations[a].T @ intrinsics[a].K_inv
        x1, x2 = p.x1[p.H_inliers], p.x2[p.H_inliers]
        if lenses is not None:
            x1, x2 = _pinhole(x1, intrinsics[a], lenses[a]), _pinhole(x2, intrinsics[b], lenses[b])
        d = transfer_errors(H, x1, x2)
        out.append((p, float(np.sqrt(np.mean(d**2)))))
    return out


def check_rotating_camera(result, transfer, names) -> None:
    """Refuse (``Reason.PLANAR_SCENE``) a rotating fit of PLANAR evidence that no rotating camera explains.

    ``result`` is the ``selfcal.rotating.RotatingResult``; ``transfer`` is :func:`pair_transfer_rms`'s list;
    ``names`` the view names. The verdict ``IMPLAUSIBLE`` or ``INCONSISTENT`` refuses with its words; a pair whose
    transfer RMS exceeds :data:`TRANSFER_FACTOR` times its own homography's (at least :data:`TRANSFER_FLOOR`)
    refuses naming the worst pair and both figures.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from selfcal.records import Verdict
    >>> pair = SimpleNamespace(i=0, j=1, H_rms=0.25)
    >>> check_rotating_camera(SimpleNamespace(verdict=Verdict.GOOD, warnings=()), [(pair, 0.3)], ["a", "b"])
    >>> check_rotating_camera(SimpleNamespace(verdict=Verdict.GOOD, warnings=()), [(pair, 2.3)], ["a", "b"])
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: planar scene: no rotating camera explains the homographies (a-b: its transfer RMS 2.30 px is 9.2 times the pair's own homography fit, 0.25 px; at most 2 allowed): a plane seen by a moving camera
    """
    why = ""
    if result.verdict in (Verdict.IMPLAUSIBLE, Verdict.INCONSISTENT):
        code = Reason.IMPLAUSIBLE if result.verdict is Verdict.IMPLAUSIBLE else Reason.INCONSISTENT
        said = [str(w) for w in result.warnings if w.code is code]
        why = f"the fit is {result.verdict.name}: {said[0] if said else result.verdict.value}"
    elif transfer:
        p, rms = max(transfer, key=lambda e: e[1] / max(e[0].H_rms, TRANSFER_FLOOR))
        own = max(p.H_rms, TRANSFER_FLOOR)
        if not rms <= TRANSFER_FACTOR * own:
            why = (
                f"{names[p.i]}-{names[p.j]}: its transfer RMS {rms:.2f} px is {rms / own:.2g} times the pair's own "
                f"homography fit, {own:.2f} px; at most {TRANSFER_FACTOR:g} allowed"
            )
    if why:
        raise DegenerateError(
            f"planar scene: no rotating camera explains the homographies ({why}): a plane seen by a moving camera",
            code=Reason.PLANAR_SCENE,
        )


def run(
    corr: Correspondences,
    pairs: tuple[PairGeometry, ...],
    configuration: Configuration,
    options: CalibrateOptions,
    rng,
    bar: Progress,
    *,
    wide: bool = False,
) -> RotatingStage:
    """Calibrate a rotating (and zooming) camera from the pairs' homographies.

    ``configuration`` is the dominant one of the decision: a PLANAR fit that no rotating camera explains
    (:func:`check_rotating_camera`) is a planar scene. The maximum-likelihood refinement runs wherever every
    view has matches (a video's keyframes are matched afresh, so their errors are independent pixel noise).
    ``wide``: a camera turning through a wide lens, whose pairs no pinhole homography fits: every pair's
    homography is the least-squares one of its fundamental-matrix inliers, which the refinement takes whole
    (:func:`selfcal.pipeline.geometry.wide_homography`).

    Raises
    ------
    DegenerateError
        No homography chain from view 0, degenerate rotations (from ``selfcal.rotating``) or, on PLANAR evidence,
        a planar scene (``Reason.PLANAR_SCENE``: no real camera, or a transfer residual beyond the pairs' own).
    """
    size, threshold = corr.image_size, options.two_view.threshold
    reasons: list[str] = []
    warnings: list[Note] = []
    if wide:
        pairs = tuple(wide_homography(p) for p in pairs)
    else:
        pairs = tuple(add_homography(p, threshold=threshold, rng=rng) for p in pairs)
    # where the homography pairs alone chain every view, a pair that a fundamental matrix explains better (or
    # none) is a weak or spurious link: on a sweep, frames that no longer overlap match repeated structure (a
    # facade's windows), and such a pair's homography was the fewest-hop link of the chain and its "inliers"
    # went into the ML refinement (measured on a zoom made from a real photo: 16 inliers, 1700 px off)
    kept = tuple(p for p in pairs if p.configuration not in (Configuration.GENERAL, Configuration.DEGENERATE))
    H0, direct = homographies_from_first(pairs, corr.n_views)
    H0_kept, direct_kept = homographies_from_first(kept, corr.n_views)
    if len(H0_kept) == len(H0):
        pairs, H0, direct = kept, H0_kept, direct_kept
    views = sorted(H0)
    if len(views) < 2:
        raise DegenerateError(
            f"no homography links {corr.names[0]} to any other view", code=Reason.NO_OVERLAP
        )
    lost = [corr.names[v] for v in range(corr.n_views) if v not in H0]
    if lost:
        warnings.append(
            Note(Reason.SKIPPED_INPUT, f"no homography chain reaches {', '.join(lost)}: left out")
        )
    Hs = [H0[v] for v in views[1:]]
    model, why = choose_model(len(Hs), options)
    if wide and options.priors.aspect is None and not options.priors.fix_principal_point and len(Hs) >= 2:
        # a fisheye does not zoom: one K for every frame (Hartley's), as the library's fisheye benchmark fits;
        # a focal per frame let the frames drift together (measured: +1.1 % at 2.6 sigma, -3 % on unified lenses)
        model, why = (
            "constant",
            f"{len(Hs)} homographies through a wide lens: one K shared by every frame (Hartley)",
        )
    reasons.append(why)
    aspect = 1.0 if options.priors.aspect is None else options.priors.aspect
    # the homographies' covariances weight the fit (selfcal.rotating's "weighted" refinement); chained ones have
    # none, and then the transfer error of a grid is refined instead
    covs = [direct[v] for v in views[1:] if v in direct]
    weighted = len(covs) == len(Hs) and all(c is not None for c in covs)
    planar = configuration is Configuration.PLANAR
    lens = "auto" if options.distortion == "auto" else "none"
    ml = _ml_matches(pairs, views, rng, LENS_MATCH_FACTOR * threshold if lens == "auto" and not wide else 0.0)
    lenses = missing = None
    with bar.stage("rotating camera"):
        try:
            rr = rotating.calibrate(
                Hs, model=model, image_size=size, aspect=aspect, covariances=covs if weighted else None
            )
        except DegenerateError as exc:
            if not planar or exc.code is not Reason.IMPLAUSIBLE:
                raise
            raise DegenerateError(
                f"planar scene: no rotating camera explains the homographies ({exc}): a plane seen by a moving "
                "camera",
                code=Reason.PLANAR_SCENE,
            ) from None
        whitened = float(rr.rms) if weighted else None
        if ml is not None:
            try:  # the maximum-likelihood estimate (issue 5) from the weighted one: the same H, plus the matches
                rr = rotating.calibrate(
                    Hs, model=model, image_size=size, aspect=aspect, matches=ml, refine="ml", lens=lens
                )
                reasons.append(
                    f"maximum-likelihood refinement on {sum(len(a) for a, _ in ml.values())} matches of "
                    f"{len(ml)} pairs (reprojection error)"
                    + (f", the lens {rr.lens.model}" if lens == "auto" else ", a pinhole (no lens, as asked)")
                )
                reasons.extend(str(n) for n in rr.lens.reasons)
                if model == "varying-known-aspect" and options.priors.aspect is None:
                    rr, model, why_aspect = _test_square_pixels(rr, Hs, size, ml, lens)
                    reasons.append(why_aspect)
                if model == "varying-known-aspect":
                    rr, model, why_pp = _test_zoom_principal_point(rr, Hs, size, ml, lens)
                    if why_pp:
                        reasons.append(why_pp)
                if options.distortion == "none":
                    missing = _missing_lens(rr, Hs, size, ml, model, aspect)
                # --distortion none: no lens model (the pairs' evidence of distortion stays a warning)
                lenses = rr.frame_lenses if lens == "auto" else None
            except SelfCalError as exc:
                warnings.append(
                    Note(
                        Reason.FALLBACK,
                        f"the maximum-likelihood refinement failed ({exc}); kept the weighted fit",
                    )
                )
    if missing is not None:
        raise missing
    distorts = lenses is not None and bool(lenses[0].params)
    # the weighted fit is a pinhole's: a lens the ML refinement found explains its misfit (the transfer check
    # below, through the lens, still judges the rotating camera)
    if planar and whitened is not None and whitened > PLANAR_RMS and not distorts:
        raise DegenerateError(
            f"planar scene: the homographies between views do not come from one rotating camera (whitened "
            f"residual RMS {whitened:.2f}); a moving camera looking at a plane leaves the Kruppa equations undetermined",
            code=Reason.PLANAR_SCENE,
        )
    frames = tuple(rr.intrinsics)
    if planar:
        transfer = pair_transfer_rms(pairs, views, frames, rr.rotations, lenses)
        check_rotating_camera(rr, transfer, corr.names)
        worst = max((rms / max(p.H_rms, TRANSFER_FLOOR) for p, rms in transfer), default=float("nan"))
        reasons.append(
            f"one rotating camera explains the homographies of {len(transfer)} pairs (transfer RMS at most "
            f"{worst:.2g} times each pair's own homography fit)"
        )
    warnings.extend(rr.warnings)
    # the model's own per-frame figures (through dK/dp: a zoom line's principal point is no parameter)
    per_frame = tuple(
        fs if fs else frame_stddev(rr.stddev, k)
        for k, fs in enumerate(rr.frame_stddev or ({},) * len(frames))
    )
    return RotatingStage(
        intrinsics=frames[0],
        stddev=per_frame[0],
        rms=float(rr.rms),
        frames=frames,
        poses=tuple((np.asarray(R), np.zeros(3)) for R in rr.rotations),
        views=tuple(views),
        reasons=tuple(reasons),
        warnings=tuple(warnings),
        model=model,
        frame_stddev=per_frame,
        residuals=_transfer_errors(pairs, views[1:], rr.homographies(), frames, lenses),
        lens=None if lenses is None else rr.lens,
        frame_lenses=lenses,
    )
