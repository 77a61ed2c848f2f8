"""``selfcal.batch``: many sequences (camera fleets, video archives, takes) calibrated unattended on
dask.distributed, each in its own folder, with a summary of all of them.

``selfcal.batch(inputs, out, ...)`` is :func:`.runner.batch` (this package is callable, so that the package
and the function share the name ``selfcal.batch``); ``selfcal batch INPUT... --out DIR`` on the command line
(:mod:`.command`).

Modules: :mod:`.manifest` (the sequences: inputs, manifests, unique names), :mod:`.job` (one sequence on a
worker: calibrate, write, the completion marker), :mod:`.summary` (``summary.csv``, ``summary.json``,
``index.html``), :mod:`.runner` (the cluster, the futures, retries, reruns, Ctrl-C), :mod:`.command` (the
subcommand). dask is an optional extra (``pip install "selfcal[batch]"``), imported when a batch starts.

Examples
--------
>>> import selfcal
>>> callable(selfcal.batch), selfcal.batch.batch.__module__
(True, 'selfcal.batch.runner')
"""

import sys
import types

from .job import MARKER, SequenceRecord, completed, run_sequence
from .manifest import Sequence, read_manifest, sequences
from .runner import BatchResult, batch, default_workers, local_cluster
from .summary import write_summary

__all__ = [
    "batch",
    "BatchResult",
    "Sequence",
    "SequenceRecord",
    "sequences",
    "read_manifest",
    "run_sequence",
    "completed",
    "write_summary",
    "local_cluster",
    "default_workers",
    "MARKER",
]


class _CallablePackage(types.ModuleType):
    """The package's class: calling it calls :func:`batch`. Importing ``selfcal.batch`` binds the package to
    the name ``batch`` of ``selfcal`` (Python's import does so for every subpackage), which would hide the
    function of the same name; a callable package keeps ``selfcal.batch(...)`` working either way."""

    def __call__(self, *args, **kwargs) -> BatchResult:
        return batch(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
