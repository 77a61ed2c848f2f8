"""Readers given garbage: random bytes, random JSON documents and random COLMAP lines raise InputError (or read),
never anything else."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from selfcal import Intrinsics
from selfcal.determinacy import Determinacy
from selfcal.distortion import RadialModel
from selfcal.errors import InputError
from selfcal.io import calibration_to_dict, read_calibration, read_colmap_matches, read_colmap_model
from selfcal.reasons import Note, Reason
from selfcal.records import CalibrationResult, Configuration

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4),
    max_leaves=20,
)
# Every field of the document present: a covariance, poses, a lens, a coded warning, determinacy.
VALID = calibration_to_dict(
    CalibrationResult(
        Intrinsics(800.0, 790.0, 320.0, 240.0),
        (640, 480),
        "moving",
        Configuration.GENERAL,
        covariance=np.diag([4.0, 4.0, 9.0, 9.0, 0.0]),
        stddev={"fx": 2.0, "fy": 2.0, "cx": 3.0, "cy": 3.0},
        determinacy={"fx": Determinacy.DETERMINED, "cy": Determinacy.WEAK},
        poses=((np.eye(3), np.zeros(3)), (np.eye(3), np.array([1.0, 0.0, 0.0]))),
        distortion=RadialModel.polynomial((320.0, 240.0), [800.0, 0.0, -2e-4], max_radius=400),
        warnings=(Note(Reason.WEAK_PARAMETER, "cy is weak", parameters=("cy",)),),
        input={"kind": "images", "used": ["a.png", "b.png"]},
        rms=0.3,
    )
)


def _reads_or_refuses(fn, *args):
    try:
        out = fn(*args)
    except InputError:
        return None
    return out


@pytest.mark.parametrize(
    ("reader", "name"), [(read_calibration, "c.json"), (read_colmap_matches, "database.db")]
)
@FAST
@given(data=st.binary(max_size=400))
def test_random_bytes(tmp_path_factory, reader, name, data):
    p = tmp_path_factory.mktemp("fz") / name
    p.write_bytes(data)
    _reads_or_refuses(reader, p)


@FAST
@given(key=st.sampled_from(sorted(VALID)), value=JSON)
def test_any_field_replaced_by_random_json(tmp_path_factory, key, value):
    p = tmp_path_factory.mktemp("fz") / "c.json"
    p.write_text(json.dumps({**VALID, key: value}))
    out = _reads_or_refuses(read_calibration, p)
    assert out is None or isinstance(out, CalibrationResult)


LINE = st.lists(
    st.one_of(
        st.sampled_from(["PINHOLE", "OPENCV", "SIMPLE_RADIAL", "nan", "-1", "1", "0"]), st.floats().map(repr)
    ),
    max_size=14,
).map(" ".join)


@FAST
@given(
    cameras=st.lists(LINE, max_size=3), images=st.lists(LINE, max_size=4), points=st.lists(LINE, max_size=3)
)
def test_random_colmap_lines(tmp_path_factory, cameras, images, points):
    d = tmp_path_factory.mktemp("fz")
    for name, lines in (("cameras.txt", cameras), ("images.txt", images), ("points3D.txt", points)):
        (d / name).write_text("\n".join(lines) + "\n")
    _reads_or_refuses(read_colmap_model, d)


TEMPLATE = {
    "cameras.txt": "1 OPENCV 64 48 50 51 32.5 24.5 -0.1 0.01 0 0",
    "images.txt": "1 0.9 0.1 0.3 0.2 0.5 -1 2 1 a.png\n10.5 20.5 1 30 40 -1",
    "points3D.txt": "1 0.1 0.2 5 128 128 128 0.5 1 0",
}
TOKEN = st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e400", "x", "", "UNKNOWN", "2", "0.5 0.5"])


@FAST
@given(file=st.sampled_from(sorted(TEMPLATE)), position=st.integers(0, 13), token=TOKEN)
def test_one_token_of_a_valid_model_replaced(tmp_path_factory, file, position, token):
    d = tmp_path_factory.mktemp("fz")
    for name, text in TEMPLATE.items():
        if name == file:
            tok = text.replace("\n", " \n ").split(" ")
            tok[position % len(tok)] = token if tok[position % len(tok)] != "\n" else "\n"
            text = " ".join(tok).replace(" \n ", "\n")
        (d / name).write_text(text + "\n")
    _reads_or_refuses(read_colmap_model, d)
