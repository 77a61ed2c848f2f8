"""write_atomically: all files or none, no overwrite without force, clear errors for unwritable places."""

from __future__ import annotations

import os

import pytest

from selfcal.errors import InputError
from selfcal.io import atomic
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


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores directory permissions")
def test_read_only_directory(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(InputError, match="cannot write in output directory"):
            write_atomically({d / "a.txt": "x"})
    finally:
        d.chmod(0o700)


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
