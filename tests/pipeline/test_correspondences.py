"""Correspondence files (JSON matches / tracks, CSV) read into the pipeline's keypoints + index matches."""

from __future__ import annotations

import json

import numpy as np
import pytest

from selfcal import InputError
from selfcal.pipeline import build_tracks, read_correspondences
from selfcal.pipeline.correspondences import from_tracks


def pair_dict(obs, i, j):
    ok = np.all(np.isfinite(obs[i]), 1) & np.all(np.isfinite(obs[j]), 1)
    return obs[i][ok], obs[j][ok]


def test_json_matches_chain_into_the_true_tracks(tmp_path, moving_seq):
    obs = moving_seq.observations_true
    V = obs.shape[0]
    matches = []
    for i in range(V):
        for j in range(i + 1, V):
            x1, x2 = pair_dict(obs, i, j)
            matches.append({"i": i, "j": j, "x1": x1.tolist(), "x2": x2.tolist()})
    p = tmp_path / "m.json"
    p.write_text(
        json.dumps({"image_size": [640, 480], "views": [f"v{k}" for k in range(V)], "matches": matches})
    )
    c = read_correspondences(p)
    assert c.n_views == V and c.image_size == (640, 480) and c.names[0] == "v0"
    tracks = build_tracks(c.keypoints, c.matches)
    n_multi = int(np.sum(np.sum(np.all(np.isfinite(obs), 2), 0) >= 2))
    assert tracks.shape == (V, n_multi, 2)
    # every recovered track is one true track
    got = {tuple(np.round(np.nan_to_num(tracks[:, n], nan=-1).ravel(), 3)) for n in range(n_multi)}
    want = {
        tuple(np.round(np.nan_to_num(obs[:, n], nan=-1).ravel(), 3))
        for n in range(obs.shape[1])
        if np.sum(np.all(np.isfinite(obs[:, n]), 1)) >= 2
    }
    assert got == want


def test_json_tracks_and_csv_agree(tmp_path, moving_seq):
    obs = moving_seq.observations_true[:3]
    tr = [
        [None if not np.all(np.isfinite(obs[v, n])) else obs[v, n].tolist() for v in range(3)]
        for n in range(obs.shape[1])
    ]
    pj = tmp_path / "t.json"
    pj.write_text(json.dumps({"image_size": [640, 480], "tracks": tr}))
    cj = read_correspondences(pj)
    rows = ["# image_size: 640 480", "i,j,x1,y1,x2,y2"]
    for i, j in cj.matches:
        x1, x2 = pair_dict(obs, i, j)
        rows += [
            ",".join(map(repr, [i, j, *map(float, a), *map(float, b)])) for a, b in zip(x1, x2, strict=True)
        ]
    pc = tmp_path / "m.csv"
    pc.write_text("\n".join(rows))
    cc = read_correspondences(pc)
    assert sorted(cj.matches) == sorted(cc.matches)
    for key in cj.matches:
        assert len(cj.matches[key]) == len(cc.matches[key])
    assert build_tracks(cj.keypoints, cj.matches).shape == build_tracks(cc.keypoints, cc.matches).shape


@pytest.mark.parametrize(
    "doc, message",
    [
        ("not json", "not a readable JSON"),
        ("[]", "expected a JSON object"),
        ('{"matches": []}', "image size unknown"),
        ('{"image_size": [640, 480]}', "expected a list under 'matches'"),
        ('{"image_size": [640, 480], "matches": [{"i": 0}]}', "must have keys i, j, x1, x2"),
        (
            '{"image_size": [640, 480], "matches": [{"i": 0, "j": 1, "x1": [[1, 2]], "x2": [[1]]}]}',
            r"\(N, 2\)",
        ),
        (
            '{"image_size": [640, 480], "matches": [{"i": 0, "j": 0, "x1": [[1, 2]], "x2": [[1, 2]]}]}',
            "distinct",
        ),
        ('{"image_size": [4], "matches": []}', "image_size must be"),
    ],
)
def test_bad_json(tmp_path, doc, message):
    p = tmp_path / "bad.json"
    p.write_text(doc)
    with pytest.raises(InputError, match=message):
        read_correspondences(p)


def test_bad_csv(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("i,j,x1,y1,x2,y2\n0,1,1,2,3,4\n")
    with pytest.raises(InputError, match="image size unknown"):
        read_correspondences(p)
    assert read_correspondences(p, image_size=(64, 48)).n_views == 2
    p.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="header i,j,x1,y1,x2,y2"):
        read_correspondences(p, image_size=(64, 48))
    p.write_text("i,j,x1,y1,x2,y2\n0,1,a,2,3,4\n")
    with pytest.raises(InputError, match="six numbers"):
        read_correspondences(p, image_size=(64, 48))


def test_from_tracks_shape_check():
    with pytest.raises(InputError, match=r"\(V, N, 2\)"):
        from_tracks(np.zeros((3, 4)), (64, 48))
