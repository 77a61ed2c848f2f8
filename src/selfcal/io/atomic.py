"""Atomic, all-or-nothing writing of a set of output files: each file is prepared under a temporary name in its
target directory, then every file is renamed into place with ``os.replace``; nothing a user had is overwritten
unless ``force=True``, and when any file fails nothing at all is left behind (temporaries, created directories,
and, under ``force``, the previous files are restored)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

from ..errors import InputError

__all__ = ["write_atomically"]

#: A file's content: its bytes, its text (UTF-8), or a function that writes the file at the path it is given.
Content = bytes | str | Callable[[Path], None]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _make_dirs(directory: Path, created: list[Path]) -> None:
    """``mkdir -p`` that records what it created (deepest last) so that a failure can remove it again."""
    missing = []
    d = directory
    while not d.exists():
        missing.append(d)
        if d.parent == d:
            break
        d = d.parent
    for m in reversed(missing):
        try:
            m.mkdir()
        except OSError as exc:
            raise InputError(f"cannot create output directory {m}: {exc.strerror or exc}") from None
        created.append(m)
    if not directory.is_dir():
        raise InputError(f"output path {directory} exists and is not a directory")


def _check_free(targets: list[Path], force: bool) -> None:
    if force:
        return
    taken = [str(t) for t in targets if t.exists() or t.is_symlink()]
    if taken:
        raise InputError(
            f"refusing to overwrite existing output {', '.join(taken)} (pass force=True / --force to replace it)"
        )


def write_atomically(files: Mapping[str | os.PathLike, Content], *, force: bool = False) -> list[Path]:
    """Write every file of ``files`` or none of them.

    Parameters
    ----------
    files : mapping path -> content
        Target path to its content: ``bytes``, ``str`` (written as UTF-8) or a callable ``write(tmp_path)`` that
        creates the file at ``tmp_path`` (the temporary name keeps the target's suffix, so writers such as
        ``cv2.FileStorage`` that pick their format from the extension work).
    force : bool, default False
        Replace files that already exist. Without it, an existing target raises ``InputError`` before anything
        is written.

    Returns
    -------
    list of Path
        The targets written, in the order given.

    Raises
    ------
    InputError
        An existing target without ``force``, a directory that cannot be created or written, or a content
        callable that fails (its message is kept). In every case no target was created or changed.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> [p.name for p in write_atomically({d / "a.txt": "hello", d / "b.bin": b"\\x00"})]
    ['a.txt', 'b.bin']
    >>> write_atomically({d / "a.txt": "again"})
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: refusing to overwrite existing output ...
    """
    targets = [Path(p) for p in files]
    if len(set(t.resolve() for t in targets)) != len(targets):
        raise InputError("the same output path is given twice")
    _check_free(targets, force)

    created_dirs: list[Path] = []
    temps: dict[Path, Path] = {}
    backups: dict[Path, Path] = {}
    done: list[Path] = []
    try:
        # Phase 1: every file under a temporary name next to its target (same filesystem -> os.replace is atomic).
        for target, content in zip(targets, files.values(), strict=True):
            _make_dirs(target.parent, created_dirs)
            try:
                fd, tmp = tempfile.mkstemp(
                    prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent
                )
            except OSError as exc:
                raise InputError(
                    f"cannot write in output directory {target.parent}: {exc.strerror or exc}"
                ) from None
            tmp = Path(tmp)
            temps[target] = tmp
            try:
                if callable(content):
                    os.close(fd)
                    content(tmp)
                    if not tmp.is_file() or tmp.stat().st_size == 0:
                        raise InputError(f"writing {target.name} produced no file")
                else:
                    data = content.encode("utf-8") if isinstance(content, str) else bytes(content)
                    with os.fdopen(fd, "wb") as fh:
                        fh.write(data)
                        fh.flush()
                        os.fsync(fh.fileno())
                # mkstemp makes private files; outputs get the permissions any new file of the user's would
                os.chmod(tmp, 0o666 & ~_umask())
            except OSError as exc:
                raise InputError(f"cannot write {target}: {exc.strerror or exc}") from None

        # Phase 2: a file may have appeared meanwhile; then move into place, keeping what is replaced until the end.
        _check_free(targets, force)
        for target in targets:
            if target.exists():
                fd, old = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent)
                os.close(fd)
                try:
                    os.replace(target, old)
                except OSError:
                    os.unlink(old)
                    raise
                backups[target] = Path(old)
            os.replace(temps[target], target)
            del temps[target]
            done.append(target)
    except BaseException as exc:
        for target in done:
            target.unlink(missing_ok=True)
        for target, old in backups.items():
            os.replace(old, target)
        for tmp in temps.values():
            tmp.unlink(missing_ok=True)
        for d in reversed(created_dirs):
            try:
                d.rmdir()
            except OSError:
                pass
        if isinstance(exc, OSError):
            raise InputError(f"cannot write outputs: {exc.strerror or exc}") from None
        raise
    for old in backups.values():
        old.unlink(missing_ok=True)
    return targets
