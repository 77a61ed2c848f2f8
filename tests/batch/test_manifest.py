"""The sequences of a batch: inputs and manifests (JSON, CSV), per-row options, unique names, and every bad
manifest refused with the row and the field named (no cluster needed)."""

from __future__ import annotations

import json

import pytest

from selfcal import InputError
from selfcal.batch import read_manifest, sequences
from selfcal.batch.manifest import is_manifest


def test_names_are_unique_when_basenames_clash(tmp_path):
    for cam in ("north", "south"):
        (tmp_path / cam / "day").mkdir(parents=True)
        (tmp_path / cam / "day" / "clip.json").write_text("{}")
    (tmp_path / "other.json").write_text("{}")
    paths = [tmp_path / c / "day" / "clip.json" for c in ("north", "south")] + [tmp_path / "other.json"]
    assert [s.name for s in sequences(paths)] == ["north_day_clip", "south_day_clip", "other"]
    # the same input twice: numbered
    assert [s.name for s in sequences([paths[2], paths[2]])] == ["other", "other-2"]


def test_json_manifest_rows_carry_their_options(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b.json").write_text("{}")
    m = tmp_path / "m.json"
    rows = [{"input": "a", "name": "front", "focal-guess": 800}, {"input": "b.json", "every": 2}]
    m.write_text(json.dumps({"sequences": rows}))
    assert is_manifest(m)
    seqs = sequences([m], {"features": "orb", "every": 3})
    assert [s.name for s in seqs] == ["front", "b"]
    assert seqs[0].inputs == (str(tmp_path / "a"),)  # relative to the manifest's folder
    assert seqs[0].options == {"features": "orb", "every": 3, "focal_guess": 800}
    assert seqs[1].options == {"features": "orb", "every": 2}  # the row's own wins


def test_csv_manifest_converts_by_the_options_kind(tmp_path):
    (tmp_path / "a").mkdir()
    m = tmp_path / "m.csv"
    m.write_text("input,every,focal_guess,fix_principal_point,image_size\na,2,750.5,yes,640x480\na,,,,\n")
    assert is_manifest(m)
    first, second = read_manifest(m)
    assert first.options == {
        "every": 2,
        "focal_guess": 750.5,
        "fix_principal_point": True,
        "image_size": (640, 480),
    }
    assert second.options == {}  # empty cells: the batch's own values


def test_correspondence_files_are_not_manifests(tmp_path):
    (tmp_path / "m.json").write_text(json.dumps({"image_size": [64, 48], "matches": []}))
    (tmp_path / "m.csv").write_text("# image_size: 64 48\ni,j,x1,y1,x2,y2\n0,1,1,2,3,4\n")
    assert not is_manifest(tmp_path / "m.json") and not is_manifest(tmp_path / "m.csv")


@pytest.mark.parametrize(
    "rows, message",
    [
        ([{"input": "a"}, {"name": "x"}], r"row 2, input: missing"),
        ([{"input": "a"}, {"input": "nowhere/"}], r"row 2, input: 'nowhere/' does not exist"),
        ([{"input": "a", "focal": 800}], r"row 1, focal: unknown field; the fields are input, name, aspect"),
        ([{"input": "a", "every": 0}], r"row 1, every: every must be a positive integer, got 0"),
        ([{"input": "a", "mode": "zoom"}], r"row 1, mode: .*'zoom'"),
        (
            [{"input": "a", "name": "x"}, {"input": "a", "name": "x"}],
            r"row 2: the name 'x' is taken by .*row 1",
        ),
        (["a"], r"row 1: a sequence must be an object"),
        ([], r"lists no sequence"),
    ],
)
def test_bad_json_manifest_names_row_and_field(tmp_path, rows, message):
    (tmp_path / "a").mkdir()
    m = tmp_path / "m.json"
    m.write_text(json.dumps(rows))
    with pytest.raises(InputError, match=message):
        sequences([m])


@pytest.mark.parametrize(
    "text, message",
    [
        ("input,every\na,two\n", r"row 1, every: every must be an integer, got 'two'"),
        ("input,zero_skew\na,perhaps\n", r"row 1, zero_skew: zero_skew must be true or false"),
        (
            "input,image_size\na,640\n",
            r"row 1, image_size: image_size must be \(width, height\), got \(640,\)",
        ),
        ("input,every\na,1\na,1,extra\n", r"row 2: more cells than the header's 2 columns"),
    ],
)
def test_bad_csv_manifest_names_row_and_field(tmp_path, text, message):
    (tmp_path / "a").mkdir()
    m = tmp_path / "m.csv"
    m.write_text(text)
    with pytest.raises(InputError, match=message):
        sequences([m])


def test_a_missing_input_is_refused_before_any_work(tmp_path):
    with pytest.raises(InputError, match="nothing.mp4: no such file or folder"):
        sequences([tmp_path / "nothing.mp4"])
