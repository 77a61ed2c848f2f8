"""``selfcal calibrate`` on the command line: outputs written once, --force, --json, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.cli import build_parser, main
from selfcal.pipeline import CalibrateOptions, CalibrationResult, command
from selfcal.pipeline.options import leaves
from selfcal.reasons import Note, Reason
from selfcal.records import Configuration


@pytest.fixture
def canned(monkeypatch):
    """``calibrate`` replaced by a fixed result: these tests check the command, not the calibration."""
    seen = {}

    def fake(inputs, options=None, *, progress=True):
        seen.update(options.flat(), inputs=inputs, progress=progress)
        return CalibrationResult(
            Intrinsics(500.0, 502.0, 320.0, 240.0),
            (640, 480),
            "moving",
            Configuration.GENERAL,
            stddev={"fx": 1.5, "fy": 1.6, "cx": 0.8, "cy": 0.9},
            poses=((np.eye(3), np.zeros(3)), (np.eye(3), np.array([1.0, 0, 0]))),
            reasons=("because",),
            warnings=(Note(Reason.SKIPPED_INPUT, "skipped bad.png: not a readable image"),),
        )

    monkeypatch.setattr(command, "calibrate", fake)
    return seen


def test_json_output_and_options_reach_calibrate(tmp_path, capsys, canned):
    rc = main(["calibrate", "a.png", "b.png", "--out", str(tmp_path / "o"), "--json", "--no-report",
               "--focal-guess", "480", "--fix-principal-point", "--no-zero-skew", "--aspect", "1.01",
               "--every", "2", "--max-frames", "9", "--mode", "moving"])  # fmt: skip
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert (
        doc["intrinsics"]["fx"] == 500.0 and doc["method"] == "moving" and doc["configuration"] == "GENERAL"
    )
    assert doc["warnings"] == [
        {"code": "skipped-input", "message": "skipped bad.png: not a readable image", "parameters": []}
    ]
    assert (tmp_path / "o" / "calibration.json").is_file() and "opencv.yaml" in doc["outputs"]
    assert canned["inputs"] == ["a.png", "b.png"] and canned["focal_guess"] == 480.0
    assert canned["fix_principal_point"] and not canned["zero_skew"] and canned["aspect"] == 1.01
    assert canned["every"] == 2 and canned["max_frames"] == 9 and not canned["progress"]
    assert canned["mode"] == "moving" and canned["features"] == "sift" and canned["seed"] == 0


def test_every_option_has_a_flag_and_every_flag_an_option():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    parser = sub.choices["calibrate"]
    flags = {a.dest for a in parser._actions if a.dest != "help"}
    options = {leaf.name for leaf in leaves()}
    assert flags - set(command.COMMAND_FLAGS) == options
    assert options == set(CalibrateOptions().flat())
    # the defaults of the flags are the options' defaults, and their help is the option's doc
    args = parser.parse_args(["x.png", "--out", "o"])
    assert command.options_from_args(args) == CalibrateOptions()
    helps = {a.dest: a.help for a in parser._actions}
    assert all(helps[leaf.name].startswith(leaf.doc) for leaf in leaves())


def test_existing_outputs_are_kept_unless_force(tmp_path, capsys, canned):
    out = tmp_path / "o"
    assert main(["calibrate", "x.png", "--out", str(out), "--quiet", "--no-report"]) == 0
    before = (out / "calibration.json").read_text()
    assert main(["calibrate", "x.png", "--out", str(out), "--quiet", "--no-report"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already exists: use --force" in err[0]
    assert (out / "calibration.json").read_text() == before
    assert main(["calibrate", "x.png", "--out", str(out), "--quiet", "--no-report", "--force"]) == 0


def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    out = tmp_path / "o"
    assert main(["calibrate", str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("selfcal: error:") and "bad.png" in err[0]
    assert not out.exists()


def test_end_to_end_from_a_correspondence_file(tmp_path, capsys, moving_small):
    obs = moving_small.observations_true
    tracks = [[None if np.isnan(p[0]) else p.tolist() for p in obs[:, n]] for n in range(obs.shape[1])]
    src = tmp_path / "tracks.json"
    src.write_text(json.dumps({"image_size": [400, 300], "tracks": tracks}))
    out = tmp_path / "o"
    assert main(["calibrate", str(src), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert abs(doc["intrinsics"]["fx"] / moving_small.K.fx - 1) < 0.01
    written = json.loads((out / "calibration.json").read_text())
    assert abs(written["intrinsics"]["fx"] - doc["intrinsics"]["fx"]) < 1e-9
    assert (out / "report.html").is_file()
