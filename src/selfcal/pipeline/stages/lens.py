"""The lens stage: the evidence of radial distortion in the pairs (:func:`evidence`), the distortion-first path
(:func:`run`: estimate the radial model from the motion the pairs allow, rectify every keypoint, refit the pairs),
one image's lens from the straight lines found in it (:func:`single_image`) and the distortion-only answer
(:func:`distortion_only`: only a determined lens, else a refusal naming why).

The radial model is ``selfcal.distortion.RadialModel``; rectified points are those of its virtual pinhole of
focal ``f(0)`` at the distortion centre. Lines, point tracks of a translating camera and the images of a plane
all fix ``f`` only up to a global scale (Tardif–Sturm–Roy, section 4.3): ``f(0)`` is then the estimator's
normalising scale, not a focal length, so the distortion alone answers a focal length only from
``--focal-guess``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import distortion as dist
from ...camera import Intrinsics
from ...determinacy import require_determined
from ...errors import DegenerateError, SelfCalError
from ...reasons import Note, Reason
from ...records import PairGeometry
from ..correspondences import Correspondences
from ..geometry import MIN_MATCHES
from ..inputs import Source, iter_frames
from ..options import CalibrateOptions
from ..progress import Progress
from ..tracks import build_tracks
from .answer import Answer
from .features import pair_geometries

__all__ = [
    "LensStage",
    "run",
    "evidence",
    "distortion_only",
    "single_image",
    "DISTORTION_INLIER_FRACTION",
    "DISTORTION_RMS_FRACTION",
    "MAX_DISTORTION_TRACKS",
]

#: Evidence of lens distortion for ``distortion="auto"``: the median pair keeps fewer inliers than this fraction
#: and its inlier RMS exceeds this fraction of the threshold (a pinhole's robust fits keep ~95% at ~0.3 px).
DISTORTION_INLIER_FRACTION = 0.8
DISTORTION_RMS_FRACTION = 0.45
#: Tracks (longest first) given to the translation self-calibration of the distortion (its cost grows fast).
MAX_DISTORTION_TRACKS = 60


@dataclass(frozen=True)
class LensStage:
    """The radial model and the rectified data the rest of the pipeline calibrates.

    Attributes
    ----------
    model : selfcal.distortion.RadialModel
    correspondences : Correspondences
        The rectified keypoints (rows behind the camera set to 0 and their matches dropped).
    pairs : tuple of PairGeometry
        Refitted on the rectified points.
    matches : dict (i, j) -> ndarray (M, 2)
    source : str
        What the model was estimated from (words).
    reasons : tuple of str
    """

    model: object
    correspondences: Correspondences
    pairs: tuple[PairGeometry, ...]
    matches: dict
    source: str
    reasons: tuple[str, ...]


def _fitted(pairs):
    return [p for p in pairs if p.F_inliers is not None and p.n_matches >= MIN_MATCHES]


def evidence(pairs, options: CalibrateOptions) -> Note | None:
    """``distortion="auto"``: a ``Reason.LENS_DISTORTION`` note when the median pair keeps few inliers at a
    large RMS (the distortion solvers take minutes and need a translation, a rotation or a plane: the pipeline
    says so rather than guess), else None."""
    fitted = _fitted(pairs)
    if options.distortion != "auto" or not fitted:
        return None
    frac = float(np.median([p.F_inliers.mean() for p in fitted]))
    rms = float(np.median([p.F_rms for p in fitted]))
    if frac < DISTORTION_INLIER_FRACTION and rms > DISTORTION_RMS_FRACTION * options.two_view.threshold:
        return Note(
            Reason.LENS_DISTORTION,
            f"the pairs keep only {100 * frac:.0f}% of their matches at {rms:.2f} px, which suggests lens "
            "distortion: calibrated as a pinhole camera; rerun with --distortion polynomial if the lens is wide",
        )
    return None


def run(corr: Correspondences, matches: dict, pairs, options: CalibrateOptions, rng) -> LensStage:
    """Estimate the radial model from the motion the pairs allow (pure translation: tracks are line images,
    ``selfcal.distortion.from_tracks``; pure rotation or a plane: ``from_plane`` on the best pair), then rectify
    every keypoint and refit the pairs.

    Raises
    ------
    DegenerateError
        ``Reason.UNDETERMINED_PARAMETER`` (the distortion, named ``"distortion"``): no try explains the matches.
    """
    kind = "discrete" if options.distortion == "discrete" else "polynomial"
    size = corr.image_size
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
        new_corr, new_matches, new_pairs = _rectified(candidate, corr, matches, options, rng)
        if _explained(new_pairs):
            return LensStage(
                candidate,
                new_corr,
                new_pairs,
                new_matches,
                what,
                (f"radial distortion ({kind}) from {what}; the rest is calibrated on rectified points",),
            )
        failures.append(f"{what}: the rectified matches still do not fit a pinhole camera")
    raise DegenerateError(
        "radial distortion undetermined: " + "; ".join(failures or ["no usable tracks or pair"]),
        code=Reason.UNDETERMINED_PARAMETER,
        parameters=("distortion",),
    )


def _rectified(model, corr: Correspondences, matches: dict, options: CalibrateOptions, rng):
    """Keypoints through ``model.rectify_points`` (NaN rows and their matches dropped), pairs refitted."""
    kps = [model.rectify_points(k) if len(k) else k for k in corr.keypoints]
    good = [np.all(np.isfinite(k), axis=1) for k in kps]
    new_matches = {}
    for (i, j), m in matches.items():
        keep = good[i][m[:, 0]] & good[j][m[:, 1]]
        new_matches[(i, j)] = m[keep]
    kps = [np.where(g[:, None], k, 0.0) for k, g in zip(kps, good, strict=True)]
    new = Correspondences(kps, new_matches, corr.names, corr.image_size)
    pairs, new_matches = pair_geometries(
        new, None, Progress(False), options.two_view.threshold, rng, sequential=False
    )
    return new, new_matches, pairs


def _explained(pairs) -> bool:
    """The rectified pairs fit a pinhole model: the median pair keeps enough inliers."""
    fitted = _fitted(pairs)
    return (
        bool(fitted) and float(np.median([p.F_inliers.mean() for p in fitted])) >= DISTORTION_INLIER_FRACTION
    )


def single_image(source: Source, corr: Correspondences, options: CalibrateOptions) -> LensStage:
    """One image's lens: the straight lines found in it (``selfcal.distortion.lines_from_images``), then
    plumbline with the distortion-centre search (the even polynomial f, or the discrete one with
    ``distortion="discrete"``, the full polynomial with ``"polynomial"``).

    Raises
    ------
    DegenerateError
        ``Reason.NO_STRAIGHT_LINES``: no straight structures; ``Reason.UNDETERMINED_PARAMETER`` (``cx, cy``):
        the lines do not locate the distortion centre; ``Reason.TOO_FEW``: ``distortion="none"`` (one image
        holds no pinhole calibration).
    """
    if options.distortion == "none":
        raise DegenerateError(
            f"a single usable image ({corr.names[0]}): with --distortion none there is nothing to calibrate (one "
            "image calibrates only its lens, by its straight lines; a pinhole needs two overlapping views)",
            code=Reason.TOO_FEW,
        )
    inp = options.input
    frames = iter_frames(
        source, every=inp.every, max_frames=inp.max_frames, max_pixels=inp.max_pixels, warnings=[]
    )
    img = next(im for name, im in frames if name == corr.names[0])
    kind = {"discrete": "discrete", "polynomial": "polynomial"}.get(options.distortion, "even")
    lines = dist.lines_from_images(img)
    model = dist.plumbline(lines, model=kind, image_size=corr.image_size)
    what = f"{len(lines)} straight lines found in {corr.names[0]}"
    return LensStage(model, corr, (), {}, what, (f"a single image: radial distortion ({kind}) from {what}",))


def distortion_only(stage: LensStage, options: CalibrateOptions) -> Answer:
    """``mode="distortion"`` (and a single image): the radial model alone, answered only when the lens is
    determined: its distortion centre through :mod:`selfcal.determinacy`, its fit's RMS (``Answer.residuals``,
    which the verdict stage holds to the pairs' noise), and a focal length, which the distortion alone never
    fixes (see the module): ``options.priors.focal_guess``, stated as such.

    Raises
    ------
    DegenerateError
        ``Reason.UNDETERMINED_PARAMETER``: the centre without an uncertainty or not determined (``cx, cy``), or no focal
        guess (``fx, fy``).
    """
    model = stage.model
    size = stage.correspondences.image_size
    cx, cy = (float(v) for v in model.centre)
    sd = {n: float(model.stddev[n]) for n in ("cx", "cy") if n in model.stddev}
    if len(sd) < 2:
        raise DegenerateError(
            f"the lens is undetermined: its distortion centre has no stated uncertainty ({model.source})",
            code=Reason.UNDETERMINED_PARAMETER,
            parameters=("cx", "cy"),
        )
    require_determined(sd, {"cx": cx, "cy": cy}, size, why=f"the lens's distortion centre ({stage.source})")
    fit = f"fit RMS {model.rms:.2f} px" if model.rms is not None else "no fit residual"
    focal = options.priors.focal_guess
    if focal is None:
        raise DegenerateError(
            f"the data do not determine fx, fy: the lens is determined (distortion centre ({cx:.1f}, {cy:.1f}) "
            f"±{max(sd.values()):.2g} px, {fit}, from {stage.source}) but {stage.source} fix its distortion function "
            "only up to scale, not the focal length (Tardif-Sturm-Roy 4.3); give --focal-guess, or calibrate "
            "with two or more views of a moving or rotating camera",
            code=Reason.UNDETERMINED_PARAMETER,
            parameters=("fx", "fy"),
        )
    note = Note(
        Reason.UNDETERMINED_PARAMETER,
        f"the focal length {focal:g} px is the focal guess, f(0) of the lens model scaled to it: the "
        f"distortion ({stage.source}) fixes f(r) only up to scale, and no motion was used",
        parameters=("fx", "fy"),
    )
    return Answer(
        intrinsics=Intrinsics(float(focal), float(focal), cx, cy),
        stddev=sd,
        rms=model.rms,
        # the estimators return the fit's RMS, not per-point residuals: the verdict compares its RMS
        residuals=None if model.rms is None else np.array([float(model.rms)]),
        reasons=(
            f"distortion only: the radial model ({model.source}, {fit}); the intrinsics are its virtual "
            f"pinhole at the distortion centre, the focal the given guess",
        ),
        warnings=(*model.warnings, note),
    )
