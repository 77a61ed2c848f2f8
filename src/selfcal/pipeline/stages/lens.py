"""The lens stage: the evidence of radial distortion in the pairs (:func:`evidence`), the distortion-first path
(:func:`run`: estimate the radial model from the motion the pairs allow, rectify every keypoint, refit the pairs)
and the distortion-only answer (:func:`distortion_only`).

The radial model is ``selfcal.distortion.RadialModel``; rectified points are those of its virtual pinhole of
focal ``f(0)`` at the distortion centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import distortion as dist
from ...camera import Intrinsics
from ...errors import DegenerateError, SelfCalError
from ...reasons import Note, Reason
from ...records import PairGeometry
from ..correspondences import Correspondences
from ..geometry import MIN_MATCHES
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


def distortion_only(stage: LensStage) -> Answer:
    """``mode="distortion"``: the radial model alone; the intrinsics are its virtual pinhole (f(0), centre)."""
    model = stage.model
    f0 = float(model.f(np.array([0.0]))[0])
    cx, cy = (float(v) for v in model.centre)
    return Answer(
        intrinsics=Intrinsics(f0, f0, cx, cy),
        reasons=(
            f"distortion only: the radial model ({model.source}); the intrinsics are its virtual pinhole",
        ),
        warnings=tuple(model.warnings),
    )
