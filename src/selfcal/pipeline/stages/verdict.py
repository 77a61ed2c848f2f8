"""The final checks on a path's answer, before ``selfcal.calibrate`` returns it: never a confident wrong answer.

In this order, each refusal a ``DegenerateError`` with its code that names the numbers:

- Every estimated parameter through the one policy, :func:`selfcal.determinacy.require_determined` at
  ``UNDETERMINED``: a parameter the views do not determine is named (``Reason.UNDETERMINED_PARAMETER``).
- A physical camera (:func:`check_plausible`, ``Reason.IMPLAUSIBLE``): every frame's principal point inside the
  image (``0 <= cx <= w - 1``, ``0 <= cy <= h - 1``) and its focal lengths within
  :data:`~selfcal.pipeline.stages.moving.PLAUSIBLE_FOCAL` image diagonals (0.05 to 100: a pinhole's field of view
  between ~170 and ~0.6 degrees; the one range the moving path's Kruppa start is held to as well).
- The model explains the matches as well as the two-view fits say the noise allows (:func:`check_residual`,
  ``Reason.INCONSISTENT``): the RMS of the answer's pixel residuals (``Answer.residuals``: reprojection errors of
  a moving camera, transfer errors of a rotating one) at most :data:`RESIDUAL_FACTOR` times the two-view noise
  level, the median over the usable pairs of the inlier RMS of the model that explains each pair
  (``H_rms`` of a homography, ``F_rms`` of a fundamental matrix; :func:`noise_level`). Measured ratios: 0.5 on a
  rendered moving camera (bundle adjustment fits better than one pair's F), 1.1 on a rendered zooming camera, 1.1
  on ``strecha-entry-P10`` (0.59 px against 0.54 px); a rotating camera fitted to a rendered plane: 9. The
  noise level is at least :data:`NOISE_FLOOR` (exact correspondences have none to compare with).
- One lens (:func:`check_shared_aspect`, ``Reason.INCONSISTENT``): a zooming camera's pixels keep their shape, so
  the per-frame aspect ``fx / fy`` of a model that lets it vary may depart from the frames' weighted mean by at
  most :data:`ASPECT_SIGMA` of its standard deviation (first order, the ``fx``, ``fy`` correlation ignored, which
  overstates it). Measured: at most 0.3 sigma on rendered zooming cameras, 4-5 sigma for a rotating camera
  wrongly fitted to a moving one. A model that shares the principal point (or the aspect) shares it by
  construction: nothing to check there.
- ``WEAK`` parameters become ``Reason.WEAK_PARAMETER`` notes (unless a stage already said so).
- ``distortion="auto"`` with the pairs' evidence of lens distortion (a ``Reason.LENS_DISTORTION`` note) and a
  final residual beyond the pinhole's: refused (``Reason.LENS_DISTORTION``), the focal would be biased. Only a
  path without a lens model gets that note: the moving path's bundle adjustment and the rotating path's
  maximum-likelihood refinement refine the lens with the intrinsics (``CalibrationResult.lens``), so there the
  pairs' misfit is no evidence against the answer.

The stated uncertainty already covers systematic misfit where a path can measure it: the moving path states the
larger of a robust-scale covariance and the per-view cluster-robust (sandwich) covariance; the rotating path's maximum-likelihood
covariance is scaled by its own residual noise estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...determinacy import Determinacy, parameters_at, require_determined
from ...errors import DegenerateError
from ...reasons import Note, Reason
from ...records import Configuration
from ..options import CalibrateOptions
from .answer import Answer
from .lens import DISTORTION_RMS_FRACTION
from .moving import PLAUSIBLE_FOCAL

__all__ = [
    "VerdictStage",
    "run",
    "check_plausible",
    "check_residual",
    "check_shared_aspect",
    "noise_level",
    "RESIDUAL_FACTOR",
    "NOISE_FLOOR",
    "ASPECT_SIGMA",
]

#: The answer's residual RMS may be at most this many times the two-view noise level (:func:`check_residual`).
RESIDUAL_FACTOR = 3.0
#: The noise level is taken as at least this (pixels): exact correspondences give a two-view RMS of 1e-14 px,
#: against which any refinement's rounding (1e-9 px) would look inconsistent.
NOISE_FLOOR = 0.01
#: A per-frame aspect ``fx / fy`` this many standard deviations from the frames' mean is not one lens.
ASPECT_SIGMA = 3.0


@dataclass(frozen=True)
class VerdictStage:
    """``determinacy``: parameter name -> :class:`~selfcal.determinacy.Determinacy` of the final answer;
    ``warnings``: the notes this stage adds (weak parameters); ``reasons``: what the checks measured (words)."""

    determinacy: dict
    warnings: tuple[Note, ...] = ()
    reasons: tuple[str, ...] = ()


def noise_level(pairs) -> float | None:
    """The two-view noise level, pixels: the median over the usable pairs of the inlier RMS of the model that
    explains each (``H_rms`` for PANORAMIC / PLANAR, ``F_rms`` for GENERAL); None without a finite one.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> noise_level([NS(configuration=Configuration.GENERAL, F_rms=r, H_rms=np.inf) for r in (0.2, 0.3, 0.9)])
    0.3
    """
    C = Configuration
    rms = [
        p.H_rms if p.configuration in (C.PANORAMIC, C.PLANAR) else p.F_rms
        for p in pairs
        if p.configuration is not C.DEGENERATE
    ]
    rms = [float(r) for r in rms if np.isfinite(r)]
    return float(np.median(rms)) if rms else None


def check_plausible(answer: Answer, image_size) -> None:
    """Refuse (``Reason.IMPLAUSIBLE``, the parameters named) an answer that is not a physical camera: a principal
    point outside the image, or a focal length outside ``PLAUSIBLE_FOCAL`` image diagonals, in any frame.

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> check_plausible(Answer(Intrinsics(500, 500, 319.5, 239.5)), (640, 480))
    >>> check_plausible(Answer(Intrinsics(500, 500, 319.5, 512.0)), (640, 480))
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: not a physical camera: cy 512.0 px lies outside the 640x480 image (frame 0); ...
    """
    w, h = (int(v) for v in image_size)
    diagonal = float(np.hypot(w, h))
    lo, hi = PLAUSIBLE_FOCAL[0] * diagonal, PLAUSIBLE_FOCAL[1] * diagonal
    frames = answer.frames or (answer.intrinsics,)
    for k, K in enumerate(frames):
        bad = [
            (n, v, "lies outside the")
            for n, v, top in (("cx", K.cx, w - 1), ("cy", K.cy, h - 1))
            if not 0 <= v <= top
        ]
        bad += [
            (n, v, "is not a focal length of a") for n, v in (("fx", K.fx), ("fy", K.fy)) if not lo <= v <= hi
        ]
        if bad:
            which = ", ".join(f"{n} {v:.1f} px {what} {w}x{h} image" for n, v, what in bad)
            raise DegenerateError(
                f"not a physical camera: {which} (frame {k}); a focal length lies within {PLAUSIBLE_FOCAL[0]:g} to "
                f"{PLAUSIBLE_FOCAL[1]:g} image diagonals ({lo:.0f} to {hi:.0f} px) and the principal point inside "
                "the image",
                code=Reason.IMPLAUSIBLE,
                parameters=tuple(n for n, _, _ in bad),
            )


def check_residual(answer: Answer, pairs) -> str:
    """Refuse (``Reason.INCONSISTENT``) an answer whose pixel residuals exceed :data:`RESIDUAL_FACTOR` times the
    two-view :func:`noise_level`; returns what was measured (words), ``""`` with nothing to compare.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> from selfcal import Intrinsics
    >>> pairs = [NS(configuration=Configuration.GENERAL, F_rms=0.25, H_rms=np.inf)] * 3
    >>> check_residual(Answer(Intrinsics(500, 500, 320, 240), residuals=np.full(50, 0.3)), pairs)
    'residual RMS 0.3 px, 1.2 times the two-view noise level (0.25 px; at most 3 allowed)'
    >>> check_residual(Answer(Intrinsics(500, 500, 320, 240), residuals=np.full(50, 2.0)), pairs)
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: the model does not explain the matches: residual RMS 2 px is 8 times the two-view ...
    """
    noise = noise_level(pairs)
    r = answer.residuals
    if noise is None or r is None or len(r) == 0:
        return ""
    noise = max(noise, NOISE_FLOOR)
    rms = float(np.sqrt(np.mean(np.asarray(r, dtype=np.float64) ** 2)))
    ratio = rms / noise
    if not ratio <= RESIDUAL_FACTOR:
        raise DegenerateError(
            f"the model does not explain the matches: residual RMS {rms:.3g} px is {ratio:.2g} times the two-view "
            f"noise level ({noise:.3g} px, the median pair's inlier RMS; at most {RESIDUAL_FACTOR:g} allowed)",
            code=Reason.INCONSISTENT,
        )
    return (
        f"residual RMS {rms:.3g} px, {ratio:.2g} times the two-view noise level ({noise:.3g} px; at most "
        f"{RESIDUAL_FACTOR:g} allowed)"
    )


def check_shared_aspect(answer: Answer) -> None:
    """Refuse (``Reason.INCONSISTENT``, ``fx``, ``fy`` named) per-frame aspects ``fx / fy`` that depart from their
    weighted mean by more than :data:`ASPECT_SIGMA` standard deviations (``Answer.frame_stddev``); frames without
    a standard deviation of ``fx`` and ``fy`` are not judged.

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> frames = (Intrinsics(240, 274, 186, 135), Intrinsics(251, 264, 186, 135), Intrinsics(213, 258, 186, 135))
    >>> sd = ({"fx": 0.9, "fy": 4.0},) * 3
    >>> check_shared_aspect(Answer(frames[0], frames=frames, frame_stddev=sd))
    Traceback (most recent call last):
    ...
    selfcal.errors.DegenerateError: not one lens: the aspect fx/fy of frame 1 (0.951) is 4.8 standard deviations ...
    """
    if not answer.frames or not answer.frame_stddev or len(answer.frames) < 2:
        return
    a, sd, idx = [], [], []
    for k, (K, s) in enumerate(zip(answer.frames, answer.frame_stddev, strict=True)):
        if s.get("fx", 0) > 0 and s.get("fy", 0) > 0:
            idx.append(k)
            a.append(K.fx / K.fy)
            sd.append(K.fx / K.fy * np.hypot(s["fx"] / K.fx, s["fy"] / K.fy))
    if len(a) < 2:
        return
    a, sd = np.array(a), np.array(sd)
    mean = float(np.sum(a / sd**2) / np.sum(1 / sd**2))
    z = np.abs(a - mean) / sd
    k = int(np.argmax(z))
    if z[k] > ASPECT_SIGMA:
        raise DegenerateError(
            f"not one lens: the aspect fx/fy of frame {idx[k]} ({a[k]:.3g}) is {z[k]:.2g} standard deviations from "
            f"the frames' mean ({mean:.3g}; at most {ASPECT_SIGMA:g} allowed): pixels keep their shape as a camera "
            "zooms, so these homographies are not those of one rotating camera",
            code=Reason.INCONSISTENT,
            parameters=("fx", "fy"),
        )


def run(
    answer: Answer,
    image_size,
    options: CalibrateOptions,
    warnings=(),
    *,
    distortion_estimated: bool,
    pairs=(),
) -> VerdictStage:
    """Judge ``answer`` (``warnings``: every note so far; ``pairs``: the two-view geometry it was computed from).

    Raises
    ------
    DegenerateError
        A parameter is undetermined (named), the answer is not a physical camera, its residuals exceed the
        two-view noise, its frames' aspects disagree, or the residuals show the lens distortion a pinhole cannot
        hold (each with its code; see the module).
    """
    hint = "" if options.priors.fix_principal_point else "; --fix-principal-point may help"
    levels = require_determined(
        answer.stddev, answer.intrinsics, image_size, why=f"close to a critical motion{hint}"
    )
    check_plausible(answer, image_size)
    measured = check_residual(answer, pairs)
    check_shared_aspect(answer)
    weak = parameters_at(levels, Determinacy.WEAK)
    said = {n for w in warnings if w.code is Reason.WEAK_PARAMETER for n in w.parameters}
    new = [n for n in weak if n not in said]
    notes = []
    if new:
        which = ", ".join(f"{n} (±{answer.stddev[n]:.3g} px)" for n in new)
        notes.append(
            Note(Reason.WEAK_PARAMETER, f"the views determine {which} poorly", parameters=tuple(new))
        )
    lens = any(w.code is Reason.LENS_DISTORTION for w in warnings)
    if options.distortion == "auto" and not distortion_estimated and lens:
        rms = answer.rms
        if rms is not None and rms > DISTORTION_RMS_FRACTION * options.two_view.threshold:
            raise DegenerateError(
                f"the images do not fit a pinhole camera (residual RMS {rms:.2f} px, and the pairs keep few "
                "matches): lens distortion is likely and would bias the focal length; use --distortion "
                "polynomial (needs a translating or rotating camera, or a plane) or --distortion none to accept "
                "a pinhole",
                code=Reason.LENS_DISTORTION,
            )
    return VerdictStage(levels, tuple(notes), (f"final check: {measured}",) if measured else ())
