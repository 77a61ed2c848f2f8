"""The feature stage: from the resolved input to correspondences and every candidate pair's two-view geometry.

Owns the thumbnails kept for the report (the images themselves are dropped after detection), the skipping of
images of another size, and the matching + fitting of the candidate pairs (:func:`pair_geometries`, which the
lens stage reuses on rectified points).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ...errors import InputError
from ...reasons import Note, Reason
from ...records import Configuration, PairGeometry
from ..correspondences import Correspondences, from_tracks, read_correspondences
from ..features import detect, klt_tracks, match
from ..geometry import MIN_MATCHES, candidate_pairs, pair_geometry
from ..inputs import Source, iter_frames
from ..options import CalibrateOptions
from ..progress import Progress

__all__ = ["FeatureStage", "run", "pair_geometries", "THUMBNAIL_SIDE"]

#: Longest side of the small copies kept for the report (the images themselves are not kept).
THUMBNAIL_SIDE = 480


@dataclass(frozen=True)
class FeatureStage:
    """What the feature stage found.

    Attributes
    ----------
    correspondences : Correspondences
        Keypoints per view and the index matches of every pair.
    pairs : tuple of PairGeometry
        Every candidate pair with its fitted two-view geometry (pixels).
    matches : dict (i, j) -> ndarray (M, 2) of int
        The keypoint indices behind each pair's ``x1, x2``.
    thumbnails : tuple of ndarray
        One small copy per used image (``()`` for video and correspondence input).
    thumbnail_scale : float
        Thumbnail pixels per image pixel.
    warnings : tuple of Note
        Skipped files and frames (``Reason.SKIPPED_INPUT``).
    """

    correspondences: Correspondences
    pairs: tuple[PairGeometry, ...]
    matches: dict
    thumbnails: tuple[np.ndarray, ...] = ()
    thumbnail_scale: float = 1.0
    warnings: tuple[Note, ...] = ()


def run(source: Source, options: CalibrateOptions, rng, bar: Progress) -> FeatureStage:
    """Read the input (images: features, one image at a time; video: KLT tracks; a correspondence file), then
    match and fit every candidate pair.

    Raises
    ------
    InputError
        Nothing readable, or a single usable view.
    """
    inp = options.input
    warnings: list[Note] = []
    feats, thumbs, scale = None, (), 1.0
    if source.kind == "matches":
        corr = read_correspondences(source.items[0], image_size=inp.image_size)
    elif source.kind == "video":
        frames = iter_frames(source, every=inp.every, max_frames=inp.max_frames, max_pixels=inp.max_pixels)
        obs, names, size = klt_tracks(bar.track(frames, "tracking (KLT)", total=inp.max_frames))
        corr = from_tracks(obs, size, names)
    else:
        corr, feats, thumbs, scale = _image_features(source, options, bar, warnings)
    if corr.n_views < 2:
        what = corr.names[0] if corr.names else "nothing"
        skipped = "; ".join(warnings)  # one note per skipped file
        raise InputError(
            f"a single usable image ({what}): calibration needs at least two overlapping views"
            + (f" ({skipped})" if skipped else "")
        )
    if warnings:
        n_in = len(source.items[:: inp.every])
        warnings.append(
            Note(
                Reason.SKIPPED_INPUT,
                f"{len(warnings)} of {n_in} images were skipped; calibrated from the other {corr.n_views}",
            )
        )
    pairs, matches = pair_geometries(
        corr, feats, bar, options.two_view.threshold, rng, sequential=source.kind == "video"
    )
    return FeatureStage(corr, pairs, matches, thumbs, scale, tuple(warnings))


def _thumbnail(img: np.ndarray) -> np.ndarray:
    s = THUMBNAIL_SIDE / max(img.shape)
    if s >= 1:
        return img.copy()
    size = (max(1, round(img.shape[1] * s)), max(1, round(img.shape[0] * s)))
    return cv2.resize(img, size, interpolation=cv2.INTER_AREA)


def _image_features(source: Source, options: CalibrateOptions, bar: Progress, warnings: list):
    """Features of every readable image (a thumbnail is kept for the report). Images of another size than the
    first are skipped with a note."""
    inp, fo = options.input, options.features
    feats, names, thumbs = [], [], []
    size = None
    n_in = len(source.items[:: inp.every])
    frames = iter_frames(
        source, every=inp.every, max_frames=inp.max_frames, max_pixels=inp.max_pixels, warnings=warnings
    )
    total = n_in if inp.max_frames is None else min(inp.max_frames, n_in)
    for name, img in bar.track(frames, "features", total=total):
        s = (img.shape[1], img.shape[0])
        if size is None:
            size = s
        elif s != size:
            warnings.append(
                Note(
                    Reason.SKIPPED_INPUT,
                    f"skipped {name}: size {s[0]}x{s[1]} differs from the first image's {size[0]}x{size[1]}",
                )
            )
            continue
        feats.append(detect(img, method=fo.method, max_features=fo.max_features))
        names.append(name)
        thumbs.append(_thumbnail(img))
    if not feats:
        detail = f" ({warnings[-1]})" if warnings else ""
        raise InputError(f"no readable image among {len(source.items)} input(s){detail}")
    corr = Correspondences([f.xy for f in feats], {}, tuple(names), size)
    return corr, feats, tuple(thumbs), THUMBNAIL_SIDE / max(size)


def pair_geometries(corr: Correspondences, feats, bar: Progress, threshold: float, rng, *, sequential: bool):
    """Match (when ``feats`` are given) and fit every candidate pair.

    Returns
    -------
    pairs : tuple of PairGeometry
    matches : dict (i, j) -> ndarray (M, 2)
        The index matches behind each pair's ``x1, x2``.
    """
    if feats is None:
        todo, matches = sorted(corr.matches), dict(corr.matches)
    else:
        todo, matches = candidate_pairs(corr.n_views, sequential=sequential), {}
    pairs = []
    for i, j in bar.track(todo, "matching pairs" if feats else "two-view geometry", total=len(todo)):
        m = matches[(i, j)] if feats is None else match(feats[i], feats[j])
        matches[(i, j)] = m
        x1, x2 = corr.keypoints[i][m[:, 0]], corr.keypoints[j][m[:, 1]]
        if len(m) < MIN_MATCHES:
            note = f"{len(m)} matches, at least {MIN_MATCHES} needed"
            pairs.append(PairGeometry(i, j, x1, x2, Configuration.DEGENERATE, note=note))
            continue
        pairs.append(pair_geometry(i, j, x1, x2, threshold=threshold, rng=rng))
    return tuple(pairs), matches
