"""The CLI shell: errors reach the user as one line and a non-zero exit, never a traceback; messages name the
flags; ``--json`` prints the failure as JSON too; ``--out`` and the inputs are checked before the work."""

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from selfcal import DegenerateError, cli
from selfcal.pipeline import command
from selfcal.reasons import Reason


def test_no_command_prints_help(capsys):
    assert cli.main([]) == 0
    assert "usage: selfcal" in capsys.readouterr().out


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("selfcal ")


@pytest.mark.parametrize(
    "error, code, text",
    [
        (DegenerateError("pure rotation: no epipolar geometry"), 2, "selfcal: error: pure rotation"),
        (OSError("disk full"), 1, "selfcal: error: disk full"),
        (RuntimeError("boom"), 3, "internal error (RuntimeError): boom"),
    ],
)
def test_errors_are_one_line(monkeypatch, capsys, error, code, text):
    def fail(_args):
        raise error

    parser = cli.build_parser()
    args = parser.parse_args(["demo"])
    args.func = fail
    monkeypatch.setattr(cli, "build_parser", lambda: _FixedParser(args))
    assert cli.main(["demo"]) == code
    err = capsys.readouterr().err
    assert text in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_broken_pipe_is_quiet(monkeypatch, capsys):
    def fail(_args):
        raise BrokenPipeError(32, "Broken pipe")

    args = cli.build_parser().parse_args(["demo"])
    args.func = fail
    monkeypatch.setattr(cli, "build_parser", lambda: _FixedParser(args))
    assert cli.main(["demo"]) == 0
    assert capsys.readouterr().err == ""


class _FixedParser:
    def __init__(self, args):
        self._args = args

    def parse_args(self, argv):
        return self._args

    def print_help(self):  # pragma: no cover - not reached
        pass


def _run(argv, capsys):
    """``selfcal argv``: (exit code, stdout, stderr lines)."""
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err.splitlines()


@pytest.fixture
def matches(tmp_path):
    p = tmp_path / "m.json"
    p.write_text(
        json.dumps({"image_size": [64, 48], "matches": [{"i": 0, "j": 1, "x1": [[1, 2]], "x2": [[2, 2]]}]})
    )
    return p


def test_seed_minus_one_is_an_input_error(tmp_path, capsys, matches):
    out = tmp_path / "o"
    code, _, err = _run(["calibrate", str(matches), "--out", str(out), "--seed", "-1"], capsys)
    assert code == 2 and err == ["selfcal: error: --seed must be a non-negative integer, got -1"]
    assert not out.exists()


def test_usage_errors_are_one_line(capsys):
    code, _, err = _run(["calibrate", "x.png", "--out", "o", "--aspect", "wide"], capsys)
    assert code == 2 and len(err) == 1
    assert err[0].startswith("selfcal calibrate: error: argument --aspect: invalid float value: 'wide'")


def test_failure_with_json_prints_the_error_as_json(tmp_path, capsys, matches):
    out = tmp_path / "o"
    code, stdout, err = _run(
        ["calibrate", str(matches), "--out", str(out), "--json", "--image-size", "640", "480"], capsys
    )
    assert code == 2 and len(err) == 1
    doc = json.loads(stdout)
    assert doc["error"]["code"] == "input-error" and doc["error"]["parameters"] == []
    # the message names the flag the user typed, not the library's parameter
    assert "the file gives the image size 64x48, --image-size 640 480 says 640x480" in doc["error"]["message"]
    assert err[0] == f"selfcal: error: {doc['error']['message']}"
    code, stdout, _ = _run(["calibrate", "x.png", "--out", str(out), "--json", "--every", "two"], capsys)
    assert code == 2 and json.loads(stdout)["error"]["code"] == "usage-error"


def test_refusals_name_flags_and_carry_their_code(monkeypatch, tmp_path, capsys):
    def refuse(*_a, **_k):
        raise DegenerateError(
            "the views do not determine cx, cy: hold them (fix_principal_point=True) or give focal_guess=800",
            code=Reason.UNDETERMINED_PARAMETER,
            parameters=("cx", "cy"),
        )

    monkeypatch.setattr(command, "calibrate", refuse)
    code, stdout, err = _run(["calibrate", "x.png", "--out", str(tmp_path / "o"), "--json"], capsys)
    assert code == 2
    assert err == [
        "selfcal: error: the views do not determine cx, cy: hold them (--fix-principal-point) or give "
        "--focal-guess 800"
    ]
    assert json.loads(stdout) == {
        "error": {
            "code": "undetermined-parameter",
            "message": err[0][len("selfcal: error: ") :],
            "parameters": ["cx", "cy"],
        }
    }


def test_out_is_checked_before_the_work(monkeypatch, tmp_path, capsys):
    called = []
    monkeypatch.setattr(command, "calibrate", lambda *a, **k: called.append(a))
    blocker = tmp_path / "file.txt"
    blocker.write_text("in the way")
    code, _, err = _run(["calibrate", "x.png", "--out", str(blocker / "sub" / "o")], capsys)
    assert code == 2 and err == [f"selfcal: error: --out {blocker / 'sub' / 'o'}: {blocker} is not a folder"]
    code, _, err = _run(["calibrate", "x.png", "--out", str(blocker)], capsys)
    assert code == 2 and "exists and is not a folder" in err[0]
    if os.access("/sys", os.W_OK) and os.path.isdir("/sys"):
        probe = Path("/sys") / "selfcal-out"
        code, _, err = _run(["calibrate", "x.png", "--out", str(probe)], capsys)
        if code == 2:  # a read-only file system even for root
            assert err[0].startswith(f"selfcal: error: --out {probe}: cannot create files in /sys")
            assert not probe.exists()
    assert called == [] and sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_input_that_is_not_a_file_fails_fast(tmp_path, capsys):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    fifo = tmp_path / "shot.jpg"
    os.mkfifo(fifo)
    code, _, err = _run(["calibrate", str(fifo), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and err == [
        f"selfcal: error: {fifo}: not a regular file or folder: only files and folders are read"
    ]
    code, _, err = _run(["calibrate", "/dev/zero", "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "/dev/zero: not a regular file" in err[0]


def test_recursive_flag_reaches_the_options(tmp_path, capsys):
    parser = cli.build_parser()
    args = parser.parse_args(["calibrate", str(tmp_path), "--out", "o", "--recursive"])
    assert command.options_from_args(args).input.recursive
    (tmp_path / "cam0").mkdir()
    cv2.imwrite(str(tmp_path / "cam0" / "a.png"), np.zeros((16, 16), np.uint8))
    code, _, err = _run(["calibrate", str(tmp_path), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and err[0].endswith(
        "folder holds no image files, its subfolders do (cam0): pass --recursive to read them"
    )
