"""Union-find tracks: exact reconstruction of known tracks, inconsistent chains dropped, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from selfcal import InputError
from selfcal.pipeline import build_tracks, track_lengths


def shuffled_keypoints(obs, rng):
    """Per view: the seen points in random order, and each track's keypoint index (-1 where unseen)."""
    kps, idx = [], []
    for v in range(obs.shape[0]):
        seen = np.flatnonzero(np.all(np.isfinite(obs[v]), axis=1))
        perm = rng.permutation(len(seen))
        kps.append(obs[v, seen[perm]])
        ix = np.full(obs.shape[1], -1)
        ix[seen[perm]] = np.arange(len(seen))
        idx.append(ix)
    return kps, idx


def test_recovers_known_tracks_exactly(moving_seq, rng):
    obs = moving_seq.observations_true
    kps, idx = shuffled_keypoints(obs, rng)
    V = obs.shape[0]
    # only consecutive pairs: tracks must be chained through intermediate views
    matches = {}
    for i in range(V - 1):
        both = (idx[i] >= 0) & (idx[i + 1] >= 0)
        matches[(i, i + 1)] = np.stack([idx[i][both], idx[i + 1][both]], 1)
    out = build_tracks(kps, matches)
    # expected: each true track split into its runs of consecutive views, runs of >= 2 views
    key = lambda o: {tuple(np.round(np.nan_to_num(o[:, n], nan=-1).ravel(), 9)) for n in range(o.shape[1])}
    expected = np.full_like(obs, np.nan)
    count = 0
    for n in range(obs.shape[1]):
        s = np.all(np.isfinite(obs[:, n]), axis=1)
        runs = np.split(np.arange(V), np.flatnonzero(np.diff(s.astype(int)) != 0) + 1)
        for r in runs:
            if s[r[0]] and len(r) >= 2:
                col = np.full((V, 2), np.nan)
                col[r] = obs[r, n]
                expected = np.concatenate([expected[:, :count], col[:, None]], axis=1)
                count += 1
    assert out.shape == (V, count, 2)
    assert key(out) == key(expected[:, :count])
    lengths = track_lengths(out)
    assert np.all(np.diff(lengths) <= 0)  # longest first


def test_inconsistent_track_is_dropped():
    kp = [np.array([[0.0, 0], [5, 5]]), np.array([[1.0, 1]]), np.array([[2.0, 2]])]
    # 0:0 - 1:0 - 2:0 - 0:1 : view 0 would hold two keypoints of one track
    m = {(0, 1): np.array([[0, 0]]), (1, 2): np.array([[0, 0]]), (0, 2): np.array([[1, 0]])}
    assert build_tracks(kp, m).shape == (3, 0, 2)
    m_ok = {(0, 1): np.array([[0, 0]]), (1, 2): np.array([[0, 0]])}
    assert build_tracks(kp, m_ok).shape == (3, 1, 2)
    assert build_tracks(kp, m_ok, min_length=4).shape == (3, 0, 2)


def test_bad_matches():
    kp = [np.zeros((2, 2)), np.zeros((1, 2))]
    with pytest.raises(InputError, match="does not exist"):
        build_tracks(kp, {(0, 1): np.array([[0, 3]])})
    with pytest.raises(InputError, match="distinct views"):
        build_tracks(kp, {(0, 0): np.array([[0, 1]])})
    with pytest.raises(InputError, match="distinct views"):
        build_tracks(kp, {(0, 5): np.array([[0, 0]])})
