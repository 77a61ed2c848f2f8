"""calibration.json: round trips of the real moving and zooming results and a minimal one; schema /2's layout
(warnings with codes, rms with its unit, determinacy, centre); /1 files still read; the reader's messages."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.determinacy import Determinacy
from selfcal.distortion.sampling import sample_radial
from selfcal.errors import InputError
from selfcal.io import SCHEMA, calibration_to_dict, read_calibration, write_calibration
from selfcal.reasons import Note, Reason
from selfcal.records import CalibrationResult, Configuration


def _roundtrip(result, tmp_path):
    return read_calibration(write_calibration(result, tmp_path / "calibration.json"))


def test_full_roundtrip(moving_result, tmp_path):
    back = _roundtrip(moving_result, tmp_path)
    assert back.intrinsics == moving_result.intrinsics
    np.testing.assert_array_equal(back.covariance, moving_result.covariance)
    assert back.stddev == moving_result.stddev and back.stddev  # the real run has a covariance
    assert back.determinacy == moving_result.determinacy and set(back.determinacy) == set(back.stddev)
    assert len(back.poses) == len(moving_result.poses) >= 4
    for (R, t), (R0, t0) in zip(back.poses, moving_result.poses, strict=True):
        np.testing.assert_array_equal(R, R0)
        np.testing.assert_array_equal(t, t0)
    for name in ("method", "configuration", "reasons", "warnings", "input", "rms", "image_size"):
        assert getattr(back, name) == getattr(moving_result, name), name
    assert back.method == "moving" and back.configuration is Configuration.GENERAL
    assert [w.code for w in back.warnings] == [w.code for w in moving_result.warnings]
    assert back.frames is None and back.points is None and back.distortion is None
    assert back.diagnostics.pairs == () and back.diagnostics.residuals is None  # not stored in the file


def test_lens_roundtrip(lens_result, tmp_path):
    back = _roundtrip(lens_result, tmp_path)
    radii, values = sample_radial(lens_result.distortion, lens_result.image_size)
    np.testing.assert_array_equal(back.distortion.centre, lens_result.distortion.centre)
    np.testing.assert_array_equal(back.distortion.f(radii), values)
    doc = calibration_to_dict(lens_result)["distortion"]
    assert doc["centre"] == list(lens_result.distortion.centre) and "center" not in doc
    assert "centre" in doc["native"] and "center" not in doc["native"]


def test_radial_lens_roundtrip(webcam_result, tmp_path):
    r = webcam_result
    doc = calibration_to_dict(r)["lens"]
    assert doc["model"] == "RADIAL3" and doc["colmap_id"] == 6  # the webcam's k1, k2, k3
    k1, k2, k3 = r.lens.params
    assert doc["params"] == {"k1": k1, "k2": k2, "k3": k3}
    assert doc["opencv"] == [k1, k2, 0.0, 0.0, k3]
    assert doc["stddev"] == r.lens.stddev and 0 < doc["stddev"]["k1"] < 0.02
    assert doc["reasons"] == list(r.lens.reasons) and "BIC" in doc["reasons"][0]
    back = _roundtrip(r, tmp_path).lens
    assert (back.model, back.params, back.reasons) == (r.lens.model, r.lens.params, r.lens.reasons)
    np.testing.assert_array_equal(back.covariance, r.lens.covariance)  # the k1-k2 correlation too
    assert back.stddev == r.lens.stddev and back.opencv == r.lens.opencv


def test_lens_without_covariance_reads_its_stddev(webcam_result, tmp_path):
    d = calibration_to_dict(webcam_result)
    d["lens"]["covariance"] = None
    back = read_calibration(_broken(tmp_path, d)).lens
    assert back.stddev == pytest.approx(webcam_result.lens.stddev, rel=1e-12)


def test_no_lens_reads_back_as_none(moving_result, minimal_result, tmp_path):
    assert calibration_to_dict(minimal_result)["lens"] is None
    assert _roundtrip(minimal_result, tmp_path).lens is None
    d = calibration_to_dict(minimal_result)
    del d["lens"]  # a /2 file written before the lens was
    assert read_calibration(_broken(tmp_path, d)).lens is None


def test_schema_2_layout(moving_result):
    doc = calibration_to_dict(moving_result)
    assert doc["schema"] == "selfcal.calibration/2"
    assert doc["configuration"] == "GENERAL" and doc["method"] == "moving"
    assert doc["rms"]["value"] == moving_result.rms and doc["rms"]["unit"] == "px"
    assert "reprojection error" in doc["rms"]["definition"]
    assert doc["determinacy"] == {k: Determinacy(v).name for k, v in moving_result.determinacy.items()}
    assert doc["warnings"] == [w.to_dict() for w in moving_result.warnings]


def test_warnings_keep_their_codes(minimal_result, tmp_path):
    notes = (
        Note(Reason.WEAK_PARAMETER, "cy is weakly determined (±14 px)", parameters=("cy",)),
        Note(Reason.FALLBACK, "the Kruppa equations failed; started from the focal guess"),
    )
    r = dataclasses.replace(minimal_result, warnings=notes, determinacy={"cy": Determinacy.WEAK})
    doc = calibration_to_dict(r)
    assert doc["warnings"][0] == {
        "code": "weak-parameter",
        "message": "cy is weakly determined (±14 px)",
        "parameters": ["cy"],
    }
    back = _roundtrip(r, tmp_path)
    assert [(w.code, w.parameters, str(w)) for w in back.warnings] == [
        (w.code, w.parameters, str(w)) for w in notes
    ]
    assert back.determinacy == {"cy": Determinacy.WEAK}


def test_reads_schema_1(minimal_result, lens_result, tmp_path):
    """A /1 file as selfcal 0.1 wrote it: bare warnings, a bare rms, a long method label, "center"."""
    doc = calibration_to_dict(lens_result)
    doc.update(
        schema="selfcal.calibration/1",
        method="moving: kruppa + global refinement + bundle adjustment",
        warnings=["img_07.jpg was skipped"],
        rms=0.42,
    )
    del doc["determinacy"]
    dist = doc["distortion"]
    dist["center"] = dist.pop("centre")
    dist["native"]["center"] = dist["native"].pop("centre")
    back = read_calibration(_broken(tmp_path, doc))
    assert back.method == "moving" and back.rms == 0.42 and back.determinacy == {}
    assert back.warnings == ("img_07.jpg was skipped",) and back.warnings[0].code is Reason.OTHER
    np.testing.assert_array_equal(back.distortion.centre, lens_result.distortion.centre)
    del dist["native"]  # through the samples
    back = read_calibration(_broken(tmp_path, doc))
    np.testing.assert_allclose(back.distortion.centre, lens_result.distortion.centre)


def test_zoom_roundtrip_first_frame_is_the_intrinsics(zoom_result, tmp_path):
    doc = calibration_to_dict(zoom_result)
    assert doc["intrinsics"] == doc["frames"][0] == zoom_result.frames[0].to_dict()
    assert len(doc["frames"]) == len(zoom_result.frames) == 6
    assert doc["method"] == "rotating" and "transfer error" in doc["rms"]["definition"]
    back = _roundtrip(zoom_result, tmp_path)
    assert back.frames == zoom_result.frames and back.configuration is zoom_result.configuration


def test_minimal_roundtrip_and_document_layout(minimal_result, tmp_path):
    path = write_calibration(minimal_result, tmp_path / "c.json")
    doc = json.loads(path.read_text())
    assert doc["schema"] == SCHEMA == "selfcal.calibration/2"
    assert set(doc["intrinsics"]) == {"fx", "fy", "cx", "cy", "skew"}
    assert doc["covariance"] is None and doc["distortion"] is None and doc["poses"] is None
    assert doc["image_size"] == {"width": 640, "height": 480}
    np.testing.assert_array_equal(doc["K"], minimal_result.intrinsics.K)
    back = read_calibration(path)
    assert back == minimal_result  # every field equal, no optional field invented


def test_distortion_carries_its_opencv_fit(lens_result):
    d = calibration_to_dict(lens_result)["distortion"]
    assert d["opencv"]["model"] == "plumb_bob"
    assert d["opencv"]["rms_px"] < 0.01 and len(d["opencv"]["coefficients"]) == 5
    assert len(d["radii"]) == len(d["f"]) > 100


def test_nan_is_refused_not_written(minimal_result, tmp_path):
    bad = dataclasses.replace(minimal_result, rms=float("nan"))
    with pytest.raises(InputError, match=r"result\.rms\.value is not finite"):
        write_calibration(bad, tmp_path / "c.json")
    assert not (tmp_path / "c.json").exists()


def test_unserialisable_input_is_named(minimal_result):
    bad = dataclasses.replace(minimal_result, input={"camera": object()})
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
        ({"schema": "selfcal.calibration/3"}, "unsupported schema 'selfcal.calibration/3'"),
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
            {"distortion": {"centre": [1, 2], "radii": [0, 0], "f": [1, 1]}},
            "radii must be at least 2 increasing",
        ),
        (
            {"distortion": {"centre": [1], "radii": [0, 1], "f": [1, 1]}},
            r"distortion\.centre must have shape",
        ),
        ({"warnings": "none"}, "warnings must be a list of objects with code"),
        ({"warnings": [{"code": "nope", "message": "x"}]}, r"warnings\[0\]\.code must be one of"),
        ({"rms": -1}, "rms must be an object with value, unit 'px'"),
        ({"rms": {"value": -1, "unit": "px"}}, "rms must be a non-negative number"),
        ({"method": 3}, "field 'method' must be str"),
        ({"method": "moving: kruppa"}, "method must be one of"),
        ({"configuration": "General"}, "configuration must be one of"),
        ({"determinacy": {"fx": "SURE"}}, "a level must be one of"),
        ({"lens": {"model": "FISHEYE", "params": {}}}, r"lens\.model must be one of"),
        ({"lens": {"model": "RADIAL", "params": {"k1": -0.1}}}, r"lens\.params must map \['k1', 'k2'\]"),
        ({"lens": {"model": "SIMPLE_RADIAL", "params": {"k1": "a"}}}, "to finite numbers"),
        ({"lens": {"model": "SIMPLE_RADIAL", "params": {"k1": -0.1}, "colmap_id": 3}}, "is COLMAP model 2"),
        (
            {"lens": {"model": "SIMPLE_RADIAL", "params": {"k1": -0.1}, "opencv": [-0.2, 0, 0, 0, 0]}},
            r"lens\.opencv .* does not match",
        ),
        (
            {
                "lens": {
                    "model": "SIMPLE_RADIAL",
                    "params": {"k1": -0.1},
                    "covariance": {"parameters": ["k2"]},
                }
            },
            r"lens\.covariance must list parameters \['k1'\]",
        ),
        ({"lens": {"model": "SIMPLE_RADIAL", "params": {"k1": -0.1}, "stddev": {"k1": -1}}}, "non-negative"),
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
    other = CalibrationResult(Intrinsics(1, 1, 0, 0), (10, 10), "rotating", Configuration.PANORAMIC)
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
    r = dataclasses.replace(minimal_result, distortion=m)
    back = _roundtrip(r, tmp_path)
    assert isinstance(back.distortion, RadialModel) and back.distortion.kind == kind
    radii = np.linspace(0, m.max_radius, 57)
    np.testing.assert_array_equal(back.distortion.f(radii), m.f(radii))
    np.testing.assert_array_equal(back.distortion.centre, m.centre)
    doc = calibration_to_dict(r)["distortion"]
    assert doc["radii"][-1] == pytest.approx(min(m.max_radius, np.hypot(330, 250)))  # sampled where trusted


def test_distortion_from_samples_when_native_is_absent(lens_result, tmp_path):
    doc = calibration_to_dict(lens_result)
    del doc["distortion"]["native"]
    back = read_calibration(_broken(tmp_path, doc)).distortion
    r = np.linspace(0, 390, 50)
    assert np.abs(back.f(r) - lens_result.distortion.f(r)).max() < 0.05
