"""The moving-camera path: the Kruppa equations (all roots, then least squares) on the best-supported distinct
displacements give a start, then ``selfcal.motion.calibrate_global`` refines the intrinsics, the motions and the
scene (global refinement, then bundle adjustment) on the multi-view tracks of the pairs' inliers.

Pixels as OpenCV; ``x2^T F x1 = 0``; a camera maps ``X`` to ``x ~ K (R X + t)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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

__all__ = ["MovingStage", "run", "check_plausible_start", "centre", "MAX_KRUPPA_PAIRS", "MAX_TRACKS"]

#: Kruppa takes the fundamental matrices of the best-supported pairs, at most this many.
MAX_KRUPPA_PAIRS = 30
#: Bundle adjustment takes at most this many tracks (the longest ones).
MAX_TRACKS = 1500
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
        ``"kruppa"`` or ``"focal guess"``: where the refinement started.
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
    """Kruppa for a start, then the global refinement and bundle adjustment.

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
    inl = {(p.i, p.j): matches[(p.i, p.j)][p.F_inliers] for p in general}
    obs = build_tracks(corr.keypoints, inl, min_length=2)[:, :MAX_TRACKS]
    if obs.shape[1] < 8:
        raise DegenerateError(
            f"too few consistent tracks across views ({obs.shape[1]}) for the global refinement",
            code=Reason.TOO_FEW,
        )
    seen = np.any(np.all(np.isfinite(obs), axis=2), axis=1)
    if not np.all(seen):
        dropped = [corr.names[v] for v in np.nonzero(~seen)[0]]
        warnings.append(
            Note(Reason.SKIPPED_INPUT, f"no track reaches {', '.join(dropped)}: left out of the refinement")
        )
    obs_used = obs[seen]
    with bar.stage("global refinement"):
        gl = motion.calibrate_global(
            obs_used,
            image_size=size,
            init=start,
            fix_principal_point=fix_pp,
            zero_skew=zero_skew,
            lens="auto" if options.distortion == "auto" else "none",
            square_pixels=square_pixels(options.priors.aspect),
            jackknife=True,
            rng=rng,
        )
    warnings.extend(gl.warnings)
    reasons.append(f"global refinement over {obs_used.shape[0]} views and {obs_used.shape[1]} tracks")
    reasons.append(f"global layout of the views: {gl.layout}")
    reasons.append(
        f"moving camera: started from the {'Kruppa equations' if start_how == 'kruppa' else 'focal guess'}, "
        "then global refinement" + (" and bundle adjustment" if gl.bundle else "")
    )
    if options.distortion == "auto":
        reasons.extend(gl.lens.reasons)
    else:
        reasons.append("pinhole camera, as asked (--distortion none)")
    if gl.square_pixels and options.priors.aspect is None:
        reasons.append("square pixels (fx = fy): the evidence does not support a separate fy")
    reasons.append(
        "the stated standard deviations are the larger of the covariance's (at the robust residual scale) and a "
        "leave-one-view-out jackknife's"
    )
    poses = tuple((np.asarray(R), np.asarray(t)) for R, t in gl.poses)
    return MovingStage(
        intrinsics=gl.intrinsics,
        stddev={k: float(v) for k, v in gl.stddev.items()},
        covariance=_cov_by_names(gl.covariance, gl.parameter_names),
        rms=float(gl.rms),
        poses=poses,
        points=gl.points,
        views=tuple(int(v) for v in np.nonzero(seen)[0]),
        reasons=tuple(reasons),
        warnings=tuple(warnings),
        start=start_how,
        bundle=bool(gl.bundle),
        kruppa_candidates=candidates,
        kruppa_residuals=kr_residuals,
        observations=obs_used,
        residuals=reprojection_errors(gl.intrinsics, poses, gl.points, obs_used, gl.inliers, gl.lens),
        rms_per_view=np.asarray(gl.rms_per_view, dtype=np.float64),
        lens=gl.lens,
    )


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
            xn = distort(xn, lens.params)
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
