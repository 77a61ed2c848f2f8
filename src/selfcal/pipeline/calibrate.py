"""``selfcal.calibrate``: images (or correspondences) in, a :class:`~selfcal.records.CalibrationResult` out.

Owns the order of the stages only (each in :mod:`selfcal.pipeline.stages`): the features and the pairs' two-view
geometry (:mod:`.stages.features`), the choice of path (:mod:`.choose`), the radial distortion first when asked
(:mod:`.stages.lens`), the path — a moving camera (:mod:`.stages.moving`), a rotating/zooming one
(:mod:`.stages.rotating`) or the distortion alone — and the final checks (:mod:`.stages.verdict`).
"""

from __future__ import annotations

import time

from threadpoolctl import threadpool_limits

from .._validate import as_rng
from ..errors import DegenerateError
from ..reasons import Reason
from ..records import CalibrationResult, Configuration, Diagnostics
from .choose import Decision, choose_mode
from .inputs import resolve_inputs
from .options import CalibrateOptions
from .progress import Progress
from .stages import features, lens, moving, rotating, verdict

__all__ = ["calibrate", "ZOOM_MAY_EXPLAIN"]

#: The moving path's refusals that a rotating camera which zooms may explain (``mode="auto"`` then tries the
#: rotating path when at least two pairs are homographies); a lack of overlap or random matches dooms both.
ZOOM_MAY_EXPLAIN = frozenset(Reason) - {Reason.NO_OVERLAP, Reason.RANDOM_MATCHES, Reason.LENS_DISTORTION}


def calibrate(
    images, options: CalibrateOptions | None = None, *, progress: bool = True, **kwargs
) -> CalibrationResult:
    """Self-calibrate a camera from images of an unknown scene.

    Parameters
    ----------
    images : str, Path, ndarray or a sequence of them
        Image files, a folder, a glob, image arrays, one video file (frames tracked with KLT), or one
        correspondence file (JSON/CSV of matches, COLMAP database or text model; see
        :mod:`selfcal.pipeline.correspondences`).
    options : CalibrateOptions, optional
        Every option (see :class:`selfcal.pipeline.options.CalibrateOptions` for each and its default).
    progress : bool, default True
        Progress bars (rich, stderr) on every long step.
    **kwargs
        Options by their flat names (``mode``, ``distortion``, ``seed``, ``features``, ``max_features``,
        ``threshold``, ``focal_guess``, ``fix_principal_point``, ``zero_skew``, ``aspect``, ``every``,
        ``max_frames``, ``max_pixels``, ``image_size``), replacing those of ``options``.

    Returns
    -------
    CalibrationResult
        ``method`` is ``"moving"``, ``"rotating"`` or ``"distortion"``; ``reasons`` says why and how.

    Raises
    ------
    InputError
        Nothing readable, a single image, a video that will not open, a malformed correspondence file, a bad
        option (named).
    DegenerateError
        No overlap / too few matches, a pure translation, a planar scene, or a parameter the motion does not
        determine (named); ``exc.code`` says which (:class:`selfcal.reasons.Reason`).

    Examples
    --------
    Two views of a panning, zooming camera (their correspondences):

    >>> import selfcal
    >>> from selfcal.simulate import rotating_sequence
    >>> seq = rotating_sequence(0, n_views=3, n_points=150, zoom=(1.0, 1.3), image_size=(320, 240))
    >>> res = selfcal.calibrate(seq.images, progress=False)
    >>> res.method, abs(res.intrinsics.fx / seq.intrinsics[0].fx - 1) < 0.05
    ('rotating', True)

    A camera that only translates does not determine its focal length:

    >>> from selfcal.simulate import translation_sequence
    >>> selfcal.calibrate(translation_sequence(0, n_views=3, n_points=100).images, progress=False)
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: pure translation: ...
    """
    opts = CalibrateOptions.from_flat(options, **kwargs).check()
    rng = as_rng(opts.seed)
    t0 = time.perf_counter()
    source = resolve_inputs(images)
    # many small dense solves: threaded BLAS only oversubscribes the cores (2.5x slower here, ~200x on the
    # rotating ML refinement on a loaded machine)
    with threadpool_limits(limits=1, user_api="blas"), Progress(progress) as bar:
        fs = features.run(source, opts, rng, bar)
        corr, pairs, matches = fs.correspondences, fs.pairs, fs.matches
        threshold = opts.two_view.threshold
        decision = choose_mode(pairs, mode=opts.mode, names=corr.names, threshold=threshold)
        warnings = [*fs.warnings, *decision.warnings]
        reasons = list(decision.reasons)
        # a moving camera's bundle adjustment holds the lens; elsewhere the pairs' misfit is only a warning
        hint = lens.evidence(pairs, opts) if decision.mode != "moving" else None
        if hint is not None:
            warnings.append(hint)
        ls = None
        if decision.mode == "distortion" or opts.distortion in ("polynomial", "discrete"):
            if opts.distortion in ("polynomial", "discrete"):
                reasons.append(f"radial distortion ({opts.distortion}) estimated first, as asked")
            ls = lens.run(corr, matches, pairs, opts, rng)
            corr, pairs, matches = ls.correspondences, ls.pairs, ls.matches
            reasons.extend(ls.reasons)
            if decision.mode != "distortion":
                decision = choose_mode(pairs, mode=opts.mode, names=corr.names, threshold=threshold)
        # KLT tracks drift along a video, so their (x0, xk) errors are not the independent pixel noise the ML
        # refinement of a rotating camera assumes (measured: it moved a test clip's focal from -5.6% to -8.7%)
        ml = source.kind != "video"
        if decision.mode == "distortion":
            answer = lens.distortion_only(ls)
        elif decision.mode == "rotating":
            answer = rotating.run(corr, pairs, decision.configuration, opts, rng, bar, ml_refine=ml)
        else:
            try:
                answer = moving.run(corr, matches, pairs, opts, rng, bar)
            except DegenerateError as exc:
                homographies = sum(
                    p.configuration in (Configuration.PANORAMIC, Configuration.PLANAR) for p in pairs
                )
                if opts.mode != "auto" or homographies < 2 or exc.code not in ZOOM_MAY_EXPLAIN:
                    raise
                reasons.append(f"the moving-camera path refused ({exc}); tried a rotating camera instead")
                decision = Decision(
                    "rotating", Configuration.PLANAR, decision.reasons, decision.warnings, decision.counts
                )
                answer = rotating.run(corr, pairs, decision.configuration, opts, rng, bar, ml_refine=ml)
    warnings.extend(answer.warnings)
    size = tuple(int(v) for v in corr.image_size)
    judged = verdict.run(answer, size, opts, warnings, distortion_estimated=ls is not None)
    warnings.extend(judged.warnings)
    diagnostics = Diagnostics(
        names=tuple(corr.names),
        views=tuple(int(v) for v in answer.views) if answer.views else tuple(range(corr.n_views)),
        pairs=fs.pairs,
        thumbnails=fs.thumbnails,
        thumbnail_scale=fs.thumbnail_scale,
        kruppa_candidates=answer.kruppa_candidates,
        kruppa_residuals=answer.kruppa_residuals,
        observations=answer.observations,
        residuals=answer.residuals,
        rms_per_view=answer.rms_per_view,
        frame_stddev=answer.frame_stddev,
        seconds=time.perf_counter() - t0,
    )
    used = [corr.names[v] for v in answer.views] if answer.views else list(corr.names)
    return CalibrationResult(
        intrinsics=answer.intrinsics,
        image_size=size,
        method=decision.mode,
        configuration=decision.configuration,
        covariance=answer.covariance,
        stddev=answer.stddev,
        determinacy=judged.determinacy,
        frames=answer.frames,
        poses=answer.poses,
        points=answer.points,
        distortion=None if ls is None else ls.model,
        lens=answer.lens,
        reasons=(*reasons, *answer.reasons),
        warnings=tuple(warnings),
        input={**source.describe(), "used": used},
        rms=answer.rms,
        diagnostics=diagnostics,
    )
