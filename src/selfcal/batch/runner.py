"""``selfcal.batch``: many sequences calibrated on dask.distributed, one task per sequence
(:func:`selfcal.batch.job.run_sequence`), each in its own folder under ``out``, with a summary of all of them
(:mod:`.summary`).

Owns the cluster (a ``LocalCluster`` of worker processes, one thread each, unless ``scheduler`` names an
existing one), the submission (``retries=1``: a sequence whose run raised is run once more; the scheduler
reschedules the sequence of a worker that died once, ``allowed-failures=1``, and the nanny starts a new
worker), the rerun (a sequence complete from an earlier run is not submitted) and Ctrl-C (the futures are
cancelled, the cluster closed, the summary of what finished written, then ``KeyboardInterrupt`` goes on).

dask is an optional extra (``pip install "selfcal[batch]"``): it is imported when a batch starts, so that
``selfcal calibrate`` (whose command line registers ``selfcal batch``) does not pay for importing it.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import time
from collections import Counter
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Console

from ..errors import InputError, SelfCalError
from ..pipeline.options import CalibrateOptions
from ..pipeline.progress import Progress
from .job import SequenceRecord, completed, run_sequence
from .manifest import sequences
from .summary import write_summary

__all__ = ["batch", "BatchResult", "local_cluster", "default_workers", "WORKER_ENV"]

#: The environment of a local cluster's workers: one thread each for OpenCV too (dask sets the BLAS ones),
#: as ``threads_per_worker=1`` means; else every worker's SIFT runs on all the cores at once.
WORKER_ENV = {"OPENCV_FOR_THREADS_NUM": "1"}
#: The dask settings of a local cluster. A second death of the same task fails it. The rest cut dask's own
#: housekeeping, which otherwise costs ~6 % of a core in this process and ~4 % in each idle worker, and more
#: in a busy one (measured with 2 workers: 1.2 s + 1.7 s of CPU in 20 s idle, 0.25 s + 0.2 s with these): no
#: statistical profiler sampling every worker's stack every 10 ms (the dashboard's profile page stays empty),
#: the event loops' tick and the system monitor less often, and the memory monitor (which enforces
#: ``memory_limit``) every 0.5 s instead of 0.1 s. And glibc's malloc as in ``selfcal calibrate``: dask gives
#: its workers ``MALLOC_TRIM_THRESHOLD_=65536``, which returns freed memory to the system at once but also fixes
#: the threshold above which arrays are mapped afresh, so that every large array costs page faults: a worker
#: then spent 8 % more CPU on the same calibrations (1.5 s of system time for 0.3 s in this process, on 8
#: sequences); without it, as much as here.
CLUSTER_CONFIG = {
    "distributed.scheduler.allowed-failures": 1,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "500ms",
}
#: While sequences finish, the summary is rewritten at most once in this many seconds (and at the end, and on
#: Ctrl-C): each rewrite lists every record so far, so rewriting it after each of thousands of sequences
#: would cost this process time growing with the square of their number.
SUMMARY_EVERY = 1.0
#: The module each local worker runs first: Ctrl-C is the batch's, not the workers' (:mod:`.worker`).
PRELOAD = "selfcal.batch.worker"


@dataclass(frozen=True)
class BatchResult:
    """A batch's outcome: ``records`` (one :class:`~selfcal.batch.job.SequenceRecord` per sequence that
    finished, in the order given; every sequence when ``finished``), ``out`` (the folder), ``counts`` (status ->
    number) and ``dashboard`` (the cluster's dashboard address, ``""`` without one)."""

    records: tuple[SequenceRecord, ...]
    out: Path
    finished: bool
    counts: dict = field(default_factory=dict)
    dashboard: str = ""

    @property
    def ok(self) -> bool:
        """Every sequence finished and calibrated."""
        return self.finished and all(r.status == "ok" for r in self.records)


def default_workers() -> int:
    """The cores this process may use (its CPU affinity where the system says, else the core count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _distributed():
    try:
        return importlib.import_module("distributed")
    except ImportError:
        raise SelfCalError(
            'selfcal batch needs dask.distributed: pip install "selfcal[batch]" (or "dask[distributed]")'
        ) from None


def local_cluster(n_workers: int | None = None, *, memory_limit="auto", dashboard_address: str = ":8787"):
    """A ``distributed.LocalCluster`` as :func:`batch` starts it: ``n_workers`` processes (default: the
    cores), one thread each, ``memory_limit`` per worker (``"auto"``: the memory shared between them; the
    nanny restarts a worker beyond it), a task retried on one worker death only. Close it when done."""
    dist = _distributed()
    n = default_workers() if n_workers is None else n_workers
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise InputError(f"n_workers must be a positive integer, got {n_workers!r}")
    dask = importlib.import_module("dask")
    # read by the scheduler and the nannies when they start (here, in this process); the nannies hand them on
    # to the workers they start, replacements included
    with dask.config.set(CLUSTER_CONFIG):
        return dist.LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            memory_limit=memory_limit,
            dashboard_address=dashboard_address,
            silence_logs=logging.ERROR,
            env=WORKER_ENV,
            preload=[PRELOAD],
        )


def _lost(seq, exc: BaseException) -> SequenceRecord:
    """The record of a sequence whose task raised (twice: it was retried) or whose worker died twice."""
    if type(exc).__name__ == "KilledWorker":
        reason = "the worker running it died twice (out of memory? see memory_limit / --memory-limit)"
    else:
        reason = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
    return SequenceRecord(
        seq.name, seq.inputs, "failed", reason=reason, code="internal-error", options=dict(seq.options)
    )


def batch(
    inputs,
    out,
    options: CalibrateOptions | None = None,
    *,
    scheduler: str | None = None,
    n_workers: int | None = None,
    memory_limit="auto",
    force: bool = False,
    report: bool = True,
    progress: bool = True,
    **kwargs,
) -> BatchResult:
    """Calibrate many sequences on dask.distributed; each one's outputs in ``out/<name>/``, the summary in
    ``out`` (``summary.csv``, ``summary.json``, ``index.html``).

    Parameters
    ----------
    inputs : path or sequence of paths
        Each a sequence: a folder of images, a video, a correspondence file, a glob; or a manifest listing
        sequences with their own options (:mod:`selfcal.batch.manifest`).
    out : path
        The batch's folder (created).
    options : CalibrateOptions, optional
        The options of every sequence (a manifest row's own replace them); ``**kwargs`` by their flat names, as
        for :func:`selfcal.calibrate`.
    scheduler : str, optional
        The address of a running dask scheduler (``tcp://host:8786``); default: a ``LocalCluster`` started and
        closed here (:func:`local_cluster`).
    n_workers : int, optional
        The local cluster's worker processes (default: the cores).
    memory_limit : str or int, default "auto"
        Per worker of the local cluster (``"4GB"``; ``"auto"`` shares the memory between them).
    force : bool, default False
        Run every sequence again, replacing outputs (default: skip the sequences complete from an earlier run).
    report : bool, default True
        Write each sequence's ``report.html``.
    progress : bool, default True
        A progress bar over the sequences and the dashboard's address, on stderr.

    Returns
    -------
    BatchResult
        A sequence that refuses or fails is a record with its reason; it does not stop the others.

    Raises
    ------
    InputError
        An input that does not exist, a bad manifest (row and field named), a bad option, ``out`` not a folder.
    KeyboardInterrupt
        After the summary of what finished is written.

    Examples
    --------
    A batch of one sequence, and an input that is not there:

    >>> import tempfile, pathlib
    >>> from selfcal.batch import batch
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> batch([out / "missing"], out / "batch", progress=False)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: .../missing: no such file or folder
    """
    out = Path(out)
    base = CalibrateOptions.from_flat(options, **kwargs).check()
    defaults = CalibrateOptions().flat()
    flat = {k: v for k, v in base.flat().items() if v != defaults[k]}
    seqs = sequences(inputs, flat)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create it ({exc.strerror or exc})") from None
    done: dict[str, SequenceRecord] = {}
    if not force:
        for seq in seqs:
            earlier = completed(seq, out)
            if earlier is not None:
                done[seq.name] = earlier
    todo = [seq for seq in seqs if seq.name not in done]
    console = Console(stderr=True)

    def summary(finished: bool) -> BatchResult:
        records = tuple(done[s.name] for s in seqs if s.name in done)
        write_summary(records, out, finished=finished)
        counts = dict(Counter(r.status for r in records))
        return BatchResult(records, out, finished, counts, dashboard)

    dashboard = ""
    if progress and done:
        console.print(f"{len(done)} of {len(seqs)} sequences complete from an earlier run: skipped")
    if not todo:
        return summary(True)
    dist = _distributed()
    futures: dict = {}
    interrupted = False
    with ExitStack() as stack:
        try:
            if scheduler is None:
                cluster = stack.enter_context(local_cluster(n_workers, memory_limit=memory_limit))
                client = stack.enter_context(dist.Client(cluster))
                address = cluster.scheduler_address
            else:
                client = stack.enter_context(dist.Client(scheduler))
                address = scheduler
            if importlib.util.find_spec("bokeh") is not None:  # dask serves no dashboard without it
                dashboard = client.dashboard_link
            if progress:
                where = dashboard or "none (pip install bokeh for dask's dashboard)"
                console.print(f"selfcal batch: {len(todo)} sequences on {address}; dashboard: {where}")
            for seq in todo:
                future = client.submit(
                    run_sequence, seq, str(out), report=report, force=force, pure=False, retries=1
                )
                futures[future] = seq
            written = -SUMMARY_EVERY
            with Progress(progress) as bar:
                for future in bar.track(dist.as_completed(futures), "sequences", total=len(futures)):
                    seq = futures[future]
                    try:
                        done[seq.name] = future.result()
                    except Exception as exc:  # a bug or a lost worker, after the retry: this sequence only
                        done[seq.name] = _lost(seq, exc)
                    if time.monotonic() - written >= SUMMARY_EVERY:
                        summary(False)
                        written = time.monotonic()
        except KeyboardInterrupt:
            interrupted = True
            if futures:  # none yet when the cluster was starting
                client.cancel(list(futures))
    result = summary(not interrupted)
    if interrupted:
        if progress:
            console.print(
                f"interrupted: {len(result.records)} of {len(seqs)} sequences done; summary in {out}"
            )
        raise KeyboardInterrupt
    return result
