"""``selfcal.calibrate``: images (or correspondences) in, a :class:`CalibrationResult` out.

Owns the orchestration only: read frames one at a time and keep their features (:mod:`.inputs`,
:mod:`.features`), match pairs and fit their two-view geometry (:mod:`.geometry`), decide the path
(:mod:`.choose`), estimate radial distortion first when asked, then run the method of the chosen path —
``selfcal.kruppa`` then ``selfcal.motion.calibrate_global`` for a moving camera, ``selfcal.rotating`` for a
rotating/zooming one — and refuse, naming the parameter, when the result's uncertainty says the motion did not
determine it.
"""

from __future__ import annotations

import time
import warnings as pywarnings
from collections import deque
from types import SimpleNamespace

import cv2
import numpy as np
from threadpoolctl import threadpool_limits

from .._validate import as_rng, check_choice
from ..camera import Intrinsics
from ..errors import DegenerateError, InputError, SelfCalError
from .choose import Decision, choose_mode, is_pure_translation
from .correspondences import Correspondences, from_tracks, read_correspondences
from .features import METHODS, detect, klt_tracks, match
from .geometry import MIN_MATCHES, PairGeometry, add_homography, candidate_pairs, pair_geometry
from .inputs import DEFAULT_MAX_PIXELS, iter_frames, resolve_inputs
from .progress import Progress
from .result import PARAMETER_NAMES, CalibrationResult
from .tracks import build_tracks

__all__ = ["calibrate", "DISTORTION_CHOICES", "THUMBNAIL_SIDE"]

DISTORTION_CHOICES = ("auto", "none", "polynomial", "discrete")
#: Longest side of the small copies kept for the report (the images themselves are not kept).
THUMBNAIL_SIDE = 480
#: A parameter whose relative standard deviation exceeds this is refused as undetermined.
MAX_REL_STDDEV = {"fx": 0.05, "fy": 0.05}
#: ... and the principal point when its standard deviation exceeds this fraction of the image's longer side.
MAX_PP_STDDEV = 0.1


def calibrate(
    images,
    *,
    mode: str = "auto",
    distortion: str = "auto",
    focal_guess: float | None = None,
    fix_principal_point: bool = False,
    zero_skew: bool = True,
    aspect: float | None = None,
    features: str = "sift",
    max_features: int = 8000,
    every: int = 1,
    max_frames: int | None = None,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    image_size: tuple[int, int] | None = None,
    threshold: float = 1.0,
    rng=None,
    progress: bool = True,
) -> CalibrationResult:
    """Self-calibrate a camera from images of an unknown scene.

    Parameters
    ----------
    images : str, Path, ndarray or a sequence of them
        Image files, a folder, a glob, image arrays, one video file (frames tracked with KLT), or one
        correspondence file (JSON/CSV of matches, COLMAP database or text model; see
        :mod:`selfcal.pipeline.correspondences`).
    mode : {"auto", "moving", "rotating", "distortion"}, default "auto"
        ``"auto"`` decides from the pairs' configurations (see :func:`selfcal.pipeline.choose.choose_mode`);
        the others force a path.
    distortion : {"auto", "none", "polynomial", "discrete"}, default "auto"
        ``"polynomial"``/``"discrete"``: estimate radial distortion first (``selfcal.distortion``: from point
        tracks when the camera translates, from the best pair when it rotates or sees a plane) and calibrate the
        rest on rectified points; refused, naming why, when the motion does not determine it. ``"auto"``: a
        moving camera's bundle adjustment refines the radial lens with the intrinsics, the model (none, ``k1``,
        ``k1, k2``) and ``fx = fy`` chosen by the evidence (:func:`selfcal.motion.bundle_adjust`), in
        ``result.lens``; a rotating camera is a pinhole, with a warning when the pairs' residuals suggest
        distortion. ``"none"``: a pinhole.
    focal_guess : float, optional
        A prior focal length in pixels (initial value of the methods; used alone when they cannot start).
    fix_principal_point : bool, default False
        Hold the principal point at the image centre.
    zero_skew : bool, default True
        Assume rectangular pixels.
    aspect : float, optional
        Known aspect ratio ``fx / fy`` (the convention of ``selfcal.rotating``); ``None`` estimates it.
    features : {"sift", "orb"}, default "sift"
    max_features : int, default 8000
    every, max_frames : int
        Keep one frame in ``every``; at most ``max_frames`` frames (images or video).
    max_pixels : int
        Images with more pixels are refused (the file is skipped with a warning when the rest suffice).
    image_size : (W, H), optional
        For correspondence files that do not state it.
    threshold : float, default 1.0
        Inlier threshold of the robust two-view fits, pixels.
    rng : numpy.random.Generator, int or None
        Seeds every random choice (``None``: seed 0, reproducible).
    progress : bool, default True
        Progress bars (rich, stderr) on every long step.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        Nothing readable, a single image, a video that will not open, a malformed correspondence file, bad options.
    DegenerateError
        No overlap / too few matches, a pure translation, a planar scene, or a parameter the motion does not
        determine (named).

    Examples
    --------
    >>> import selfcal
    >>> res = selfcal.calibrate("photos/", progress=False)  # doctest: +SKIP
    >>> res.intrinsics.fx, res.method  # doctest: +SKIP
    """
    _check_options(mode, distortion, focal_guess, aspect, features, threshold, every, max_frames)
    rng = as_rng(rng)
    opts = SimpleNamespace(
        focal_guess=focal_guess,
        fix_principal_point=bool(fix_principal_point),
        zero_skew=bool(zero_skew),
        aspect=aspect,
        threshold=float(threshold),
        rng=rng,
        lens="auto" if distortion == "auto" else "none",
    )
    t0 = time.perf_counter()
    warnings: list[str] = []
    source = resolve_inputs(images)
    # KLT tracks drift along a video, so their (x0, xk) errors are not the independent pixel noise the ML
    # refinement of a rotating camera assumes (measured: it moved a test clip's focal from -5.6% to -8.7%)
    opts.ml_refine = source.kind != "video"
    # many small dense solves: threaded BLAS only oversubscribes the cores (2.5x slower here, ~200x on the
    # rotating ML refinement on a loaded machine)
    with threadpool_limits(limits=1, user_api="blas"), Progress(progress) as bar:
        feats, diag = None, {}
        if source.kind == "matches":
            corr = read_correspondences(source.items[0], image_size=image_size)
        elif source.kind == "video":
            frames = iter_frames(source, every=every, max_frames=max_frames, max_pixels=max_pixels)
            obs, names, size = klt_tracks(bar.track(frames, "tracking (KLT)", total=max_frames))
            corr = from_tracks(obs, size, names)
        else:
            corr, feats, diag = _image_features(
                source, bar, features, max_features, every, max_frames, max_pixels, warnings
            )
        if corr.n_views < 2:
            what = corr.names[0] if corr.names else "nothing"
            skipped = "; ".join(w for w in warnings if w.startswith("skipped"))
            raise InputError(
                f"a single usable image ({what}): calibration needs at least two overlapping views"
                + (f" ({skipped})" if skipped else "")
            )
        pairs, matches = _pair_geometries(corr, feats, bar, threshold, rng, sequential=source.kind == "video")
        del feats  # features are not needed past matching
        diag["pairs"] = [p.to_dict() for p in pairs]
        diag["names"] = list(corr.names)
        decision = choose_mode(pairs, mode=mode, names=corr.names, threshold=threshold)
        warnings.extend(decision.warnings)
        reasons = list(decision.reasons)
        model = None
        if decision.mode == "distortion" or _wants_distortion(
            distortion, pairs, threshold, reasons, warnings, decision.mode
        ):
            model, corr, pairs = _distortion_first(corr, matches, pairs, distortion, opts, reasons, diag)
            matches = corr.matches  # the rectified keypoints' matches (rows behind the camera dropped)
            if decision.mode != "distortion":
                decision = choose_mode(pairs, mode=mode, names=corr.names, threshold=threshold)
        size = corr.image_size
        if decision.mode == "distortion":
            res = _distortion_only(model)
        elif decision.mode == "rotating":
            res = _rotating(corr, pairs, decision, size, opts, reasons, warnings, diag, bar)
        else:
            try:
                res = _moving(corr, matches, pairs, size, opts, reasons, warnings, diag, bar)
            except DegenerateError as exc:
                # auto only: a moving-camera refusal with many homography pairs may be a rotating camera that zooms
                if mode != "auto" or sum(p.configuration in ("PANORAMIC", "PLANAR") for p in pairs) < 2:
                    raise
                reasons.append(f"the moving-camera path refused ({exc}); tried a rotating camera instead")
                decision = Decision(
                    "rotating", "PLANAR", decision.reasons, decision.warnings, decision.counts
                )
                res = _rotating(corr, pairs, decision, size, opts, reasons, warnings, diag, bar)
    _refuse_undetermined(res["stddev"], res["intrinsics"], size, fix_principal_point)
    diag["seconds"] = time.perf_counter() - t0
    return CalibrationResult(
        intrinsics=res["intrinsics"],
        image_size=tuple(int(v) for v in size),
        method=res["method"],
        configuration=decision.configuration,
        covariance=res.get("covariance"),
        stddev=res["stddev"],
        frames=res.get("frames"),
        poses=res.get("poses"),
        points=res.get("points"),
        distortion=model,
        reasons=tuple(reasons),
        warnings=tuple(warnings),
        input={**source.describe(), "used": list(corr.names)},
        rms=res.get("rms"),
        diagnostics=diag,
        lens=res.get("lens"),
    )


# --------------------------------------------------------------------------------------------------- options
def _check_options(mode, distortion, focal_guess, aspect, features, threshold, every, max_frames) -> None:
    from .choose import MODES

    check_choice(mode, MODES, "mode")
    check_choice(distortion, DISTORTION_CHOICES, "distortion")
    check_choice(features, METHODS, "features")
    for name, v in (("focal_guess", focal_guess), ("aspect", aspect)):
        if v is not None and not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v!r}")
    if not (isinstance(threshold, (int, float, np.floating)) and threshold > 0):
        raise InputError(f"threshold must be a positive number of pixels, got {threshold!r}")
    if not isinstance(every, (int, np.integer)) or every < 1:
        raise InputError(f"every must be a positive integer, got {every!r}")
    if max_frames is not None and (not isinstance(max_frames, (int, np.integer)) or max_frames < 2):
        raise InputError(f"max_frames must be an integer of at least 2, got {max_frames!r}")


# -------------------------------------------------------------------------------------------- images -> features
def _thumbnail(img: np.ndarray) -> np.ndarray:
    s = THUMBNAIL_SIDE / max(img.shape)
    if s >= 1:
        return img.copy()
    size = (max(1, round(img.shape[1] * s)), max(1, round(img.shape[0] * s)))
    return cv2.resize(img, size, interpolation=cv2.INTER_AREA)


def _image_features(source, bar, method, max_features, every, max_frames, max_pixels, warnings):
    """Features of every readable image (the image itself is dropped after detection; a thumbnail is kept for
    the report). Images of another size than the first are skipped with a warning."""
    feats, names, thumbs = [], [], []
    size = None
    n_in = len(source.items[::every])
    frames = iter_frames(source, every=every, max_frames=max_frames, max_pixels=max_pixels, warnings=warnings)
    for name, img in bar.track(
        frames, "features", total=n_in if max_frames is None else min(max_frames, n_in)
    ):
        s = (img.shape[1], img.shape[0])
        if size is None:
            size = s
        elif s != size:
            warnings.append(
                f"skipped {name}: size {s[0]}x{s[1]} differs from the first image's {size[0]}x{size[1]}"
            )
            continue
        feats.append(detect(img, method=method, max_features=max_features))
        names.append(name)
        thumbs.append(_thumbnail(img))
    if not feats:
        detail = f" ({warnings[-1]})" if warnings else ""
        raise InputError(f"no readable image among {len(source.items)} input(s){detail}")
    n_bad = sum(w.startswith("skipped") for w in warnings)
    if n_bad:
        warnings.append(f"{n_bad} of {n_in} images were skipped; calibrated from the other {len(feats)}")
    corr = Correspondences([f.xy for f in feats], {}, tuple(names), size)
    return corr, feats, {"thumbnails": thumbs, "thumbnail_scale": THUMBNAIL_SIDE / max(size)}


def _pair_geometries(corr: Correspondences, feats, bar, threshold, rng, *, sequential: bool):
    """Match (when features are given) and fit every candidate pair.

    Returns the pairs and the index matches ``{(i, j): (M, 2)}`` behind each pair's ``x1, x2``.
    """
    if feats is None:
        todo, matches = sorted(corr.matches), dict(corr.matches)
    else:
        todo, matches = candidate_pairs(corr.n_views, sequential=sequential), {}
    pairs = []
    for i, j in bar.track(todo, "matching pairs" if feats else "two-view geometry", total=len(todo)):
        m = matches[(i, j)] if feats is None else match(feats[i], feats[j])
        matches[(i, j)] = m
        if len(m) < MIN_MATCHES:
            pairs.append(
                PairGeometry(
                    i,
                    j,
                    corr.keypoints[i][m[:, 0]],
                    corr.keypoints[j][m[:, 1]],
                    "DEGENERATE",
                    note=f"{len(m)} matches, at least {MIN_MATCHES} needed",
                )
            )
            continue
        pairs.append(
            pair_geometry(
                i,
                j,
                corr.keypoints[i][m[:, 0]],
                corr.keypoints[j][m[:, 1]],
                threshold=threshold,
                rng=rng,
            )
        )
    return pairs, matches


# ------------------------------------------------------------------------------------------------- helpers
def _centre(size) -> tuple[float, float]:
    return (size[0] - 1) / 2.0, (size[1] - 1) / 2.0


def _guess(focal_guess, size, aspect) -> Intrinsics | None:
    if focal_guess is None:
        return None
    cx, cy = _centre(size)
    return Intrinsics(float(focal_guess), float(focal_guess) / (aspect or 1.0), cx, cy)


def _refuse_undetermined(stddev: dict, intr: Intrinsics, size, fix_pp: bool) -> None:
    """Never a confident wrong answer: a parameter whose uncertainty is too large is named, not returned."""
    bad = []
    for name, rel in MAX_REL_STDDEV.items():
        s = stddev.get(name)
        f = abs(getattr(intr, name))
        if s is not None and (not np.isfinite(s) or s > rel * f):
            bad.append(f"{name} (±{s:.3g} px on {f:.1f}, over {100 * rel:.0f}%)")
    if not fix_pp:
        lim = MAX_PP_STDDEV * max(size)
        for name in ("cx", "cy"):
            s = stddev.get(name)
            if s is not None and (not np.isfinite(s) or s > lim):
                bad.append(f"{name} (±{s:.3g} px, over {100 * MAX_PP_STDDEV:.0f}% of the image)")
    if bad:
        hint = "" if fix_pp else "; --fix-principal-point may help"
        raise DegenerateError(
            "the motion does not determine " + ", ".join(bad) + f" (close to a critical motion){hint}"
        )


# -------------------------------------------------------------------------------------------- moving camera
#: Kruppa takes the fundamental matrices of the best-supported pairs, at most this many.
MAX_KRUPPA_PAIRS = 30
#: Bundle adjustment takes at most this many tracks (the longest ones).
MAX_TRACKS = 1500


# A focal length outside this range of image diagonals (a field of view wider than ~170 degrees or narrower than
# ~0.6 degrees for a pinhole) is not a camera but a root of a near-critical motion.
PLAUSIBLE_FOCAL = (0.05, 100.0)


def _check_plausible_start(start: Intrinsics, size) -> None:
    diagonal = float(np.hypot(*size))
    lo, hi = PLAUSIBLE_FOCAL[0] * diagonal, PLAUSIBLE_FOCAL[1] * diagonal
    bad = [f"{n} {v:.1f} px" for n, v in (("fx", start.fx), ("fy", start.fy)) if not lo <= v <= hi]
    if bad:
        raise DegenerateError(
            f"the Kruppa equations give an implausible focal length ({', '.join(bad)} for a "
            f"{size[0]}x{size[1]} image): the displacements are close to a critical motion (for example a "
            "ring of views about one axis) and do not determine the focal length; give --focal-guess"
        )


def _moving(corr, matches, pairs, size, opts, reasons, warnings, diag, bar):
    """Kruppa (all roots, then least squares) for a start, then global refinement / bundle adjustment."""
    from .. import kruppa, motion

    fix_pp, zero_skew = opts.fix_principal_point, opts.zero_skew

    general = [
        p
        for p in pairs
        if p.configuration == "GENERAL"
        and p.F is not None
        and not is_pure_translation(p, threshold=opts.threshold)
    ]
    general.sort(key=lambda p: -p.n_inliers)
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
    init = _guess(opts.focal_guess, size, opts.aspect)
    covs = [p.F_covariance for p in use]
    start_how = "kruppa"
    try:
        with bar.stage("Kruppa equations"):
            kr = kruppa.calibrate(
                [p.F for p in use],
                zero_skew=zero_skew,
                image_size=size,
                init=init,
                covariances=covs if all(c is not None for c in covs) else None,
                principal_point=_centre(size) if fix_pp else None,
                rng=opts.rng,
            )
        start = kr.intrinsics
        _check_plausible_start(start, size)
        diag["kruppa_candidates"] = kr.candidates
        diag["kruppa_residual"] = kr.residual
        reasons.append(f"Kruppa equations ({kr.method}) on {len(use)} fundamental matrices gave the start")
    except DegenerateError as exc:
        if init is None:
            raise
        warnings.append(
            f"the Kruppa equations did not determine the intrinsics ({exc}); started from the focal guess"
        )
        start, start_how = init, "focal guess"
    if fix_pp:
        cx, cy = _centre(size)
        start = Intrinsics(start.fx, start.fy, cx, cy, start.skew)
    inl = {(p.i, p.j): matches[(p.i, p.j)][p.F_inliers] for p in general}
    obs = build_tracks(corr.keypoints, inl, min_length=2)[:, :MAX_TRACKS]
    if obs.shape[1] < 8:
        raise DegenerateError(
            f"too few consistent tracks across views ({obs.shape[1]}) for the global refinement"
        )
    seen = np.any(np.all(np.isfinite(obs), axis=2), axis=1)
    if not np.all(seen):
        dropped = [corr.names[v] for v in np.nonzero(~seen)[0]]
        warnings.append(f"no track reaches {', '.join(dropped)}: left out of the refinement")
    obs_used = obs[seen]
    # the weak-parameter warning goes into the result's warnings (and the report), not to Python's channel
    with bar.stage("global refinement"), pywarnings.catch_warnings():
        pywarnings.simplefilter("ignore", UserWarning)
        gl = motion.calibrate_global(
            obs_used,
            image_size=size,
            init=start,
            fix_principal_point=fix_pp,
            zero_skew=zero_skew,
            lens=opts.lens,
            square_pixels=_square_pixels(opts.aspect),
            jackknife=True,
            rng=opts.rng,
        )
    if gl.warning:
        warnings.append(gl.warning)
    reasons.append(f"global refinement over {obs_used.shape[0]} views and {obs_used.shape[1]} tracks")
    reasons.append(f"global configuration of the views: {gl.configuration}")
    lens = gl.lens
    if opts.lens == "auto":
        reasons.extend(lens.reasons)
    elif lens.model == "PINHOLE":
        reasons.append("pinhole camera, as asked (--distortion none)")
    sq = gl.square_pixels
    reasons.append(
        "the stated standard deviations are the larger of the covariance's (at the robust residual scale) and a "
        "leave-one-view-out jackknife's"
    )
    if sq and opts.aspect is None:
        reasons.append("square pixels (fx = fy): the evidence does not support a separate fy")
    diag["lens"] = lens.to_dict()
    diag["observations"] = obs_used
    diag["pose_names"] = [corr.names[v] for v in np.nonzero(seen)[0]]
    diag["rms_per_view"] = np.asarray(gl.rms_per_view)
    return {
        "intrinsics": gl.intrinsics,
        "stddev": {k: float(v) for k, v in gl.stddev.items()},
        "covariance": _cov_by_names(gl.covariance, gl.parameters),
        "poses": tuple((np.asarray(R), np.asarray(t)) for R, t in gl.poses),
        "points": gl.points,
        "rms": float(gl.rms),
        "lens": lens,
        "method": f"moving: {start_how} + global refinement"
        + (" + bundle adjustment" if gl.bundle else "")
        + (f" with a {lens.model} lens" if lens.model != "PINHOLE" else ""),
    }


def _square_pixels(aspect):
    """``square_pixels`` of the bundle adjustment: tested (``"auto"``) unless a known aspect says."""
    if aspect is None:
        return "auto"
    return bool(np.isclose(aspect, 1.0))


def _cov_by_names(cov, names) -> np.ndarray | None:
    """The covariance of the named parameters placed in the 5x5 of ``PARAMETER_NAMES`` (0 for fixed ones)."""
    if cov is None:
        return None
    out = np.zeros((5, 5))
    idx = [PARAMETER_NAMES.index(n) for n in names]
    out[np.ix_(idx, idx)] = np.asarray(cov, dtype=np.float64)
    return out


# ------------------------------------------------------------------------------------- rotating / zooming
def _homographies_from_first(pairs, n_views):
    """``H_k`` with ``x_k ~ H_k x_0`` for every view reachable from view 0, by the fewest-hop chain of pairs with a
    homography; the covariance of ``H_k`` where the pair (0, k) was fitted directly."""
    graph: dict[int, list] = {v: [] for v in range(n_views)}
    for p in pairs:
        if p.H is not None and p.configuration != "DEGENERATE":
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


#: A weighted rotating fit of PLANAR-looking homographies whose whitened residual RMS exceeds this is a plane.
PLANAR_RMS = 3.0


def _first_frame_stddev(sd: dict) -> dict:
    """Frame 0's standard deviations from a rotating model's parameter names (``f[0]``, ``cx``, ``cx[0]``...)."""
    out = {}
    for name, keys in (
        ("fx", ("fx", "fx[0]", "f", "f[0]")),
        ("fy", ("fy", "fy[0]", "f", "f[0]")),
        ("cx", ("cx", "cx[0]")),
        ("cy", ("cy", "cy[0]")),
    ):
        for k in keys:
            if k in sd:
                out[name] = float(sd[k])
                break
    return out


def _rotating_model(n_h, fix_pp, aspect, reasons):
    if fix_pp and aspect is not None:
        model = "fixed-pp-known-aspect"
    elif fix_pp or 2 <= n_h < 4:
        model = "fixed-pp" if n_h >= 2 else "fixed-pp-known-aspect"
    elif n_h >= 4:
        model = "varying"
    else:
        model = "fixed-pp-known-aspect"
    why = {
        "varying": f"{n_h} homographies: every frame's focal, aspect and principal point (Seo–Hong sections 3, 6)",
        "fixed-pp": f"{n_h} homographies: principal point held at the image centre, focal and aspect per frame",
        "fixed-pp-known-aspect": f"{n_h} homograph{'y' if n_h == 1 else 'ies'}: principal point at the image centre "
        "and known aspect, focal per frame",
    }[model]
    reasons.append(f"rotating model {model!r}: {why}")
    return model


#: Inlier matches per homography given to the maximum-likelihood refinement of a rotating camera (a random,
#: seeded subset: its cost grows with the number of scene points, and a few hundred per frame pin the intrinsics).
MAX_ML_MATCHES = 400


def _ml_matches(pairs, views, rng):
    """``[(x0, xk), ...]``: the homography inliers of the direct pair (0, k) of each view k, at most
    :data:`MAX_ML_MATCHES` each; ``None`` when a view has no direct pair or too few inliers."""
    direct = {p.j: p for p in pairs if p.i == 0 and p.H_inliers is not None}
    out = []
    for v in views:
        p = direct.get(v)
        if p is None or p.H_inliers.sum() < MIN_MATCHES:
            return None
        idx = np.nonzero(p.H_inliers)[0]
        if len(idx) > MAX_ML_MATCHES:
            idx = np.sort(rng.choice(idx, MAX_ML_MATCHES, replace=False))
        out.append((p.x1[idx], p.x2[idx]))
    return out


def _rotating(corr, pairs, decision, size, opts, reasons, warnings, diag, bar):
    fix_pp, aspect, threshold, rng = opts.fix_principal_point, opts.aspect, opts.threshold, opts.rng
    from .. import rotating

    pairs = [add_homography(p, threshold=threshold, rng=rng) for p in pairs]
    H0, direct = _homographies_from_first(pairs, corr.n_views)
    views = sorted(H0)
    if len(views) < 2:
        raise DegenerateError(f"no homography links {corr.names[0]} to any other view")
    lost = [corr.names[v] for v in range(corr.n_views) if v not in H0]
    if lost:
        warnings.append(f"no homography chain reaches {', '.join(lost)}: left out")
    Hs = [H0[v] for v in views[1:]]
    model = _rotating_model(len(Hs), fix_pp, aspect, reasons)
    # the homographies' covariances weight the fit (selfcal.rotating's "weighted" refinement); chained ones have
    # none, and then the transfer error of a grid is refined instead
    covs = [direct[v] for v in views[1:] if v in direct]
    kw = {"covariances": covs} if len(covs) == len(Hs) and all(c is not None for c in covs) else {}
    ml = _ml_matches(pairs, views[1:], rng) if kw and opts.ml_refine else None
    with bar.stage("rotating camera"):
        rr = rotating.calibrate(
            Hs, model=model, image_size=size, aspect=1.0 if aspect is None else aspect, **kw
        )
        if ml is not None:
            try:  # the maximum-likelihood estimate (issue 5) from the weighted one: the same H, plus the matches
                rr = rotating.calibrate(
                    Hs,
                    model=model,
                    image_size=size,
                    aspect=1.0 if aspect is None else aspect,
                    matches=ml,
                    refine="ml",
                )
                reasons.append(
                    f"maximum-likelihood refinement on {sum(len(a) for a, _ in ml)} matches (reprojection error)"
                )
            except SelfCalError as exc:
                warnings.append(f"the maximum-likelihood refinement failed ({exc}); kept the weighted fit")
    if decision.configuration == "PLANAR" and kw and rr.rms > PLANAR_RMS:
        raise DegenerateError(
            f"planar scene: the homographies between views do not come from one rotating camera (whitened "
            f"residual RMS {rr.rms:.2f}); a moving camera looking at a plane leaves the Kruppa equations undetermined"
        )
    frames = tuple(rr.intrinsics)
    stddev = _first_frame_stddev(rr.stddev)
    rots = [np.asarray(R) for R in rr.rotations]
    diag["focals"] = [f.fx for f in frames]
    diag["pose_names"] = [corr.names[v] for v in views]
    diag["homographies"] = Hs
    return {
        "intrinsics": frames[0],
        "frames": frames,
        "stddev": {k: float(v) for k, v in stddev.items()},
        "poses": tuple((R, np.zeros(3)) for R in rots),
        "rms": float(rr.rms),
        "method": f"rotating: {model}",
    }


# ------------------------------------------------------------------------------------------------ distortion
#: Evidence of lens distortion for ``distortion="auto"``: the median pair keeps fewer inliers than this fraction
#: and its inlier RMS exceeds this fraction of the threshold (a pinhole's robust fits keep ~95% at ~0.3 px).
DISTORTION_INLIER_FRACTION = 0.8
DISTORTION_RMS_FRACTION = 0.45
#: Tracks (longest first) given to the translation self-calibration of the distortion (its cost grows fast).
MAX_DISTORTION_TRACKS = 60


def _wants_distortion(distortion, pairs, threshold, reasons, warnings, mode="rotating") -> bool:
    if distortion in ("polynomial", "discrete"):
        reasons.append(f"radial distortion ({distortion}) estimated first, as asked")
        return True
    if distortion == "none":
        return False
    if mode == "moving":
        # the bundle adjustment refines the lens with the intrinsics and chooses its model from the evidence
        return False
    fitted = [p for p in pairs if p.F_inliers is not None and p.n_matches >= MIN_MATCHES]
    if not fitted:
        return False
    frac = float(np.median([p.F_inliers.mean() for p in fitted]))
    rms = float(np.median([p.F_rms for p in fitted]))
    if frac < DISTORTION_INLIER_FRACTION and rms > DISTORTION_RMS_FRACTION * threshold:
        # the distortion solvers take minutes and need a translation, a rotation or a plane: say so, do not guess
        warnings.append(
            f"the pairs keep only {100 * frac:.0f}% of their matches at {rms:.2f} px, which suggests lens "
            "distortion: calibrated as a pinhole camera; rerun with --distortion polynomial if the lens is wide"
        )
    return False


def _distortion_first(corr, matches, pairs, distortion, opts, reasons, diag):
    """Estimate the radial model from the motion the pairs allow (pure translation: tracks are line images,
    ``selfcal.distortion.from_tracks``; pure rotation or a plane: ``from_plane`` on the best pair), then
    rectify every keypoint (virtual pinhole of focal f(0) at the distortion centre) and refit the pairs."""
    from .. import distortion as dist

    kind = "discrete" if distortion == "discrete" else "polynomial"
    size = corr.image_size
    model, how = None, ""
    obs = build_tracks(corr.keypoints, matches, min_length=3)[:, :MAX_DISTORTION_TRACKS]
    tries = []
    if obs.shape[1] >= 3:
        tries.append(
            (
                "point tracks of a translating camera",
                lambda: dist.from_tracks(obs, model=kind, image_size=size),
            )
        )
    best = max(pairs, key=lambda p: p.n_matches, default=None)
    if best is not None and best.n_matches >= 30:
        tries.append(
            (
                "two views of a plane or a rotation",
                lambda: dist.from_plane(matches=(best.x1, best.x2), image_size=size, model=kind),
            )
        )
    failures = []
    for what, fit in tries:
        try:
            candidate = fit()
        except SelfCalError as exc:
            failures.append(f"{what}: {exc}")
            continue
        new_corr, new_pairs = _rectified(candidate, corr, matches, opts)
        if _explained(new_pairs):
            model, how, corr, pairs = candidate, what, new_corr, new_pairs
            break
        failures.append(f"{what}: the rectified matches still do not fit a pinhole camera")
    if model is None:
        raise DegenerateError(
            "radial distortion undetermined: " + "; ".join(failures or ["no usable tracks or pair"])
        )
    reasons.append(f"radial distortion ({kind}) from {how}; the rest is calibrated on rectified points")
    diag["distortion_source"] = how
    return model, corr, pairs


def _rectified(model, corr, matches, opts):
    """Keypoints through ``model.rectify_points`` (NaN rows and their matches dropped), pairs refitted."""
    kps = [model.rectify_points(k) if len(k) else k for k in corr.keypoints]
    good = [np.all(np.isfinite(k), axis=1) for k in kps]
    new_matches = {}
    for (i, j), m in matches.items():
        keep = good[i][m[:, 0]] & good[j][m[:, 1]]
        new_matches[(i, j)] = m[keep]
    kps = [np.where(g[:, None], k, 0.0) for k, g in zip(kps, good, strict=True)]
    new = Correspondences(kps, new_matches, corr.names, corr.image_size)
    pairs, _ = _pair_geometries(new, None, Progress(False), opts.threshold, opts.rng, sequential=False)
    return new, pairs


def _explained(pairs) -> bool:
    """The rectified pairs fit a pinhole model: the median pair keeps enough inliers."""
    fitted = [p for p in pairs if p.F_inliers is not None and p.n_matches >= MIN_MATCHES]
    return (
        bool(fitted) and float(np.median([p.F_inliers.mean() for p in fitted])) >= DISTORTION_INLIER_FRACTION
    )


def _distortion_only(model):
    """``mode="distortion"``: the radial model alone; the intrinsics are its virtual pinhole (f(0), centre)."""
    f0 = float(model.f(np.array([0.0]))[0])
    cx, cy = (float(v) for v in model.center)
    return {
        "intrinsics": Intrinsics(f0, f0, cx, cy),
        "stddev": {},
        "method": "distortion: " + str(getattr(model, "configuration", "radial model")),
    }
