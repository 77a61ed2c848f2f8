"""Correspondence files (JSON matches / tracks, CSV) read into the pipeline's keypoints + index matches."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from selfcal import InputError
from selfcal.pipeline import build_tracks, read_correspondences
from selfcal.pipeline.correspondences import from_pair_coordinates, from_tracks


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
            r"bad\.json: matches\[0\]\.x2\[0\]: a point must be \[x, y\]",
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
    with pytest.raises(
        InputError, match=r"bad\.csv: line 2: i, j must be view indices \(integers\) and x1, y1"
    ):
        read_correspondences(p, image_size=(64, 48))


def test_from_tracks_shape_check():
    with pytest.raises(InputError, match=r"\(V, N, 2\)"):
        from_tracks(np.zeros((3, 4)), (64, 48))


def _json(tmp_path, doc, name="m.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def _match(i=0, j=1, x1=((1, 2), (3, 4)), x2=((2, 2), (4, 4))):
    return {"i": i, "j": j, "x1": [list(p) for p in x1], "x2": [list(p) for p in x2]}


@pytest.mark.parametrize(
    "doc, message",
    [
        # a point beyond its image (a principal point of 331.8 px in a 64 px wide image)
        (
            {"image_size": [64, 48], "matches": [_match(x1=((1, 2), (331.8, 20)))]},
            r"m\.json: matches\[0\]\.x1\[1\]: point \(331\.8, 20\) is not inside the 64x48 image",
        ),
        (
            {"image_size": [64, 48], "matches": [_match(), _match(x2=((1, 2), (3, 1e300)))]},
            r"m\.json: matches\[1\]\.x2\[1\]: point \(3, 1e\+300\) is not inside",
        ),
        (
            {"image_size": [64, 48], "tracks": [[[1, 2], None], [[3, 4], [-2, 5]]]},
            r"m\.json: tracks\[1\]\[1\]: point \(-2, 5\) is not inside",
        ),
        (
            '{"image_size": [64, 48], "tracks": [[[1, 2], [NaN, 3]]]}',
            r"tracks\[0\]\[1\] must be \[x, y\] \(finite",
        ),
        (
            '{"image_size": [64, 48], "matches": [{"i": 0, "j": 1, "x1": [[Infinity, 2]], "x2": [[1, 2]]}]}',
            r"matches\[0\]\.x1\[0\]: a point must be \[x, y\] \(two finite numbers\)",
        ),
        (
            {"image_size": [64, 48], "tracks": [[[1, 2], None], [[3, 4]]]},
            r"tracks\[1\] has 1 entries, tracks\[0\] has 2",
        ),
        # view indices
        ({"image_size": [64, 48], "matches": [_match(j=5)]}, r"numbered up to 5 but no match names view 1"),
        ({"image_size": [64, 48], "matches": [_match(j=10**15)]}, r"numbered up to 1000000000000000"),
        (
            {"image_size": [64, 48], "views": ["a"], "matches": [_match()]},
            r"matches\[0\]: view 1 is out of range: 'views' names 1 views",
        ),
        (
            {"image_size": [64, 48], "views": ["a", "b", "c"], "tracks": [[[1, 2], [3, 4]]]},
            r"tracks\[0\] has 2 entries, 'views' names 3 views",
        ),
        (
            {"image_size": [64, 48], "views": ["a", 3], "matches": [_match()]},
            r"'views' must be a list of view names",
        ),
        ({"image_size": [64, 48], "matches": [_match(i=-1)]}, r"matches\[0\]: i and j must be view indices"),
        ({"image_size": [64, 48], "matches": [_match(i=0.5)]}, r"matches\[0\]: i and j must be view indices"),
        (
            {"image_size": [64, 48], "matches": [_match(i=True)]},
            r"matches\[0\]: i and j must be view indices",
        ),
        (
            {"image_size": [64, 48], "matches": [_match(x2=((1, 2),))]},
            r"matches\[0\]: x1 and x2 have 2 and 1 points",
        ),
        # the size itself
        ({"image_size": [64.5, 48], "matches": []}, r"image_size must be two integers"),
        ({"image_size": [10**7, 48], "matches": []}, r"image_size must be 8 to 1048576 pixels a side"),
        ('{"image_size": [Infinity, 48], "matches": []}', r"image_size must be two integers"),
        # not JSON a reader survives
        ("[" * 100000 + "]" * 100000, r"m\.json: not a readable JSON file"),
        (
            '{"image_size": [64, 48], "matches": [{"i": ' + "9" * 5000 + "}]}",
            r"m\.json: not a readable JSON file",
        ),
    ],
)
def test_malformed_json_is_one_input_error_naming_the_entry(tmp_path, doc, message):
    p = _json(tmp_path, doc)
    with pytest.raises(InputError, match=message) as exc:
        read_correspondences(p)
    assert "\n" not in str(exc.value) and str(p) in str(exc.value)


def test_points_on_the_edges_are_inside(tmp_path):
    doc = {"image_size": [64, 48], "matches": [_match(x1=((-0.9, -0.9), (63.9, 47.9)))]}
    assert read_correspondences(_json(tmp_path, doc)).keypoints[0].shape == (2, 2)


def test_same_pair_twice_keeps_both(tmp_path):
    doc = {"image_size": [64, 48], "matches": [_match(), _match(x1=((5, 6),), x2=((7, 8),))]}
    assert len(read_correspondences(_json(tmp_path, doc)).matches[(0, 1)]) == 3


CSV_HEAD = "# image_size: 64 48\ni,j,x1,y1,x2,y2\n"


@pytest.mark.parametrize(
    "body, message",
    [
        (
            "0,1,1,2,3,4\n0,1,331.8,2,3,4\n",
            r"m\.csv: line 4: point \(331\.8, 2\) is not inside the 64x48 image",
        ),
        ("0,1,1,2,3,4\n0,1,1,2,3,1e300\n", r"m\.csv: line 4: point \(3, 1e\+300\)"),
        ("0,1,1,2,3,4\n0,1,1,2,3,4,5\n", r"m\.csv: line 4: 7 fields, expected 6"),
        ("0,1,1,2,3\n", r"m\.csv: line 3: 5 fields, expected 6"),
        ("0,1,1,2,3,nan\n", r"m\.csv: line 3: point \(3, nan\)"),
        ("0,1.5,1,2,3,4\n", r"m\.csv: line 3: i, j must be view indices \(integers\)"),
        ("0,0,1,2,3,4\n", r"m\.csv: line 3: i and j must be two distinct view indices"),
        ("0,-1,1,2,3,4\n", r"m\.csv: line 3: i and j must be two distinct view indices"),
        ("0,3,1,2,3,4\n", r"m\.csv: i, j: the views are numbered up to 3 but no match names view 1"),
        ("0,99999999999999999999999,1,2,3,4\n", r"m\.csv: line 3: i, j must be view indices"),
    ],
)
def test_malformed_csv_is_one_input_error_naming_the_line(tmp_path, body, message):
    p = tmp_path / "m.csv"
    p.write_text(CSV_HEAD + body)
    with pytest.raises(InputError, match=message) as exc:
        read_correspondences(p)
    assert "\n" not in str(exc.value)


def test_csv_header_with_another_column_is_refused(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("# image_size: 64 48\ni,j,x1,y1,x2,y2,score\n0,1,1,2,3,4,0.9\n")
    with pytest.raises(
        InputError, match=r"m\.csv: line 2: expected a header i,j,x1,y1,x2,y2.*unexpected: 'score'"
    ):
        read_correspondences(p)
    p.write_text("# image_size: 64\ni,j,x1,y1,x2,y2\n0,1,1,2,3,4\n")
    with pytest.raises(InputError, match=r"m\.csv: line 1: write the image size as '# image_size: W H'"):
        read_correspondences(p)
    p.write_text("x2,y2,x1,y1,j,i\n3,4,1,2,1,0\n")  # any order of the six columns
    assert np.allclose(read_correspondences(p, image_size=(64, 48)).keypoints[0], [[1, 2]])


def test_image_size_argument_must_agree_with_the_file(tmp_path):
    pj = _json(tmp_path, {"image_size": [64, 48], "matches": [_match()]})
    pc = tmp_path / "m.csv"
    pc.write_text(CSV_HEAD + "0,1,1,2,3,4\n")
    for p in (pj, pc):
        assert read_correspondences(p, image_size=(64, 48)).image_size == (64, 48)
        with pytest.raises(
            InputError, match=r"the file gives the image size 64x48, image_size=\(640, 480\) says 640x480"
        ):
            read_correspondences(p, image_size=(640, 480))


def test_from_tracks_and_pairs_check_points_and_names():
    with pytest.raises(InputError, match=r"tracks\[1\]\[0\]: point \(100, 1\) is not inside the 64x48 image"):
        from_tracks(np.array([[[1.0, 1.0], [100.0, 1.0]], [[1.0, 1.0], [np.nan, np.nan]]]), (64, 48))
    with pytest.raises(InputError, match=r"tracks\[0\]\[1\]: an infinite coordinate"):
        from_tracks(np.array([[[1.0, 1.0]], [[np.inf, 1.0]]]), (64, 48))
    with pytest.raises(InputError, match="3 view names for 2 views"):
        from_tracks(np.ones((2, 1, 2)), (64, 48), names=["a", "b", "c"])
    with pytest.raises(InputError, match=r"match \(0, 1\) x2\[0\]: point \(99, 1\)"):
        from_pair_coordinates({(0, 1): (np.ones((1, 2)), np.array([[99.0, 1.0]]))}, 2, (64, 48))


def test_correspondence_file_that_is_not_a_regular_file(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    fifo = tmp_path / "m.json"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match=r"m\.json: not a regular file \(a FIFO"):
        read_correspondences(fifo)


def _close_to(r, K, what):
    """The end-to-end bound of the moving scene (``tests/pipeline/test_calibrate.py``): focal lengths within
    1 %, the truth inside 3 stated sigma."""
    for name in ("fx", "fy", "cx", "cy"):
        err = getattr(r.intrinsics, name) - getattr(K, name)
        assert abs(err) < 3 * r.stddev[name], (what, name, err, r.stddev[name])
    assert abs(r.intrinsics.fx / K.fx - 1) < 0.01 and abs(r.intrinsics.fy / K.fy - 1) < 0.01, what


def test_a_colmap_model_as_input_is_calibrated(tmp_path, moving_small, moving_small_result):
    """A COLMAP text model (what COLMAP's mapper or our own export writes) as the input: its tracks calibrate the
    camera again, to the same truth."""
    from selfcal import calibrate
    from selfcal.io import write_colmap

    write_colmap(moving_small_result, tmp_path / "model")
    r = calibrate(tmp_path / "model", progress=False)
    assert r.input["kind"] == "matches" and r.method == "moving"
    _close_to(r, moving_small.K, "COLMAP model")


def test_a_colmap_database_as_input_is_calibrated(tmp_path, moving_small):
    """A COLMAP database of keypoints and matches (COLMAP's feature_extractor + matcher), read with pycolmap."""
    pycolmap = pytest.importorskip("pycolmap", reason="pycolmap is not installed (pip install pycolmap)")
    from selfcal import calibrate

    obs = moving_small.observations
    db = pycolmap.Database.open(str(tmp_path / "database.db"))
    W, H = moving_small.image_size
    cid = db.write_camera(pycolmap.Camera(model="PINHOLE", width=W, height=H, params=[1, 1, W / 2, H / 2]))
    ids, rows = [], []
    for v in range(obs.shape[0]):
        seen = np.nonzero(np.all(np.isfinite(obs[v]), 1))[0]
        ids.append(db.write_image(pycolmap.Image(name=f"view{v}.png", camera_id=cid)))
        db.write_keypoints(ids[v], (obs[v][seen] + 0.5).astype(np.float32))  # COLMAP's pixel centre at 0.5
        rows.append({int(p): k for k, p in enumerate(seen)})
    for i in range(len(ids)):
        for j in range(i + 1, len(ids)):
            both = sorted(set(rows[i]) & set(rows[j]))
            db.write_matches(ids[i], ids[j], np.array([[rows[i][p], rows[j][p]] for p in both], np.uint32))
    db.close()
    r = calibrate(tmp_path / "database.db", image_size=moving_small.image_size, progress=False)
    assert r.input["kind"] == "matches" and r.method == "moving"
    _close_to(r, moving_small.K, "COLMAP database")
