"""The feature stage: from the resolved input to correspondences and every candidate pair's two-view geometry.

Owns the thumbnails kept for the report (the images themselves are dropped after detection), the skipping of
images of another size, the checks of the options against the input (``image_size`` must agree with the size
the input states; options the input does not use get a ``Reason.UNUSED_OPTION`` note: a correspondence file
reads no image, so the feature options do not apply), a video's keyframes (:func:`video_keyframes`: KLT tracks
measure the motion, the keyframes' features are matched as images' are), the matching + fitting of the
candidate pairs (:func:`pair_geometries`, which the lens stage reuses on rectified points) and the mention of
the skipped files in a later refusal (:func:`mention_skipped`).

Given an ``executor`` (anything with ``submit(fn, *args)`` returning a future with ``result()``: a
``concurrent.futures`` pool, a dask ``Client.get_executor()``), the work runs on it, the results taken back in
order (:func:`in_order`): the same keypoints and matches as serial. An image's task reads the file itself and
sends back only its keypoints, descriptors and thumbnail (:func:`image_features`); the pairs are matched in
blocks, a task each, which is sent the features of its views only and builds each view's search trees once
(:func:`match_in_blocks`). The pairs' robust fits stay here, in order, since they draw from the one seeded
``rng``.
"""

from __future__ import annotations

import copy
from collections import deque
from contextlib import closing
from dataclasses import dataclass
from functools import partial

import cv2
import numpy as np

from ...errors import InputError, SelfCalError
from ...reasons import Note, Reason
from ...records import Configuration, PairGeometry
from ..correspondences import Correspondences, read_correspondences
from ..features import detect, klt_tracks, match_pairs
from ..geometry import MIN_MATCHES, candidate_pairs, pair_geometry
from ..inputs import Source, iter_frames, read_image
from ..options import CalibrateOptions
from ..progress import Progress
from ..tracks import keyframes

__all__ = [
    "FeatureStage",
    "run",
    "pair_geometries",
    "mention_skipped",
    "unused_options",
    "in_order",
    "image_features",
    "video_keyframes",
    "match_in_blocks",
    "BLOCK_VIEWS",
    "THUMBNAIL_SIDE",
    "UNUSED",
]

#: Longest side of the small copies kept for the report (the images themselves are not kept).
THUMBNAIL_SIDE = 480
#: Tasks in flight at once on an executor: enough to keep a cluster's workers busy, few enough that the images
#: waiting for a worker do not fill the memory.
IN_FLIGHT = 16
#: Views per group of the matching blocks (:func:`match_in_blocks`): a block (one task) holds the pairs between
#: two groups, 16 pairs with the features of 8 views (6 pairs of 4 views within a group). Each view's search
#: trees are built once per block, not twice per pair (12 views of 640x480: 8.0 s of matching CPU instead of
#: 10.5 s), and a block's work (~2 s there) dwarfs sending it (~5 MB); 20 views make 15 blocks, which 2 workers
#: share to within one block (1.94x at best; 3 views a group: 28 blocks, 1.98x, but 2/3 of a tree built per
#: pair instead of 1/2).
BLOCK_VIEWS = 4
#: The options (public names) each kind of input does not use, and why.
UNUSED = {
    "video": (("recursive",), "a video is one file (the folder options apply to folders)"),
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
    reasons : tuple of str
        How the input was read, where it is not plain (a video's keyframes:
        :func:`selfcal.pipeline.tracks.keyframes`).
    """

    correspondences: Correspondences
    pairs: tuple[PairGeometry, ...]
    matches: dict
    thumbnails: tuple[np.ndarray, ...] = ()
    thumbnail_scale: float = 1.0
    warnings: tuple[Note, ...] = ()
    skipped: tuple[Note, ...] = ()
    reasons: tuple[str, ...] = ()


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
    >>> print(unused_options("matches", CalibrateOptions.from_flat(features="orb")))
    the correspondences are given (no image is read): features not used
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
    """Read the input (images: features, one image at a time, or on ``executor``; a video: its keyframes'
    features, :func:`video_keyframes`; a correspondence file), then match and fit every candidate pair.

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
    reasons: list[str] = []
    feats, thumbs, scale = None, (), 1.0
    if source.kind == "matches":
        corr = read_correspondences(source.items[0], image_size=inp.image_size)
    elif source.kind == "video":
        corr, feats, thumbs, scale = video_keyframes(source, options, bar, reasons, executor)
    else:
        corr, feats, thumbs, scale = image_features(source, options, bar, skipped, executor)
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
        corr,
        feats,
        bar,
        options.two_view.threshold,
        rng,
        sequential=source.kind == "video",
        executor=executor,
    )
    return FeatureStage(corr, pairs, matches, thumbs, scale, tuple(warnings), tuple(skipped), tuple(reasons))


def video_keyframes(source: Source, options: CalibrateOptions, bar: Progress, reasons: list, executor=None):
    """A video's keyframes and their features: every frame read is tracked with KLT (frame to frame, cheap) to
    measure the image motion, the keyframes are chosen along it (:func:`selfcal.pipeline.tracks.keyframes`, a
    sentence appended to ``reasons``), then the video is read again and the keyframes' features detected (here
    or on ``executor``) to be matched as images are, between neighbouring keyframes.

    Why not the KLT tracks themselves: they drift (benchmarks/video.py's walk, against the rendered truth: a
    median error of 0.5 px after 12 frames, 0.9 px after 30, biased along the motion), and calibrated from them
    the 48-frame clip's fy was 0.67 % off at 3.6 stated standard deviations; the keyframes' descriptors matched
    afresh gave 0.03 % within 0.7.

    Returns
    -------
    corr, feats, thumbnails, thumbnail_scale
        As :func:`image_features`.

    Raises
    ------
    InputError
        A frame of another size, ``image_size`` against the frames' size, or a video that gives fewer frames
        on its second reading.
    """
    inp, fo = options.input, options.features

    def frames():
        return iter_frames(source, every=inp.every, max_frames=inp.max_frames, max_pixels=inp.max_pixels)

    obs, names, size = klt_tracks(bar.track(frames(), "tracking (KLT)", total=inp.max_frames))
    _check_size(size, options, f"the frames of {source.names[0]}")
    keys = keyframes(obs)
    reasons.append(
        f"a video: {len(keys)} keyframes of the {len(names)} frames read, spaced along the image motion that KLT "
        "tracks measure (a frame that adds little motion to the last keyframe is skipped), their features "
        "matched between neighbouring keyframes"
    )
    wanted = set(keys.tolist())
    thumbs: list[np.ndarray] = []

    def chosen():
        for k, (_, img) in enumerate(frames()):
            if k in wanted:
                thumbs.append(_thumbnail(img))
                yield img
            if k >= keys[-1]:
                return

    detector = partial(detect, method=fo.method, max_features=fo.max_features)
    feats = list(bar.track(in_order(executor, detector, chosen()), "features", total=len(keys)))
    if len(feats) != len(keys):
        raise InputError(
            f"{source.names[0]}: the video gave {len(feats)} of its {len(keys)} keyframes on its second reading"
        )
    corr = Correspondences([f.xy for f in feats], {}, tuple(names[k] for k in keys), size)
    return corr, feats, tuple(thumbs), THUMBNAIL_SIDE / max(size)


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


def _read_and_detect(task) -> tuple | Note:
    """One image read and its features detected (where the task runs: a worker reads the file itself):
    ``(name, (Features, thumbnail))``, or ``(name, note)`` for a file that cannot be read."""
    item, name, max_pixels, method, max_features = task
    try:
        img = read_image(item, max_pixels=max_pixels, name=name)
    except InputError as exc:
        return name, Note(Reason.SKIPPED_INPUT, f"skipped {exc}")
    return name, (detect(img, method=method, max_features=max_features), _thumbnail(img))


def image_features(source: Source, options: CalibrateOptions, bar: Progress, warnings: list, executor=None):
    """Features of every readable image (one in ``options.input.every``, at most ``max_frames`` read; a
    thumbnail kept for the report), each read and detected here or, on ``executor``, by its task: only the
    path goes there, only the keypoints, descriptors and thumbnail come back. Unreadable files and images of
    another size than the first are skipped, a note each appended to ``warnings``.

    Returns
    -------
    corr : Correspondences
        The keypoints (no matches yet).
    feats : list of Features
    thumbnails : tuple of ndarray
    thumbnail_scale : float
    """
    inp, fo = options.input, options.features
    names, thumbs, feats = [], [], []
    size = None
    kept = range(0, len(source.items), inp.every)
    tasks = ((source.items[k], source.names[k], inp.max_pixels, fo.method, fo.max_features) for k in kept)
    total = len(kept) if inp.max_frames is None else min(inp.max_frames, len(kept))
    read = 0
    with closing(in_order(executor, _read_and_detect, tasks)) as results:
        for name, found in bar.track(results, "features", total=total):
            if isinstance(found, Note):
                warnings.append(found)
                continue
            read += 1
            f, thumb = found
            s = f.image_size
            if size is None:
                _check_size(s, options, f"the images ({name}: the first read)")
                size = s
            if s != size:
                warnings.append(
                    Note(
                        Reason.SKIPPED_INPUT,
                        f"skipped {name}: size {s[0]}x{s[1]} differs from the first image's {size[0]}x{size[1]}",
                    )
                )
            else:
                names.append(name)
                thumbs.append(thumb)
                feats.append(f)
            if read == inp.max_frames:
                break  # the images beyond are not read (closing cancels their tasks)
    if not feats:
        more = f"; {len(warnings) - 1} more skipped" if len(warnings) > 1 else ""
        detail = f" ({warnings[0]}{more})" if warnings else ""
        raise InputError(f"no readable image among {len(source.items)} input(s){detail}")
    corr = Correspondences([f.xy for f in feats], {}, tuple(names), size)
    return corr, feats, tuple(thumbs), THUMBNAIL_SIDE / max(size)


def _blocks(pairs) -> list[list]:
    """``pairs`` in blocks: those between two groups of :data:`BLOCK_VIEWS` consecutive views (or within one),
    the blocks in the order of their first pair."""
    blocks: dict = {}
    for i, j in pairs:
        blocks.setdefault((i // BLOCK_VIEWS, j // BLOCK_VIEWS), []).append((i, j))
    return list(blocks.values())


def _match_block(task) -> list[np.ndarray]:
    pairs, feats = task
    return match_pairs(feats, pairs)


def match_in_blocks(feats, pairs, executor=None):
    """The matches of each of ``pairs`` (``(i, j)`` into ``feats``), in their order, matched in blocks of
    pairs (:data:`BLOCK_VIEWS`) by :func:`selfcal.pipeline.features.match_pairs`: here, or on ``executor`` one
    task per block, which is sent the features of its views only. The same matches as pair by pair.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.pipeline.features import detect, match
    >>> img = (np.random.default_rng(1).random((160, 160)) * 255).astype(np.uint8)
    >>> f = [detect(img)] * 6
    >>> pairs = [(0, 1), (0, 5), (4, 5)]
    >>> [len(m) for m in match_in_blocks(f, pairs)] == [len(match(f[i], f[j])) for i, j in pairs]
    True
    """
    blocks = _blocks(pairs)
    tasks = ((b, {v: feats[v] for v in sorted({v for pair in b for v in pair})}) for b in blocks)
    found: dict = {}
    waiting = iter(pairs)
    nxt = next(waiting, None)
    for block, ms in zip(blocks, in_order(executor, _match_block, tasks), strict=True):
        found.update(zip(block, ms, strict=True))
        while nxt in found:  # as soon as the pairs before it are in too: the fits go in order
            yield found.pop(nxt)
            nxt = next(waiting, None)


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
        found = match_in_blocks(feats, todo, executor)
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
