"""Local features and matches with OpenCV: SIFT (default) or ORB (fast) keypoints, ratio test and mutual check
(:func:`detect`, :func:`match`; :func:`match_pairs` for many pairs, each image's search trees built once), and KLT point tracks for video (:func:`klt_tracks`).

Keypoints are in full-resolution OpenCV pixels (centre of the top-left pixel is ``(0, 0)``) even when detection ran
on a downscaled copy.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import cv2
import numpy as np

from ..errors import InputError

__all__ = ["Features", "detect", "match", "match_pairs", "klt_tracks", "METHODS"]

METHODS = ("sift", "orb")
#: SIFT matching uses FLANN kd-trees when both images have more keypoints than this, brute force otherwise.
FLANN_ABOVE = 1000


@dataclass(frozen=True)
class Features:
    """Keypoints ``xy`` (N, 2) float64 in full-resolution pixels and their descriptors (N, D).

    ``descriptors`` are uint8 for both methods (SIFT's values are integers in 0..255, so nothing is lost and
    memory is a quarter of float32). ``image_size`` is ``(width, height)``.
    """

    xy: np.ndarray
    descriptors: np.ndarray
    method: str
    image_size: tuple[int, int]

    def __len__(self) -> int:
        return int(self.xy.shape[0])


def _detector(method: str, max_features: int):
    if method == "sift":
        return cv2.SIFT_create(nfeatures=max_features)
    if method == "orb":
        return cv2.ORB_create(nfeatures=max_features, fastThreshold=10)
    raise InputError(f"feature method must be one of {METHODS}, got {method!r}")


def detect(
    image: np.ndarray, *, method: str = "sift", max_features: int = 8000, max_side: int | None = 2400
) -> Features:
    """Detect keypoints and descriptors in a grayscale image.

    Parameters
    ----------
    image : ndarray (H, W) uint8
        Grayscale image (see :func:`selfcal.pipeline.inputs.read_image`).
    method : {"sift", "orb"}, default "sift"
        SIFT for accuracy, ORB when speed matters.
    max_features : int, default 8000
        At most this many keypoints (the strongest).
    max_side : int or None, default 2400
        Detect on a copy downscaled so that its longer side is at most this (``None``: full resolution); the
        keypoints are mapped back to full-resolution pixels.

    Returns
    -------
    Features

    Examples
    --------
    >>> import numpy as np
    >>> img = (np.random.default_rng(0).random((120, 160)) * 255).astype(np.uint8)
    >>> f = detect(img)
    >>> f.xy.shape[1], f.descriptors.dtype.name
    (2, 'uint8')
    """
    img = np.asarray(image)
    if img.ndim != 2 or img.dtype != np.uint8:
        raise InputError(
            f"detect needs a (H, W) uint8 grayscale image, got shape {img.shape} dtype {img.dtype}"
        )
    if not isinstance(max_features, (int, np.integer)) or max_features < 8:
        raise InputError(f"max_features must be an integer >= 8, got {max_features!r}")
    h, w = img.shape
    scale = 1.0
    work = img
    if max_side is not None and max(h, w) > max_side:
        scale = max(h, w) / float(max_side)
        work = cv2.resize(img, (round(w / scale), round(h / scale)), interpolation=cv2.INTER_AREA)
    kps, desc = _detector(method, int(max_features)).detectAndCompute(work, None)
    if desc is None or not kps:
        xy = np.zeros((0, 2))
        desc = np.zeros((0, 128 if method == "sift" else 32), np.uint8)
    else:
        xy = np.array([k.pt for k in kps], dtype=np.float64)
        # pixel centres: x_full + 0.5 = (x_small + 0.5) * scale
        xy = (xy + 0.5) * scale - 0.5 if scale != 1.0 else xy
        desc = np.clip(np.rint(desc), 0, 255).astype(np.uint8) if desc.dtype != np.uint8 else desc
    return Features(xy=xy, descriptors=desc, method=method, image_size=(int(w), int(h)))


class _Search:
    """Nearest-neighbour search in one image's descriptors (the train set): FLANN kd-trees, built on first use
    and kept for every later query (building them is a quarter of a search), or brute force."""

    def __init__(self, descriptors: np.ndarray, norm: int):
        self.norm = norm
        self.train = descriptors.astype(np.float32) if norm == cv2.NORM_L2 else descriptors
        self._flann = None

    def knn(self, query: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best and second-best neighbour of each row of ``query``: (index, best distance, second distance)."""
        if self.norm == cv2.NORM_L2:
            query = query.astype(np.float32)
        if self.norm == cv2.NORM_L2 and len(self.train) > FLANN_ABOVE and len(query) > FLANN_ABOVE // 4:
            # kd-trees: several times faster than brute force on thousands of SIFT descriptors, nearly as exact
            # (32 checks keep ~99% of the matches of 64 in ~2/3 of the time)
            if self._flann is None:
                # the randomised kd-trees draw from OpenCV's global RNG: seeded, matching is reproducible;
                # the search itself draws nothing, so trees built once answer every query as fresh ones would
                cv2.setRNGSeed(0)
                self._flann = cv2.FlannBasedMatcher({"algorithm": 1, "trees": 4}, {"checks": 32})
                self._flann.add([self.train])
                self._flann.train()
            knn = self._flann.knnMatch(query, k=2)
        else:
            knn = cv2.BFMatcher(self.norm, crossCheck=False).knnMatch(query, self.train, k=2)
        n = len(query)
        idx = np.full(n, -1, np.int64)
        best = np.full(n, np.inf)
        second = np.full(n, np.inf)
        for m in knn:
            if not m:
                continue
            q = m[0].queryIdx
            idx[q], best[q] = m[0].trainIdx, m[0].distance
            if len(m) > 1:
                second[q] = m[1].distance
        return idx, best, second


def _match(f1: Features, f2: Features, search1, search2, ratio: float, mutual: bool) -> np.ndarray:
    """:func:`match` with the searches in ``f1`` and ``f2`` given (callables returning a :class:`_Search`)."""
    if f1.method != f2.method:
        raise InputError(f"cannot match {f1.method} features against {f2.method} features")
    if len(f1) < 2 or len(f2) < 2:
        return np.zeros((0, 2), np.int64)
    i12, b12, s12 = search2().knn(f1.descriptors)
    keep = (i12 >= 0) & (b12 < ratio * s12)
    if mutual and keep.any():
        # the reverse search only for the targets of the kept matches: the check needs nothing else
        targets, where = np.unique(i12[keep], return_inverse=True)
        i21 = search1().knn(f2.descriptors[targets])[0]
        keep[keep] = i21[where] == np.nonzero(keep)[0]
    q = np.nonzero(keep)[0]
    return np.stack([q, i12[q]], axis=1).astype(np.int64)


def match(f1: Features, f2: Features, *, ratio: float = 0.8, mutual: bool = True) -> np.ndarray:
    """Match descriptors of two images: Lowe's ratio test and, optionally, the mutual (cross) check.

    Parameters
    ----------
    f1, f2 : Features
        Features of the same method.
    ratio : float, default 0.8
        Keep a match when best distance < ``ratio`` * second-best distance (in both directions with ``mutual``).
    mutual : bool, default True
        Keep only pairs that are each other's best match.

    Returns
    -------
    ndarray (M, 2) int64
        Index pairs ``(i1, i2)`` into ``f1.xy`` and ``f2.xy``.

    Examples
    --------
    >>> import numpy as np
    >>> img = (np.random.default_rng(1).random((160, 160)) * 255).astype(np.uint8)
    >>> f = detect(img)
    >>> m = match(f, f)
    >>> bool(np.all(m[:, 0] == m[:, 1]))
    True
    """
    return match_pairs((f1, f2), [(0, 1)], ratio=ratio, mutual=mutual)[0]


def match_pairs(features, pairs, *, ratio: float = 0.8, mutual: bool = True) -> list[np.ndarray]:
    """:func:`match` of each pair ``(i, j)`` of ``features``, each image's search trees built once for all its
    pairs: the same matches, in less time (a block of pairs on one worker, say).

    Parameters
    ----------
    features : sequence or mapping of Features
        Indexed by the pairs' view indices (a dict holding only the views of ``pairs`` will do).
    pairs : sequence of (int, int)
    ratio, mutual
        As for :func:`match`.

    Returns
    -------
    list of ndarray (M, 2) int64
        One per pair, in their order.

    Raises
    ------
    InputError
        Features of different methods in a pair, a bad ``ratio``.

    Examples
    --------
    >>> import numpy as np
    >>> img = (np.random.default_rng(1).random((160, 160)) * 255).astype(np.uint8)
    >>> f = detect(img)
    >>> [len(m) == len(match(f, f)) for m in match_pairs([f, f, f], [(0, 1), (1, 2)])]
    [True, True]
    >>> match_pairs([f, detect(img, method="orb")], [(0, 1)])
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: cannot match sift features against orb features
    """
    if not 0.0 < ratio <= 1.0:
        raise InputError(f"ratio must be in (0, 1], got {ratio}")
    searches: dict = {}

    def search(k: int) -> _Search:
        if k not in searches:
            norm = cv2.NORM_HAMMING if features[k].method == "orb" else cv2.NORM_L2
            searches[k] = _Search(features[k].descriptors, norm)
        return searches[k]

    return [
        _match(features[i], features[j], partial(search, i), partial(search, j), ratio, mutual)
        for i, j in pairs
    ]


def klt_tracks(
    frames,
    *,
    max_corners: int = 2000,
    min_distance: float = 8.0,
    fb_threshold: float = 1.0,
    redetect_below: float = 0.6,
    window: int = 21,
    levels: int = 3,
) -> tuple[np.ndarray, list[str], tuple[int, int]]:
    """Track corners through a frame sequence with pyramidal Lucas–Kanade and a forward–backward check.

    Parameters
    ----------
    frames : iterable of (name, image (H, W) uint8)
        Consecutive frames, e.g. :func:`selfcal.pipeline.inputs.iter_frames` on a video; consumed once.
    max_corners : int, default 2000
        Corners detected (``cv2.goodFeaturesToTrack``) at the start and whenever tracks run low.
    min_distance : float, default 8
        Minimum distance between corners, pixels.
    fb_threshold : float, default 1.0
        A point is dropped when tracking it forward then backward misses its start by more than this (pixels).
    redetect_below : float, default 0.6
        New corners are added when fewer than this fraction of ``max_corners`` are alive.
    window, levels : int
        LK window size and pyramid levels.

    Returns
    -------
    tracks : ndarray (V, N, 2)
        Position of track n in frame v, NaN where the track is not seen.
    names : list of str
        Frame names.
    image_size : (width, height)
    """
    names: list[str] = []
    cols: list[np.ndarray] = []  # per frame: (n_alive,) track ids
    pos: list[np.ndarray] = []  # per frame: (n_alive, 2)
    prev = None
    alive_ids = np.zeros(0, np.int64)
    alive_xy = np.zeros((0, 2), np.float32)
    next_id = 0
    size = None
    lk = dict(
        winSize=(window, window),
        maxLevel=levels,
        criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01),
    )
    for name, img in frames:
        if size is None:
            size = (img.shape[1], img.shape[0])
        elif (img.shape[1], img.shape[0]) != size:
            raise InputError(
                f"{name}: frame size {img.shape[1]}x{img.shape[0]} differs from the first frame's {size}"
            )
        if prev is not None and len(alive_xy):
            p1, st, _ = cv2.calcOpticalFlowPyrLK(prev, img, alive_xy.reshape(-1, 1, 2), None, **lk)
            p0b, stb, _ = cv2.calcOpticalFlowPyrLK(img, prev, p1, None, **lk)
            fb = np.linalg.norm(p0b.reshape(-1, 2) - alive_xy, axis=1)
            ok = (st.ravel() == 1) & (stb.ravel() == 1) & (fb < fb_threshold)
            p1 = p1.reshape(-1, 2)
            inside = (p1[:, 0] >= 0) & (p1[:, 1] >= 0) & (p1[:, 0] <= size[0] - 1) & (p1[:, 1] <= size[1] - 1)
            ok &= inside
            alive_ids, alive_xy = alive_ids[ok], p1[ok].astype(np.float32)
        if len(alive_xy) < redetect_below * max_corners:
            mask = np.full(img.shape, 255, np.uint8)
            for x, y in alive_xy:
                cv2.circle(mask, (int(x), int(y)), int(min_distance), 0, -1)
            new = cv2.goodFeaturesToTrack(img, max_corners - len(alive_xy), 0.01, min_distance, mask=mask)
            if new is not None:
                new = cv2.cornerSubPix(
                    img,
                    new.astype(np.float32),
                    (5, 5),
                    (-1, -1),
                    (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.01),
                ).reshape(-1, 2)
                alive_ids = np.concatenate([alive_ids, np.arange(next_id, next_id + len(new))])
                alive_xy = np.concatenate([alive_xy, new.astype(np.float32)])
                next_id += len(new)
        names.append(name)
        cols.append(alive_ids.copy())
        pos.append(alive_xy.astype(np.float64))
        prev = img
    if not names:
        raise InputError("no frames to track")
    tracks = np.full((len(names), next_id, 2), np.nan)
    for v, (ids, xy) in enumerate(zip(cols, pos, strict=True)):
        tracks[v, ids] = xy
    return tracks, names, size
