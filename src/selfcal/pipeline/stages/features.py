"""The feature stage: from the resolved input to correspondences and every candidate pair's two-view geometry.

Owns the thumbnails kept for the report (the images themselves are dropped after detection), the skipping of
images of another size, the checks of the options against the input (``image_size`` must agree with the size
the input states; options the input does not use get a ``Reason.UNUSED_OPTION`` note: a video is tracked with
KLT, so the feature options apply to images only), the matching + fitting of the candidate pairs
(:func:`pair_geometries`, which the lens stage reuses on rectified points) and the mention of the skipped files
in a later refusal (:func:`mention_skipped`).

Given an ``executor`` (anything with ``submit(fn, *args)`` returning a future with ``result()``: a
``concurrent.futures`` pool, a dask ``Client.get_executor()``), the detection of each image and the descriptor
matching of each pair run on it, their results taken back in order (:func:`in_order`): the same keypoints and
matches as serial. The pairs' robust fits stay here, in order, since they draw from the one seeded ``rng``.
"""

from __future__ import annotations

import copy
from collections import deque
from dataclasses import dataclass
from functools import partial

import cv2
import numpy as np

from ...errors import InputError, SelfCalError
from ...reasons import Note, Reason
from ...records import Configuration, PairGeometry
from ..correspondences import Correspondences, from_tracks, read_correspondences
from ..features import detect, klt_tracks, match
from ..geometry import MIN_MATCHES, candidate_pairs, pair_geometry
from ..inputs import Source, iter_frames
from ..options import CalibrateOptions
from ..progress import Progress

__all__ = [
    "FeatureStage",
    "run",
    "pair_geometries",
    "mention_skipped",
    "unused_options",
    "in_order",
    "THUMBNAIL_SIDE",
    "UNUSED",
]

#: Longest side of the small copies kept for the report (the images themselves are not kept).
THUMBNAIL_SIDE = 480
#: Tasks in flight at once on an executor: enough to keep a cluster's workers busy, few enough that the images
#: waiting for a worker do not fill the memory.
IN_FLIGHT = 16
#: The options (public names) each kind of input does not use, and why.
UNUSED = {
    "video": (
        ("features", "max_features", "recursive"),
        "the frames of a video are tracked with KLT (the feature options apply to images)",
    ),
    "matches": (
        ("features", "max_features", "every", "max_frames", "max_pixels", "recursive"),
        "the correspondences are given (no image is read)",
    ),
}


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
        Skipped files and frames (``Reason.SKIPPED_INPUT``), options the input does not use
        (``Reason.UNUSED_OPTION``).
    skipped : tuple of Note
        One note per skipped file (among ``warnings``), for :func:`mention_skipped`.
    """

    correspondences: Correspondences
    pairs: tuple[PairGeometry, ...]
    matches: dict
    thumbnails: tuple[np.ndarray, ...] = ()
    thumbnail_scale: float = 1.0
    warnings: tuple[Note, ...] = ()
    skipped: tuple[Note, ...] = ()


def mention_skipped(exc: SelfCalError, skipped) -> SelfCalError:
    """``exc`` (same type, code and parameters) with the skipped files appended to its message: a refusal of
    the remaining views then says which files were left out (a truncated file, say). ``exc`` itself when
    nothing was skipped.

    Examples
    --------
    >>> from selfcal import DegenerateError
    >>> from selfcal.reasons import Note, Reason
    >>> e = mention_skipped(DegenerateError("too few views", code=Reason.TOO_FEW),
    ...                     [Note(Reason.SKIPPED_INPUT, "skipped c.jpg: truncated JPEG")])
    >>> str(e), e.code.name
    ('too few views (skipped c.jpg: truncated JPEG)', 'TOO_FEW')
    """
    if not skipped:
        return exc
    out = copy.copy(exc)
    out.args = (f"{exc} ({'; '.join(skipped)})",)
    return out


def unused_options(kind: str, options: CalibrateOptions) -> Note | None:
    """A ``Reason.UNUSED_OPTION`` note naming the options set (to other than their defaults) that an input of
    ``kind`` does not use (:data:`UNUSED`), or None.

    Examples
    --------
    >>> print(unused_options("video", CalibrateOptions.from_flat(features="orb")))
    the frames of a video are tracked with KLT (the feature options apply to images): features not used
    """
    names, why = UNUSED.get(kind, ((), ""))
    given, defaults = options.flat(), CalibrateOptions().flat()
    changed = tuple(n for n in names if given[n] != defaults[n])
    if not changed:
        return None
    return Note(Reason.UNUSED_OPTION, f"{why}: {', '.join(changed)} not used", parameters=changed)


def _check_size(size, options: CalibrateOptions, what: str) -> None:
    """``image_size``, where given, must agree with the size the images themselves have."""
    given = options.input.image_size
    if given is not None and tuple(int(v) for v in given) != tuple(size):
        raise InputError(
            f"{what} are {size[0]}x{size[1]}, image_size=({given[0]}, {given[1]}) says {given[0]}x{given[1]}: "
            "correct it or leave it out (the images state their size)"
        )


def run(source: Source, options: CalibrateOptions, rng, bar: Progress, executor=None) -> FeatureStage:
    """Read the input (images: features, one image at a time, or on ``executor``; video: KLT tracks; a
    correspondence file), then match and fit every candidate pair.

    ``options.input.image_size`` is the size of a correspondence file that states none; where the input
    states its size (images, a video, a file) the two must agree. Options the input does not use (the
    feature detector for a video, say) are named in a ``Reason.UNUSED_OPTION`` note.

    Raises
    ------
    InputError
        Nothing readable, a single usable view (but one image, which goes on alone), or ``image_size`` against the input's own size (both named).
    """
    inp = options.input
    skipped: list[Note] = []  # one note per skipped file or image of another size
    feats, thumbs, scale = None, (), 1.0
    if source.kind == "matches":
        corr = read_correspondences(source.items[0], image_size=inp.image_size)
    elif source.kind == "video":
        frames = iter_frames(source, every=inp.every, max_frames=inp.max_frames, max_pixels=inp.max_pixels)
        obs, names, size = klt_tracks(bar.track(frames, "tracking (KLT)", total=inp.max_frames))
        _check_size(size, options, f"the frames of {source.names[0]}")
        corr = from_tracks(obs, size, names)
    else:
        corr, feats, thumbs, scale = _image_features(source, options, bar, skipped, executor)
    # one image goes on to its lens alone (lines in it, selfcal.pipeline.stages.lens.single_image)
    if corr.n_views < 2 and not (source.kind == "images" and corr.n_views == 1):
        what = corr.names[0] if corr.names else "nothing"
        raise mention_skipped(
            InputError(f"a single usable image ({what}): calibration needs at least two overlapping views"),
            skipped,
        )
    warnings = list(skipped)
    if skipped:
        n_in = len(source.items[:: inp.every])
        warnings.append(
            Note(
                Reason.SKIPPED_INPUT,
                f"{len(skipped)} of {n_in} images were skipped; calibrated from the other {corr.n_views}",
            )
        )
    unused = unused_options(source.kind, options)
    if unused is not None:
        warnings.append(unused)
    pairs, matches = pair_geometries(
        corr, feats, bar, options.two_view.threshold, rng, sequential=source.kind == "video", executor=executor
    )
    return FeatureStage(corr, pairs, matches, thumbs, scale, tuple(warnings), tuple(skipped))


def _thumbnail(img: np.ndarray) -> np.ndarray:
    s = THUMBNAIL_SIDE / max(img.shape)
    if s >= 1:
        return img.copy()
    size = (max(1, round(img.shape[1] * s)), max(1, round(img.shape[0] * s)))
    return cv2.resize(img, size, interpolation=cv2.INTER_AREA)


def in_order(executor, fn, items):
    """``fn(item)`` for each of ``items``, in their order: here, one at a time, when ``executor`` is None, else
    submitted to it with at most :data:`IN_FLIGHT` tasks waiting (the rest are cancelled if the caller stops).

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> with ThreadPoolExecutor(2) as pool:
    ...     list(in_order(pool, abs, range(-3, 1)))
    [3, 2, 1, 0]
    >>> list(in_order(None, abs, [-1]))
    [1]
    """
    if executor is None:
        yield from map(fn, items)
        return
    pending: deque = deque()
    try:
        for item in items:
            pending.append(executor.submit(fn, item))
            if len(pending) >= IN_FLIGHT:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        for future in pending:
            future.cancel()


def _match_pair(features_pair) -> np.ndarray:
    return match(*features_pair)


def _image_features(source: Source, options: CalibrateOptions, bar: Progress, warnings: list, executor=None):
    """Features of every readable image (a thumbnail is kept for the report), detected here or on
    ``executor``. Images of another size than the first are skipped with a note."""
    inp, fo = options.input, options.features
    names, thumbs = [], []
    size = None
    n_in = len(source.items[:: inp.every])
    frames = iter_frames(
        source, every=inp.every, max_frames=inp.max_frames, max_pixels=inp.max_pixels, warnings=warnings
    )
    total = n_in if inp.max_frames is None else min(inp.max_frames, n_in)

    def accepted():
        nonlocal size
        for name, img in frames:
            s = (img.shape[1], img.shape[0])
            if size is None:
                _check_size(s, options, f"the images ({name}: the first read)")
                size = s
            elif s != size:
                warnings.append(
                    Note(
                        Reason.SKIPPED_INPUT,
                        f"skipped {name}: size {s[0]}x{s[1]} differs from the first image's {size[0]}x{size[1]}",
                    )
                )
                continue
            names.append(name)
            thumbs.append(_thumbnail(img))
            yield img

    detector = partial(detect, method=fo.method, max_features=fo.max_features)
    feats = list(bar.track(in_order(executor, detector, accepted()), "features", total=total))
    if not feats:
        more = f"; {len(warnings) - 1} more skipped" if len(warnings) > 1 else ""
        detail = f" ({warnings[0]}{more})" if warnings else ""
        raise InputError(f"no readable image among {len(source.items)} input(s){detail}")
    corr = Correspondences([f.xy for f in feats], {}, tuple(names), size)
    return corr, feats, tuple(thumbs), THUMBNAIL_SIDE / max(size)


def pair_geometries(
    corr: Correspondences, feats, bar: Progress, threshold: float, rng, *, sequential: bool, executor=None
):
    """Match (when ``feats`` are given; on ``executor`` when one is given) and fit every candidate pair.

    Returns
    -------
    pairs : tuple of PairGeometry
    matches : dict (i, j) -> ndarray (M, 2)
        The index matches behind each pair's ``x1, x2``.
    """
    if feats is None:
        todo, matches = sorted(corr.matches), dict(corr.matches)
        found = (matches[key] for key in todo)
    else:
        todo, matches = candidate_pairs(corr.n_views, sequential=sequential), {}
        found = in_order(executor, _match_pair, ((feats[i], feats[j]) for i, j in todo))
    pairs = []
    what = "matching pairs" if feats else "two-view geometry"
    for (i, j), m in bar.track(zip(todo, found, strict=True), what, total=len(todo)):
        matches[(i, j)] = m
        x1, x2 = corr.keypoints[i][m[:, 0]], corr.keypoints[j][m[:, 1]]
        if len(m) < MIN_MATCHES:
            note = f"{len(m)} matches, at least {MIN_MATCHES} needed"
            pairs.append(PairGeometry(i, j, x1, x2, Configuration.DEGENERATE, note=note))
            continue
        pairs.append(pair_geometry(i, j, x1, x2, threshold=threshold, rng=rng))
    return tuple(pairs), matches
