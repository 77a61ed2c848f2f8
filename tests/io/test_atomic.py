"""write_atomically: all files or none, no overwrite without force, clear errors for unwritable places."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from selfcal.errors import InputError
from selfcal.io import atomic, write_outputs
from selfcal.io.atomic import write_atomically


def _listing(d):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def test_writes_every_kind_of_content(tmp_path):
    def write(p):
        p.write_bytes(b"from a callable")

    out = write_atomically(
        {tmp_path / "a.txt": "héllo", tmp_path / "b.bin": b"\x00\x01", tmp_path / "s/c.yaml": write}
    )
    assert [p.name for p in out] == ["a.txt", "b.bin", "c.yaml"]
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "héllo"
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "s/c.yaml").read_bytes() == b"from a callable"
    assert _listing(tmp_path) == ["a.txt", "b.bin", "s", "s/c.yaml"]  # no temporaries left


def test_callable_gets_a_temporary_with_the_target_suffix(tmp_path):
    seen = []
    write_atomically({tmp_path / "opencv.yaml": lambda p: (seen.append(p), p.write_text("x"))})
    assert seen[0].suffix == ".yaml" and seen[0].parent == tmp_path and seen[0].name != "opencv.yaml"


def test_refuses_to_overwrite_without_force_and_writes_nothing(tmp_path):
    (tmp_path / "b.txt").write_text("user's file")
    with pytest.raises(InputError, match=r"refusing to overwrite existing output .*b\.txt.*force"):
        write_atomically({tmp_path / "a.txt": "new", tmp_path / "b.txt": "new"})
    assert (tmp_path / "b.txt").read_text() == "user's file"
    assert _listing(tmp_path) == ["b.txt"]


def test_force_replaces(tmp_path):
    (tmp_path / "a.txt").write_text("old")
    write_atomically({tmp_path / "a.txt": "new"}, force=True)
    assert (tmp_path / "a.txt").read_text() == "new"
    assert _listing(tmp_path) == ["a.txt"]


def test_a_failing_writer_leaves_nothing(tmp_path):
    out = tmp_path / "out" / "deeper"

    def boom(p):
        raise RuntimeError("encoder crashed")

    with pytest.raises(RuntimeError, match="encoder crashed"):
        write_atomically({out / "a.txt": "fine", out / "b.yaml": boom})
    assert _listing(tmp_path) == []  # neither files, temporaries nor the directories it created


def test_a_failing_writer_under_force_keeps_the_previous_files(tmp_path):
    (tmp_path / "a.txt").write_text("old a")

    def boom(p):
        raise InputError("cannot encode")

    with pytest.raises(InputError, match="cannot encode"):
        write_atomically({tmp_path / "a.txt": "new a", tmp_path / "b.txt": boom}, force=True)
    assert (tmp_path / "a.txt").read_text() == "old a"
    assert _listing(tmp_path) == ["a.txt"]


def test_failure_while_renaming_restores_everything(tmp_path, monkeypatch):
    (tmp_path / "a.txt").write_text("old a")
    (tmp_path / "b.txt").write_text("old b")
    real = os.replace
    calls = {"n": 0}

    def flaky(src, dst):
        calls["n"] += 1
        if calls["n"] == 4:  # backup a, place a, backup b, then placing b fails
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", flaky)
    with pytest.raises(InputError, match="No space left on device"):
        write_atomically({tmp_path / "a.txt": "new a", tmp_path / "b.txt": "new b"}, force=True)
    assert (tmp_path / "a.txt").read_text() == "old a"
    assert (tmp_path / "b.txt").read_text() == "old b"
    assert _listing(tmp_path) == ["a.txt", "b.txt"]


def test_a_callable_that_writes_nothing_is_an_error(tmp_path):
    with pytest.raises(InputError, match="produced no file"):
        write_atomically({tmp_path / "a.txt": lambda p: None})
    assert _listing(tmp_path) == []


def test_output_directory_under_a_file(tmp_path):
    (tmp_path / "f").write_text("a file")
    with pytest.raises(InputError, match=r"cannot create output directory .*f[/\\]out"):
        write_atomically({tmp_path / "f" / "out" / "a.txt": "x"})


def test_output_path_is_a_file(tmp_path):
    (tmp_path / "f").write_text("a file")
    with pytest.raises(InputError, match="cannot create output directory|not a directory|cannot write"):
        write_atomically({tmp_path / "f" / "a.txt": "x"})
    assert (tmp_path / "f").read_text() == "a file"


def test_read_only_directory(tmp_path, monkeypatch):
    """A folder where no file can be created (as EACCES says it; root ignores permissions, so the refusal is
    made by the operating system's answer, not by chmod)."""

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(atomic.tempfile, "mkstemp", denied)
    with pytest.raises(InputError, match="cannot write in output directory .*Permission denied"):
        write_atomically({tmp_path / "ro" / "a.txt": "x"})
    assert _listing(tmp_path) == []  # the folder it made is gone again


def test_same_target_twice(tmp_path):
    with pytest.raises(InputError, match="twice"):
        write_atomically({str(tmp_path / "a.txt"): "x", f"{tmp_path}/./a.txt": "y"})


@pytest.mark.skipif(os.name != "posix", reason="POSIX permissions")
def test_files_get_the_usual_permissions(tmp_path):
    old = os.umask(0o027)
    try:
        write_atomically({tmp_path / "a.txt": "x", tmp_path / "b.yaml": lambda p: p.write_text("y")})
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "b.yaml").stat().st_mode & 0o777 == 0o640


def test_remove_goes_with_the_write(tmp_path):
    (tmp_path / "a.txt").write_text("old a")
    (tmp_path / "report.html").write_text("old report")
    with pytest.raises(InputError, match=r"refusing to overwrite existing output .*report\.html"):
        write_atomically({tmp_path / "b.txt": "new"}, remove=[tmp_path / "report.html"])
    assert _listing(tmp_path) == ["a.txt", "report.html"]

    def boom(p):
        raise RuntimeError("encoder crashed")

    with pytest.raises(RuntimeError):  # a failure keeps the file to remove, as it keeps the replaced ones
        write_atomically(
            {tmp_path / "a.txt": "new", tmp_path / "b.txt": boom},
            force=True,
            remove=[tmp_path / "report.html"],
        )
    assert (tmp_path / "report.html").read_text() == "old report"
    write_atomically(
        {tmp_path / "a.txt": "new"}, force=True, remove=[tmp_path / "report.html", tmp_path / "x"]
    )
    assert _listing(tmp_path) == ["a.txt"]


def test_force_without_report_removes_the_old_report(minimal_result, tmp_path):
    """``--force --no-report`` after a run with a report: the folder holds one run, not the old page beside the
    new calibration (and without --force, the old page blocks the run like any earlier output)."""
    write_outputs(minimal_result, tmp_path)
    assert (tmp_path / "report.html").is_file()
    (tmp_path / "calibration.json").unlink()
    with pytest.raises(InputError, match="report.html"):
        write_outputs(minimal_result, tmp_path, report=False)
    written = write_outputs(minimal_result, tmp_path, force=True, report=False)
    assert not (tmp_path / "report.html").exists() and "report.html" not in written
    assert sorted(_listing(tmp_path)) == sorted(["colmap", *written])


#: A child that writes three files, the second slowly (a content callable), and says when it is in there.
_CHILD = """
import signal, sys, time, types
from pathlib import Path
import selfcal
# Ctrl-C as an interactive Python has it: a parent started without job control (a script's "cmd &") passes
# SIGINT on ignored, and Python then installs no KeyboardInterrupt handler
signal.signal(signal.SIGINT, signal.default_int_handler)
# selfcal.io.atomic without the writers the package's __init__ loads (OpenCV, SciPy): a fast start
io = types.ModuleType("selfcal.io")
io.__path__ = [str(Path(selfcal.__file__).parent / "io")]
sys.modules["selfcal.io"] = io
from selfcal.io.atomic import write_atomically
out = Path(sys.argv[1])
def slow(p):
    p.write_text("half a fi")
    print("writing", flush=True)
    time.sleep(30)
    p.write_text("a whole file")
try:
    write_atomically({out / "a.txt": "new a", out / "b.yaml": slow, out / "c.txt": "new c"}, force=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(130)
print("done", flush=True)
"""


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_while_writing_leaves_the_folder_as_it_was(tmp_path, sig):
    (tmp_path / "a.txt").write_text("old a")
    child = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(_CHILD), str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == "writing"
        hidden = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
        assert len(hidden) == 2  # a.txt's and b.yaml's temporaries, mid-run
        child.send_signal(sig)
        rest = child.communicate(timeout=20)[0]
    finally:
        if child.poll() is None:
            child.kill()
    if sig == signal.SIGTERM:
        assert child.returncode == -signal.SIGTERM  # the signal's own effect, after the clean-up
    else:
        assert child.returncode == 130 and rest.strip() == "interrupted"  # KeyboardInterrupt, as without us
    assert _listing(tmp_path) == ["a.txt"]  # no temporary, no half file, nothing new
    assert (tmp_path / "a.txt").read_text() == "old a"
