"""``selfcal.calibrate``: images (or correspondences) in, a :class:`~selfcal.records.CalibrationResult` out.

Owns the order of the stages only (each in :mod:`selfcal.pipeline.stages`): the features and the pairs' two-view
geometry (:mod:`.stages.features`), the choice of path (:mod:`.choose`), the radial distortion first when asked
(:mod:`.stages.lens`), the path — a moving camera (:mod:`.stages.moving`), a rotating/zooming one
(:mod:`.stages.rotating`) or the distortion alone — and the final checks (:mod:`.stages.verdict`). With
``mode="auto"``, a path refused (by its stage or by the final checks) falls back to the other one where the pairs
support it (:func:`fallback`): the answer then goes through the same final checks, a ``Reason.FALLBACK`` note
gives both reasons, and when both paths refuse, the refusal names both (:func:`both_refused`).
"""

from __future__ import annotations

import dataclasses
import time

from threadpoolctl import threadpool_limits

from .._validate import as_rng
from ..errors import DegenerateError, SelfCalError
from ..reasons import Note, Reason
from ..records import CalibrationResult, Configuration, Diagnostics
from .choose import Decision, choose_mode, rotation_through_lens
from .exif import exif_cross_check, exif_prior
from .inputs import resolve_inputs
from .options import CalibrateOptions
from .progress import Progress
from .stages import features, lens, moving, rotating, verdict

__all__ = ["calibrate", "fallback", "both_refused", "ZOOM_MAY_EXPLAIN", "SPECIFICITY"]

#: The moving path's refusals that a rotating camera which zooms may explain (``mode="auto"`` then tries the
#: rotating path when at least two pairs are homographies); a lack of overlap or random matches dooms both.
ZOOM_MAY_EXPLAIN = frozenset(Reason) - {Reason.NO_OVERLAP, Reason.RANDOM_MATCHES, Reason.LENS_DISTORTION}
#: When both paths refuse, the refusal of the more specific code leads (earlier here; the first path's on a tie):
#: a named degeneracy says more than "the answer is implausible", which says more than "too few matches".
SPECIFICITY = {
    code: rank
    for rank, codes in enumerate(
        (
            (Reason.PURE_TRANSLATION, Reason.CRITICAL_MOTION, Reason.OPTICAL_AXIS_ROTATION),
            (Reason.REPEATED_DISPLACEMENT, Reason.LENS_DISTORTION),
            (Reason.UNDETERMINED_PARAMETER, Reason.PLANAR_SCENE),
            (Reason.NO_ADMISSIBLE_ROOT, Reason.IMPLAUSIBLE, Reason.INCONSISTENT),
            (Reason.DEGENERATE_GEOMETRY, Reason.RANDOM_MATCHES, Reason.NO_OVERLAP, Reason.TOO_FEW),
        )
    )
    for code in codes
}


def calibrate(
    images, options: CalibrateOptions | None = None, *, progress: bool = True, executor=None, **kwargs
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
    executor : concurrent.futures.Executor-like, optional
        Where the feature detection of each image and the matching of each pair run (anything with
        ``submit(fn, *args)``: a ``ProcessPoolExecutor``, a dask ``Client.get_executor()``); the answer is the
        one of a serial run. Not an option: it says where to compute, not what.
    **kwargs
        Options by their flat names (``mode``, ``distortion``, ``seed``, ``features``, ``max_features``,
        ``threshold``, ``focal_guess``, ``fix_principal_point``, ``zero_skew``, ``aspect``, ``every``,
        ``max_frames``, ``max_pixels``, ``image_size``, ``recursive``), replacing those of ``options``.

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
        No overlap / too few matches, a pure translation, a planar scene, a parameter the motion does not
        determine (named), or an answer the final checks reject (not a physical camera, residuals beyond the
        two-view noise); ``exc.code`` says which (:class:`selfcal.reasons.Reason`). After a fallback, both
        paths' reasons.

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
    source = resolve_inputs(images, recursive=opts.input.recursive)
    # the images' EXIF focal length: the focal guess under use_exif, and always a cross-check of the answer
    prior = exif_prior(opts, source)
    opts = prior.options
    # many small dense solves: threaded BLAS only oversubscribes the cores (2.5x slower here, ~200x on the
    # rotating ML refinement on a loaded machine)
    with threadpool_limits(limits=1, user_api="blas"), Progress(progress) as bar:
        fs = features.run(source, opts, rng, bar, executor)
        try:
            corr, pairs, matches = fs.correspondences, fs.pairs, fs.matches
            threshold = opts.two_view.threshold
            single = corr.n_views == 1  # one image: its lens from its straight lines, the distortion path
            if single:
                why = ("a single image: only its lens can be calibrated, from the straight lines in it",)
                decision = Decision("distortion", Configuration.DEGENERATE, why)
            else:
                decision = choose_mode(pairs, mode=opts.mode, names=corr.names, threshold=threshold)
            wide = False  # the rotating path fits a wide lens's pairs (rotation_through_lens)
            if opts.mode == "auto" and opts.distortion == "auto" and decision.mode == "moving":
                explained, examined = rotation_through_lens(pairs, corr.image_size, threshold=threshold)
                if examined and 2 * explained > examined:
                    why = (
                        f"{explained} of {examined} pairs with a general epipolar geometry are homographies once "
                        "the images are undistorted by a radial lens: a camera turning about its centre through a "
                        "wide lens (tried first; the moving path if it refuses)"
                    )
                    decision = dataclasses.replace(
                        decision,
                        mode="rotating",
                        configuration=Configuration.PLANAR,
                        reasons=(*decision.reasons, why),
                    )
                    wide = True
            warnings = [*fs.warnings, *decision.warnings]
            reasons = [*fs.reasons, *decision.reasons]
            # a moving camera's bundle adjustment (and a rotating one's ML refinement) holds the lens; elsewhere
            # the pairs' misfit is only a warning
            hint = lens.evidence(pairs, opts)
            ls = None
            if single:
                ls = lens.single_image(source, corr, opts)
                reasons.extend(ls.reasons)
            elif decision.mode == "distortion" or opts.distortion in ("polynomial", "discrete"):
                if opts.distortion in ("polynomial", "discrete"):
                    reasons.append(f"radial distortion ({opts.distortion}) estimated first, as asked")
                ls = lens.run(corr, matches, pairs, opts, rng)
                corr, pairs, matches = ls.correspondences, ls.pairs, ls.matches
                reasons.extend(ls.reasons)
                if decision.mode != "distortion":
                    decision = choose_mode(pairs, mode=opts.mode, names=corr.names, threshold=threshold)
            size = tuple(int(v) for v in corr.image_size)

            def lens_note(mode: str, answer) -> list:
                return [hint] if hint is not None and mode != "moving" and answer.lens is None else []

            def attempt(mode: str, configuration: Configuration, wide: bool = False):
                """The path's answer and the final checks' verdict on it (both refuse with DegenerateError)."""
                if mode == "distortion":
                    answer = lens.distortion_only(ls, opts)
                elif mode == "rotating":
                    answer = rotating.run(corr, pairs, configuration, opts, rng, bar, wide=wide)
                else:
                    answer = moving.run(corr, matches, pairs, opts, rng, bar)
                seen = [*warnings, *lens_note(mode, answer), *answer.warnings]
                return answer, verdict.run(
                    answer, size, opts, seen, distortion_estimated=ls is not None, pairs=pairs
                )

            try:
                answer, judged = attempt(decision.mode, decision.configuration, wide)
            except DegenerateError as exc:
                other = fallback(decision, exc, pairs, opts.mode, distorted=hint is not None)
                if other is None:
                    raise
                mode, configuration, why, wide = other
                try:
                    answer, judged = attempt(mode, configuration, wide)
                except DegenerateError as exc2:
                    raise both_refused(decision.mode, exc, mode, exc2) from None
                note = f"the {decision.mode} path refused ({exc}); the {mode} path answered: {why}"
                warnings.append(Note(Reason.FALLBACK, note, parameters=exc.parameters))
                reasons.append(f"fell back to the {mode} path: {why}")
                decision = Decision(mode, configuration, decision.reasons, decision.warnings, decision.counts)
        except SelfCalError as exc:
            # a refusal of the remaining views says which files were left out (a truncated file, say)
            raise features.mention_skipped(exc, fs.skipped) from None
    warnings.extend(lens_note(decision.mode, answer))
    warnings.extend(answer.warnings)
    warnings.extend(judged.warnings)
    reasons.extend(judged.reasons)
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
    result = CalibrationResult(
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
        frame_lenses=answer.frame_lenses,
        reasons=(*reasons, *answer.reasons),
        warnings=tuple(warnings),
        input={**source.describe(), "used": used},
        rms=answer.rms,
        diagnostics=diagnostics,
    )
    return exif_cross_check(result, prior)


def fallback(decision: Decision, exc: DegenerateError, pairs, mode: str, *, distorted: bool = False):
    """The other path ``mode="auto"`` tries after ``exc`` refused ``decision``'s, as ``(mode, configuration, why,
    wide)``, or None; ``wide``: the rotating path is to fit a wide lens's pairs (``selfcal.pipeline.stages.
    rotating.run``'s option). ``distorted``: the pairs' misfit of a pinhole suggests a lens
    (``selfcal.pipeline.stages.lens.evidence``).

    PLANAR homographies may be a plane seen by a moving camera: a refused rotating fit tries the moving path when
    at least two pairs have a general epipolar geometry. A moving camera's refusal that a zoom may explain
    (:data:`ZOOM_MAY_EXPLAIN`) tries a rotating camera when at least two pairs are homographies. A camera turning
    about its centre through a wide lens has no pinhole homography (measured: a 120-degree equidistant lens
    misfits one by 4 px RMS), so its pairs look like parallax (GENERAL) and the moving path refuses, for the
    rotation it is: the lens and the focal cannot be told apart (``Reason.LENS_DISTORTION``), or, on distorted
    pairs, a refusal a rotation may explain; then the rotating path fits every pair's matches with the lens
    (``wide``), and the final checks judge it.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> d = Decision("rotating", Configuration.PLANAR, ())
    >>> pairs = [NS(configuration=Configuration.GENERAL, F=1)] * 2 + [NS(configuration=Configuration.PLANAR, F=1)]
    >>> fallback(d, DegenerateError("planar scene", code=Reason.PLANAR_SCENE), pairs, "auto")[:2]
    ('moving', <Configuration.GENERAL: 'general'>)
    >>> fallback(d, DegenerateError("planar scene", code=Reason.PLANAR_SCENE), pairs, "rotating") is None
    True
    >>> moving = Decision("moving", Configuration.GENERAL, ())
    >>> lens = DegenerateError("the lens and the focal cannot be told apart", code=Reason.LENS_DISTORTION)
    >>> fallback(moving, lens, pairs[:2], "auto")[1:]  # doctest: +ELLIPSIS
    (<Configuration.PLANAR: 'planar'>, 'the lens and the focal cannot be told apart ... is tried', True)
    >>> weak = DegenerateError("the data do not determine fx", code=Reason.UNDETERMINED_PARAMETER)
    >>> fallback(moving, weak, pairs[:2], "auto") is None, fallback(moving, weak, pairs[:2], "auto", distorted=True)[3]
    (True, True)
    """
    if mode != "auto":
        return None
    C = Configuration
    if decision.mode == "rotating" and decision.configuration is C.PLANAR:
        general = sum(p.configuration is C.GENERAL and p.F is not None for p in pairs)
        if general >= 2:
            return (
                "moving",
                C.GENERAL,
                f"{general} pairs have a general epipolar geometry (a moving camera)",
                False,
            )
    if decision.mode != "moving":
        return None
    homographies = sum(p.configuration in (C.PANORAMIC, C.PLANAR) for p in pairs)
    if exc.code in ZOOM_MAY_EXPLAIN and homographies >= 2:
        return (
            "rotating",
            C.PLANAR,
            f"{homographies} pairs are explained by a homography (a rotating camera that zooms)",
            False,
        )
    if exc.code is Reason.LENS_DISTORTION or (distorted and exc.code in ZOOM_MAY_EXPLAIN):
        why = (
            "the lens and the focal cannot be told apart on a moving camera"
            if exc.code is Reason.LENS_DISTORTION
            else "the pairs misfit a pinhole"
        )
        return (
            "rotating",
            C.PLANAR,
            f"{why}: a camera turning about its centre through a wide lens (whose pairs no pinhole homography "
            "fits) is tried",
            True,
        )
    return None


def both_refused(first: str, exc: DegenerateError, second: str, exc2: DegenerateError) -> DegenerateError:
    """The refusal when the ``first`` path refused with ``exc`` and the ``second`` with ``exc2``: both reasons,
    led by the more specific code (:data:`SPECIFICITY`), whose code and parameters it keeps.

    Examples
    --------
    >>> a = DegenerateError("planar scene: ...", code=Reason.PLANAR_SCENE)
    >>> b = DegenerateError("too few displacements", code=Reason.TOO_FEW)
    >>> e = both_refused("rotating", a, "moving", b)
    >>> e.code.name, str(e)
    ('PLANAR_SCENE', 'planar scene: ... (the rotating path; the moving path refused too: too few displacements)')
    """
    last = len(SPECIFICITY)
    if SPECIFICITY.get(exc2.code, last) < SPECIFICITY.get(exc.code, last):
        first, exc, second, exc2 = second, exc2, first, exc
    return DegenerateError(
        f"{exc} (the {first} path; the {second} path refused too: {exc2})",
        code=exc.code,
        parameters=exc.parameters,
    )
