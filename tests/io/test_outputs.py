"""write_outputs: every file at once, nothing overwritten without force, nothing at all when one fails."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest

from selfcal.errors import InputError
from selfcal.io import OUTPUT_FILES, outputs, read_calibration, write_outputs
from selfcal.reasons import Reason


def _tree(d):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.is_file())


def test_writes_every_output(moving_result, tmp_path):
    out = tmp_path / "calib"
    paths = write_outputs(moving_result, out)
    assert sorted(paths) == sorted(OUTPUT_FILES)
    assert _tree(out) == sorted(OUTPUT_FILES)
    assert read_calibration(paths["calibration.json"]).intrinsics == moving_result.intrinsics
    fs = cv2.FileStorage(str(paths["opencv.yaml"]), cv2.FILE_STORAGE_READ)
    assert fs.getNode("camera_matrix").mat()[0, 0] == moving_result.intrinsics.fx
    fs.release()
    images = (out / "colmap" / "images.txt").read_text()
    assert sum(f" {n}\n" in images for n in moving_result.diagnostics.names) == len(moving_result.poses)
    assert paths["report.html"].read_text(encoding="utf-8").startswith("<!DOCTYPE html>")


def test_minimal_result_without_report(minimal_result, tmp_path):
    paths = write_outputs(minimal_result, tmp_path, report=False)
    assert "report.html" not in paths and not (tmp_path / "report.html").exists()
    assert json.loads(paths["calibration.json"].read_text())["poses"] is None


def test_no_overwrite_without_force(minimal_result, moving_result, tmp_path):
    write_outputs(minimal_result, tmp_path, report=False)
    before = {n: (tmp_path / n).read_bytes() for n in _tree(tmp_path)}
    with pytest.raises(InputError, match="refusing to overwrite existing output .*calibration.json"):
        write_outputs(moving_result, tmp_path)
    assert {n: (tmp_path / n).read_bytes() for n in _tree(tmp_path)} == before  # and no report.html appeared
    write_outputs(moving_result, tmp_path, force=True)
    assert read_calibration(tmp_path / "calibration.json").intrinsics == moving_result.intrinsics
    assert (tmp_path / "report.html").is_file()


def test_a_single_existing_file_blocks_everything(minimal_result, tmp_path):
    (tmp_path / "colmap").mkdir()
    (tmp_path / "colmap" / "points3D.txt").write_text("the user's own model")
    with pytest.raises(InputError, match="points3D.txt"):
        write_outputs(minimal_result, tmp_path)
    assert _tree(tmp_path) == ["colmap/points3D.txt"]


def test_no_partial_outputs_when_a_writer_fails(moving_result, tmp_path, monkeypatch):
    def broken(result):
        def write(path):
            raise InputError("cv2.FileStorage failed")

        return write

    monkeypatch.setattr(outputs, "opencv_writer", broken)
    out = tmp_path / "new" / "calib"
    with pytest.raises(InputError, match="FileStorage failed"):
        write_outputs(moving_result, out)
    assert list(tmp_path.iterdir()) == []  # not even the directories


def test_no_partial_outputs_when_the_report_fails(moving_result, tmp_path, monkeypatch):
    def broken(result):
        raise RuntimeError("report crashed")

    monkeypatch.setattr(outputs, "render_html", broken)
    with pytest.raises(RuntimeError, match="report crashed"):
        write_outputs(moving_result, tmp_path)
    assert _tree(tmp_path) == []


def test_unwritable_directory(minimal_result, tmp_path):
    (tmp_path / "file").write_text("not a directory")
    with pytest.raises(InputError, match="cannot create output directory"):
        write_outputs(minimal_result, tmp_path / "file" / "calib")


def test_not_a_result(tmp_path):
    with pytest.raises(InputError, match="needs a CalibrationResult"):
        write_outputs({"fx": 1.0}, tmp_path)


@pytest.mark.parametrize(
    ("pose", "match"),
    [
        ((np.full((3, 3), np.nan), np.zeros(3)), r"result\.poses\[1\]\.R contains non-finite"),
        ((2 * np.eye(3), np.zeros(3)), r"result\.poses\[1\]\.R is not a rotation"),
        ((np.eye(3), np.zeros(2)), r"result\.poses\[1\]\.t must have shape \(3,\)"),
        ("R", "sequence of \\(R, t\\) pairs"),
    ],
)
def test_bad_pose_is_named_and_nothing_written(minimal_result, tmp_path, pose, match):
    bad = dataclasses.replace(minimal_result, poses=((np.eye(3), np.zeros(3)), pose))
    with pytest.raises(InputError, match=match):
        write_outputs(bad, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_refusal_writes_nothing(real_refused, tmp_path):
    """The real refusal: the CLI names the reason in one line, exits non-zero and leaves no file behind."""
    import cv2

    from selfcal.cli import main

    src = tmp_path / "photos"
    src.mkdir()
    for k, img in enumerate(real_refused.images):
        cv2.imwrite(str(src / f"view_{k}.png"), img)
    out = tmp_path / "calib"
    code = main(["calibrate", str(src), "--out", str(out), "--max-features", "2000"])
    assert code != 0
    assert not out.exists()
    assert real_refused.error.code is Reason.PURE_TRANSLATION
