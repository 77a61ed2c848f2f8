"""Atomic, all-or-nothing writing of a set of output files: each file is prepared under a temporary name in its
target directory, then every file is renamed into place with ``os.replace``; nothing a user had is overwritten
unless ``force=True``, and when any file fails nothing at all is left behind (temporaries, created directories,
and, under ``force``, the previous files are restored). Files of an earlier run that this one does not write can be
removed in the same step (``remove``), so that a folder never mixes two runs.

Signals: SIGTERM, SIGINT and SIGHUP arriving while the files are written interrupt the writing, which then cleans up
as on any failure (no temporary, no half file, the previous files back) before the signal takes its usual effect
(the process ends, or ``KeyboardInterrupt``); a signal arriving while it cleans up or commits waits until it is
done. The handlers are installed only in the main thread (Python delivers signals there alone) and not over a
signal the process ignores.
"""

from __future__ import annotations

import os
import signal
import tempfile
import threading
from collections.abc import Callable, Iterable, Mapping
from contextlib import contextmanager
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


#: The signals that end a process by default and are cleaned up after (those the platform has).
_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGINT", "SIGHUP") if hasattr(signal, n))


class _Interrupted(BaseException):
    """A signal arrived while the files were written: unwinds the writing to its clean-up."""


class _SignalGuard:
    """While active, the signals of :data:`_SIGNALS` are caught: ``armed`` (writing) -> :class:`_Interrupted` is
    raised where the program is; disarmed (cleaning up, committing) -> the signal waits. :meth:`restore` puts the
    previous handlers back and delivers a signal that came, as if it came now."""

    def __init__(self):
        self.armed = True
        self.interrupted = False  # the writing was unwound (else a signal came after the commit)
        self.pending: int | None = None
        self.previous: dict[int, object] = {}
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in _SIGNALS:
            old = signal.getsignal(sig)
            if old is signal.SIG_IGN or old is None:  # ignored, or installed outside Python: leave it be
                continue
            self.previous[sig] = old
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        if self.pending is None:
            self.pending = signum
        if self.armed:
            self.armed = False
            raise _Interrupted(signum)

    @contextmanager
    def deferred(self):
        """A step the signals wait for (a file created and recorded, a rename and its record): a signal that
        came during it interrupts right after it."""
        was, self.armed = self.armed, False
        try:
            yield
        finally:
            if was and self.pending is not None:
                raise _Interrupted(self.pending)
            self.armed = was

    def restore(self) -> None:
        self.armed = False
        for sig, old in self.previous.items():
            signal.signal(sig, old)
        if self.pending is not None:
            signal.raise_signal(self.pending)  # ends the process, or runs the previous Python handler
            if self.interrupted:  # the handler let the program go on: say that nothing was written
                name = signal.Signals(self.pending).name
                raise InputError(f"writing the outputs was interrupted by {name}: nothing was written")


def _check_free(targets: list[Path], force: bool) -> None:
    if force:
        return
    taken = [str(t) for t in targets if t.exists() or t.is_symlink()]
    if taken:
        raise InputError(
            f"refusing to overwrite existing output {', '.join(taken)} (pass force=True / --force to replace it)"
        )


def write_atomically(
    files: Mapping[str | os.PathLike, Content], *, force: bool = False, remove: Iterable = ()
) -> list[Path]:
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
    remove : iterable of paths, optional
        Files of an earlier run that this one replaces by nothing (``report.html`` when the new run writes no
        report): removed, under ``force``, in the same all-or-nothing step (restored if the writing fails); an
        existing one without ``force`` is refused like an existing target. Missing ones are ignored.

    Returns
    -------
    list of Path
        The targets written, in the order given.

    Raises
    ------
    InputError
        An existing target (or file to ``remove``) without ``force``, a directory that cannot be created or
        written, a content callable that fails (its message is kept), or a signal whose handler let the program
        go on. In every case no target was created or changed.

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
    >>> _ = write_atomically({d / "a.txt": "again"}, force=True, remove=[d / "b.bin"])
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt']
    """
    targets = [Path(p) for p in files]
    if len(set(t.resolve() for t in targets)) != len(targets):
        raise InputError("the same output path is given twice")
    stale = [Path(p) for p in remove if Path(p).resolve() not in {t.resolve() for t in targets}]
    _check_free(targets + stale, force)

    created_dirs: list[Path] = []
    temps: dict[Path, Path] = {}
    backups: dict[Path, Path] = {}
    done: list[Path] = []
    guard = _SignalGuard()
    try:
        try:
            _write_temporaries(targets, files.values(), temps, created_dirs, guard)
            # Phase 2: a file may have appeared meanwhile; then move into place, keeping what is replaced (and
            # what is removed) until the end.
            _check_free(targets + stale, force)
            for target in targets:
                with guard.deferred():
                    _back_up(target, backups)
                    os.replace(temps[target], target)
                    del temps[target]
                    done.append(target)
            for old in stale:
                with guard.deferred():
                    _back_up(old, backups)
            guard.armed = False  # committed: a signal from here on waits for the backups to go
        except BaseException as exc:
            guard.armed = False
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
            if not isinstance(exc, _Interrupted):
                if isinstance(exc, OSError):
                    raise InputError(f"cannot write outputs: {exc.strerror or exc}") from None
                raise
            guard.interrupted = True  # restore() below delivers the signal
        else:
            for old in backups.values():
                old.unlink(missing_ok=True)
    finally:
        guard.restore()
    return targets


def _write_temporaries(targets: list[Path], contents, temps: dict, created_dirs: list, guard) -> None:
    """Phase 1: every file under a temporary name next to its target (same filesystem: ``os.replace`` is
    atomic), recorded in ``temps`` as it is created so that a failure (or a signal) removes it."""
    for target, content in zip(targets, contents, strict=True):
        with guard.deferred():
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


def _back_up(target: Path, backups: dict) -> None:
    """Move an existing ``target`` aside (into ``backups``) so that a failure can put it back."""
    if not (target.exists() or target.is_symlink()):
        return
    fd, old = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent)
    os.close(fd)
    try:
        os.replace(target, old)
    except OSError:
        os.unlink(old)
        raise
    backups[target] = Path(old)
