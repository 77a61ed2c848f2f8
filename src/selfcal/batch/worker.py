"""What each worker process of the local cluster runs first (a dask preload, :func:`dask_setup`): it leaves
Ctrl-C to the batch. A terminal sends SIGINT to every process of the command, workers included; the batch
then cancels the sequences and closes the cluster itself, and the workers, ignoring it, do not die
mid-sequence with a traceback each.
"""

from __future__ import annotations

import signal

__all__ = ["dask_setup"]


def dask_setup(worker) -> None:
    """Ignore SIGINT in this worker process (dask calls this in the worker at its start)."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the process's main thread (a worker inside the batch's own process)
        pass
