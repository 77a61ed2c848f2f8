"""Progress bars of the pipeline's long steps (rich, on stderr), or nothing at all when disabled."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
from rich.progress import Progress as RichProgress

__all__ = ["Progress"]


class Progress:
    """``with Progress(enabled) as p: for x in p.track(items, "matching", total=n): ...``.

    Disabled, it yields the items untouched and prints nothing (library use, ``--quiet``, ``--json``).
    """

    def __init__(self, enabled: bool = True):
        self.enabled = bool(enabled)
        self._bar = None

    def __enter__(self) -> Progress:
        if self.enabled:
            self._bar = RichProgress(
                TextColumn("{task.description:<22}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                console=Console(stderr=True),
                transient=False,
            )
            self._bar.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
            self._bar = None

    def track(self, items: Iterable, description: str, total: int | None = None) -> Iterator:
        if self._bar is None:
            yield from items
            return
        task = self._bar.add_task(description, total=total)
        for it in items:
            yield it
            self._bar.advance(task)
        self._bar.update(task, total=self._bar.tasks[task].completed)

    @contextmanager
    def stage(self, description: str):
        """An indeterminate bar around one long call (a solver), completed when the block exits."""
        if self._bar is None:
            yield
            return
        task = self._bar.add_task(description, total=None)
        try:
            yield
        finally:
            self._bar.update(task, total=1, completed=1)
