"""calibration.json: round trips of full, zooming and minimal results; the validating reader's messages."""

from __future__ import annotations

import json

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.errors import InputError
from selfcal.io import SCHEMA, calibration_to_dict, read_calibration, write_calibration
from selfcal.io.radial_fit import sample_radial
from selfcal.pipeline import CalibrationResult


def _roundtrip(result, tmp_path):
    return read_calibration(write_calibration(result, tmp_path / "calibration.json"))


def test_full_roundtrip(moving_result, tmp_path):
    back = _roundtrip(moving_result, tmp_path)
    assert back.intrinsics == moving_result.intrinsics
    np.testing.assert_array_equal(back.covariance, moving_result.covariance)
    assert back.stddev == moving_result.stddev
    assert len(back.poses) == len(moving_result.poses)
    for (R, t), (R0, t0) in zip(back.poses, moving_result.poses, strict=True):
        np.testing.assert_array_equal(R, R0)
        np.testing.assert_array_equal(t, t0)
    for name in ("method", "configuration", "reasons", "warnings", "input", "rms", "image_size"):
        assert getattr(back, name) == getattr(moving_result, name), name
    radii, values = sample_radial(moving_result.distortion, moving_result.image_size)
    np.testing.assert_array_equal(back.distortion.center, moving_result.distortion.center)
    np.testing.assert_array_equal(back.distortion.f(radii), values)
    assert back.frames is None and back.points is None and back.diagnostics == {}


def test_zoom_roundtrip_first_frame_is_the_intrinsics(zoom_result, tmp_path):
    doc = calibration_to_dict(zoom_result)
    assert doc["intrinsics"] == doc["frames"][0] == zoom_result.frames[0].to_dict()
    assert len(doc["frames"]) == 6
    back = _roundtrip(zoom_result, tmp_path)
    assert back.frames == zoom_result.frames


def test_minimal_roundtrip_and_document_layout(minimal_result, tmp_path):
    path = write_calibration(minimal_result, tmp_path / "c.json")
    doc = json.loads(path.read_text())
    assert doc["schema"] == SCHEMA == "selfcal.calibration/1"
    assert set(doc["intrinsics"]) == {"fx", "fy", "cx", "cy", "skew"}
    assert doc["covariance"] is None and doc["distortion"] is None and doc["poses"] is None
    assert doc["image_size"] == {"width": 640, "height": 480}
    np.testing.assert_array_equal(doc["K"], minimal_result.intrinsics.K)
    back = read_calibration(path)
    assert back == minimal_result  # every field equal, no optional field invented


def test_distortion_carries_its_opencv_fit(moving_result):
    d = calibration_to_dict(moving_result)["distortion"]
    assert d["opencv"]["model"] == "plumb_bob"
    assert d["opencv"]["rms_px"] < 0.01 and len(d["opencv"]["coefficients"]) == 5
    assert len(d["radii"]) == len(d["f"]) > 100


def test_nan_is_refused_not_written(minimal_result, tmp_path):
    bad = CalibrationResult(**{**minimal_result.__dict__, "rms": float("nan")})
    with pytest.raises(InputError, match=r"result\.rms is not finite"):
        write_calibration(bad, tmp_path / "c.json")
    assert not (tmp_path / "c.json").exists()


def test_unserialisable_input_is_named(minimal_result):
    bad = CalibrationResult(**{**minimal_result.__dict__, "input": {"camera": object()}})
    with pytest.raises(InputError, match=r"result\.input\.camera has a value of type object"):
        calibration_to_dict(bad)


def test_not_a_result():
    with pytest.raises(InputError, match="expected a CalibrationResult"):
        calibration_to_dict({"fx": 1})


def _doc(minimal_result, **changes):
    d = calibration_to_dict(minimal_result)
    d.update(changes)
    return d


def _broken(tmp_path, doc):
    p = tmp_path / "c.json"
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return p


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"schema": "selfcal.calibration/2"}, "unsupported schema 'selfcal.calibration/2'"),
        ({"intrinsics": {"fx": 1, "fy": 1, "cx": 0, "cy": 0}}, "intrinsics is missing skew"),
        ({"intrinsics": {"fx": "a", "fy": 1, "cx": 0, "cy": 0, "skew": 0}}, "must be numbers"),
        ({"intrinsics": {"fx": 0, "fy": 1, "cx": 0, "cy": 0, "skew": 0}}, "focal lengths must be non-zero"),
        ({"image_size": {"width": 0, "height": 4}}, "positive integer width and height"),
        ({"covariance": {"parameters": ["fx"], "matrix": [[1]]}}, "covariance must list parameters"),
        (
            {"covariance": {"parameters": ["fx", "fy", "cx", "cy", "skew"], "matrix": [[1, 2]]}},
            r"covariance\.matrix must have shape \(5, 5\)",
        ),
        ({"stddev": {"fx": -1}}, "non-negative"),
        (
            {"poses": [{"R": [[2, 0, 0], [0, 1, 0], [0, 0, 1]], "t": [0, 0, 0]}]},
            r"poses\[0\]\.R is not a rotation",
        ),
        ({"poses": [{"R": np.eye(3).tolist(), "t": [0, 0]}]}, r"poses\[0\]\.t must have shape \(3,\)"),
        ({"frames": []}, "frames must be a non-empty list"),
        (
            {"distortion": {"center": [1, 2], "radii": [0, 0], "f": [1, 1]}},
            "radii must be at least 2 increasing",
        ),
        (
            {"distortion": {"center": [1], "radii": [0, 1], "f": [1, 1]}},
            r"distortion\.center must have shape",
        ),
        ({"warnings": "none"}, "warnings must be a list of strings"),
        ({"rms": -1}, "rms must be a non-negative number"),
        ({"method": 3}, "field 'method' must be str"),
    ],
)
def test_reader_names_the_problem(minimal_result, tmp_path, change, match):
    with pytest.raises(InputError, match=match):
        read_calibration(_broken(tmp_path, _doc(minimal_result, **change)))


def test_reader_missing_field(minimal_result, tmp_path):
    d = _doc(minimal_result)
    del d["configuration"]
    with pytest.raises(InputError, match="missing required field 'configuration'"):
        read_calibration(_broken(tmp_path, d))


@pytest.mark.parametrize(
    ("text", "match"), [("{not json", "not valid JSON"), ("[1, 2]", "top level must be an object")]
)
def test_reader_bad_files(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        read_calibration(_broken(tmp_path, text))


def test_reader_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read .*nope.json"):
        read_calibration(tmp_path / "nope.json")


def test_write_refuses_overwrite(minimal_result, tmp_path):
    p = write_calibration(minimal_result, tmp_path / "c.json")
    other = CalibrationResult(Intrinsics(1, 1, 0, 0), (10, 10), "m", "GENERAL")
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_calibration(other, p)
    assert read_calibration(p) == minimal_result
    write_calibration(other, p, force=True)
    assert read_calibration(p) == other


@pytest.mark.parametrize("kind", ["polynomial", "discrete"])
def test_radial_model_comes_back_as_itself(minimal_result, tmp_path, kind):
    from selfcal.distortion import RadialModel

    if kind == "polynomial":
        m = RadialModel.polynomial((320.0, 240.0), [700.0, 0.0, -2e-4, 0.0, 1e-10], max_radius=380)
    else:
        m = RadialModel.discrete((321.0, 239.0), 700.0 - 1e-3 * np.arange(401.0) ** 1.5, step=1.0)
    r = CalibrationResult(**{**minimal_result.__dict__, "distortion": m})
    back = _roundtrip(r, tmp_path)
    assert isinstance(back.distortion, RadialModel) and back.distortion.kind == kind
    radii = np.linspace(0, m.max_radius, 57)
    np.testing.assert_array_equal(back.distortion.f(radii), m.f(radii))
    np.testing.assert_array_equal(back.distortion.center, m.center)
    doc = calibration_to_dict(r)["distortion"]
    assert doc["radii"][-1] == pytest.approx(min(m.max_radius, np.hypot(330, 250)))  # sampled where trusted


def test_distortion_from_samples_when_native_is_absent(moving_result, tmp_path):
    doc = calibration_to_dict(moving_result)
    del doc["distortion"]["native"]
    p = tmp_path / "c.json"
    p.write_text(json.dumps(doc))
    back = read_calibration(p).distortion
    r = np.linspace(0, 390, 50)
    assert np.abs(back.f(r) - moving_result.distortion.f(r)).max() < 0.05
