"""Tracks across views: union-find (connected components) over pairwise matches (:func:`build_tracks`) into a ``(V, N, 2)`` array of
observations with NaN where a track is not seen — the layout ``selfcal.motion.calibrate_global`` takes.

A track that would hold two different keypoints of the same view is inconsistent (a wrong match somewhere) and is
dropped rather than guessed.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import InputError

__all__ = ["build_tracks", "track_lengths"]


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
