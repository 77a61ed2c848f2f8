"""Tracks across views: union-find (connected components) over pairwise matches (:func:`build_tracks`) into a ``(V, N, 2)`` array of
observations with NaN where a track is not seen — the layout ``selfcal.motion.calibrate_global`` takes; and the
keyframes of a video's tracks (:func:`keyframes`).

A track that would hold two different keypoints of the same view is inconsistent (a wrong match somewhere) and is
dropped rather than guessed.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import InputError

__all__ = ["build_tracks", "track_lengths", "keyframes", "MAX_KEYFRAMES", "MIN_SHARED"]

#: A video's frames are calibrated from about this many keyframes (:func:`keyframes`): consecutive frames of a
#: clip add little parallax each, while every view costs its pairs' fits and its share of the bundle adjustment.
#: Measured on benchmarks/video.py's 48-frame 640x480 walk: all 48 frames took an hour (1128 pairs, Kruppa's
#: repeat test over their displacements, a 48-view bundle adjustment); its 14 keyframes take about 60 s of CPU,
#: within 0.06 % on 5 seeds (8 to 16 frames read with --every 6 to 2: within 0.5 %).
MAX_KEYFRAMES = 16
#: A frame becomes a keyframe, whatever its motion, when the next frame keeps fewer than this fraction of the
#: tracks of the last keyframe: consecutive keyframes keep most of their tracks in common.
MIN_SHARED = 0.5


def build_tracks(
    keypoints: list[np.ndarray], matches: dict[tuple[int, int], np.ndarray], *, min_length: int = 2
) -> np.ndarray:
    """Chain pairwise matches into multi-view tracks.

    Parameters
    ----------
    keypoints : list of ndarray (N_v, 2)
        Keypoint positions of each view (pixels).
    matches : dict {(i, j): ndarray (M, 2) int}
        For a view pair ``i < j``, index pairs into ``keypoints[i]`` and ``keypoints[j]`` (inliers only).
    min_length : int, default 2
        Keep tracks seen in at least this many views.

    Returns
    -------
    ndarray (V, N, 2)
        ``obs[v, n]`` is track n's position in view v, NaN where unseen. Tracks are ordered by decreasing length.

    Examples
    --------
    >>> import numpy as np
    >>> kp = [np.array([[0.0, 0], [1, 1]]), np.array([[2.0, 2]]), np.array([[3.0, 3]])]
    >>> obs = build_tracks(kp, {(0, 1): np.array([[1, 0]]), (1, 2): np.array([[0, 0]])})
    >>> obs.shape, obs[:, 0, 0].tolist()
    ((3, 1, 2), [1.0, 2.0, 3.0])
    """
    V = len(keypoints)
    offsets = np.concatenate([[0], np.cumsum([len(k) for k in keypoints])]).astype(np.int64)
    n_nodes = int(offsets[-1])
    edges = [np.zeros((0, 2), np.int64)]
    for (i, j), m in matches.items():
        if not (0 <= i < V and 0 <= j < V) or i == j:
            raise InputError(f"match pair ({i}, {j}) is not a pair of distinct views among {V}")
        m = np.asarray(m, dtype=np.int64).reshape(-1, 2)
        if m.size and (
            m[:, 0].max() >= len(keypoints[i]) or m[:, 1].max() >= len(keypoints[j]) or m.min() < 0
        ):
            raise InputError(f"match pair ({i}, {j}) indexes a keypoint that does not exist")
        edges.append(m + offsets[[i, j]])
    e = np.concatenate(edges)
    if n_nodes == 0:
        return np.full((V, 0, 2), np.nan)
    # union-find over all (view, keypoint) nodes, done by scipy's connected components
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n_nodes, n_nodes))
    _, roots = connected_components(graph, directed=False)
    view_of = np.repeat(np.arange(V), np.diff(offsets))
    # a track may hold one keypoint per view: a component seen twice in one view is inconsistent
    uniq, counts = np.unique(np.stack([roots, view_of], axis=1), axis=0, return_counts=True)
    bad = np.zeros(roots.max() + 1, bool)
    bad[uniq[counts > 1, 0]] = True
    length = np.bincount(roots)
    good = np.nonzero(~bad & (length >= min_length))[0]
    order = good[np.argsort(-length[good], kind="stable")]
    col = np.full(roots.max() + 1, -1, np.int64)
    col[order] = np.arange(len(order))
    obs = np.full((V, len(order), 2), np.nan)
    c = col[roots]
    sel = c >= 0
    obs[view_of[sel], c[sel]] = np.concatenate(keypoints)[sel]
    return obs


def track_lengths(obs: np.ndarray) -> np.ndarray:
    """Number of views in which each track of ``obs`` (V, N, 2) is seen."""
    return np.sum(np.all(np.isfinite(obs), axis=2), axis=0)


def keyframes(
    obs: np.ndarray, *, max_keyframes: int = MAX_KEYFRAMES, min_shared: float = MIN_SHARED
) -> np.ndarray:
    """The keyframes of a sequence of tracked frames (a video's KLT tracks), as a visual SLAM system picks them
    (ORB-SLAM's keyframe insertion): frames spaced evenly along the image motion, those that add too little
    motion to the last keyframe skipped, at most about ``max_keyframes`` of them.

    The motion of frame k is the median displacement since frame k - 1 of the tracks seen in both; along the
    cumulative motion ``s``, a frame is a keyframe when it has moved at least ``s[-1] / (max_keyframes - 1)``
    since the last keyframe, or when the next frame keeps fewer than ``min_shared`` of the last keyframe's tracks
    (so that consecutive keyframes still share most of theirs). The first frame is one, and the last one of the
    motion (the first frame at the end of the motion) when it is half a step from the last keyframe. A still
    stretch of the clip adds no keyframe; where no motion is measured at all, the keyframes are evenly spaced
    frames.

    Parameters
    ----------
    obs : ndarray (V, N, 2)
        Track n's position in frame v, NaN where unseen.
    max_keyframes : int, default :data:`MAX_KEYFRAMES`
        With at most this many frames, every frame is a keyframe.
    min_shared : float, default :data:`MIN_SHARED`

    Returns
    -------
    ndarray of int
        The keyframes' indices, increasing.

    Examples
    --------
    A point drifting 1 px per frame for 30 frames, then still for 10: eight keyframes, none in the still end.

    >>> import numpy as np
    >>> x = np.r_[np.arange(30.0), np.full(10, 29.0)]
    >>> obs = np.stack([x, np.zeros(40)], axis=1)[:, None, :]
    >>> keyframes(obs, max_keyframes=8).tolist()
    [0, 5, 10, 15, 20, 25, 29]
    >>> keyframes(obs[:5], max_keyframes=8).tolist()
    [0, 1, 2, 3, 4]
    >>> keyframes(np.full((40, 1, 2), np.nan), max_keyframes=4).tolist()  # no motion measured
    [0, 13, 26, 39]
    """
    obs = np.asarray(obs, dtype=np.float64)
    V = obs.shape[0]
    if V <= max_keyframes:
        return np.arange(V)
    seen = np.all(np.isfinite(obs), axis=2)
    step = np.zeros(V)
    for k in range(1, V):
        both = seen[k - 1] & seen[k]
        if both.any():
            step[k] = float(np.median(np.linalg.norm(obs[k, both] - obs[k - 1, both], axis=1)))
    s = np.cumsum(step)
    spacing = s[-1] / (max_keyframes - 1)
    if not spacing > 0:  # no track seen twice, or a still camera: no motion to space the keyframes along
        return np.unique(np.linspace(0, V - 1, max_keyframes).round().astype(np.int64))
    keys = [0]
    for k in range(1, V - 1):
        base = seen[keys[-1]]
        lost = np.sum(base & seen[k + 1]) < min_shared * np.sum(base)
        if s[k] - s[keys[-1]] >= spacing or (lost and s[k] > s[keys[-1]]):
            keys.append(k)
    end = int(np.searchsorted(s, s[-1]))  # the first frame at the end of the motion
    if end > keys[-1] and s[end] - s[keys[-1]] >= spacing / 2:
        keys.append(end)
    return np.array(keys)
