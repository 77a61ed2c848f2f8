"""One sequence as a worker runs it, here in-process: the outputs and the completion marker, written last;
what counts as complete for a rerun; a folder of outputs no batch finished is not replaced."""

from __future__ import annotations

import json

import pytest

from selfcal.batch import MARKER, Sequence, completed, run_sequence, write_summary
from selfcal.io import read_calibration

from .conftest import TRUE_FX


def test_ok_writes_outputs_then_marker_and_is_complete(inputs, tmp_path):
    seq = Sequence("pan0", (str(inputs["pan0"]),))
    rec = run_sequence(seq, tmp_path, report=False)
    assert rec.status == "ok" and rec.method == "rotating"
    assert rec.fx == pytest.approx(TRUE_FX, rel=0.02)
    assert 0 < rec.fx_sd < 5  # 0.3 px of noise on 150 points
    folder = tmp_path / "pan0"
    assert read_calibration(folder / "calibration.json").intrinsics.fx == pytest.approx(rec.fx)
    marker = json.loads((folder / MARKER).read_text())
    assert marker["record"]["status"] == "ok" and marker["inputs"] == [str(inputs["pan0"])]
    assert len(rec.outputs) == 5 and all((folder / name).is_file() for name in rec.outputs)
    again = completed(seq, tmp_path)
    assert again.skipped and again.fx == rec.fx
    # other options, or an output gone: to be redone
    assert completed(Sequence("pan0", seq.inputs, {"threshold": 2.0}), tmp_path) is None
    (folder / "opencv.yaml").unlink()
    assert completed(seq, tmp_path) is None


def test_refusal_is_complete_and_failure_is_not(inputs, tmp_path):
    still = run_sequence(Sequence("still", (str(inputs["still"]),)), tmp_path, report=False)
    assert still.status == "refused" and still.code and still.reason
    assert completed(Sequence("still", (str(inputs["still"]),)), tmp_path).status == "refused"
    bad = run_sequence(Sequence("corrupt", (str(inputs["corrupt"]),)), tmp_path, report=False)
    assert bad.status == "failed" and bad.code == "input-error" and "corrupt.json" in bad.reason
    assert not (tmp_path / "corrupt" / MARKER).exists()
    assert completed(Sequence("corrupt", (str(inputs["corrupt"]),)), tmp_path) is None
    paths = write_summary([still, bad], tmp_path, finished=True)
    assert [p.name for p in paths] == ["summary.csv", "summary.json", "index.html"]
    rows = (tmp_path / "summary.csv").read_text().splitlines()
    assert rows[1].startswith("still,refused,") and rows[2].startswith("corrupt,failed,")


def test_outputs_not_written_by_a_batch_are_kept(inputs, tmp_path):
    folder = tmp_path / "pan0"
    folder.mkdir()
    (folder / "calibration.json").write_text("mine")
    rec = run_sequence(Sequence("pan0", (str(inputs["pan0"]),)), tmp_path, report=False)
    assert rec.status == "failed" and "use --force" in rec.reason
    assert (folder / "calibration.json").read_text() == "mine" and not (folder / MARKER).exists()
    rec = run_sequence(Sequence("pan0", (str(inputs["pan0"]),)), tmp_path, report=False, force=True)
    assert rec.status == "ok" and (folder / "calibration.json").read_text() != "mine"
