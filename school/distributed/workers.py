"""numba's threads in Dask worker processes: fixed when a worker joins, set by each task.

A worker process may import numba before Dask's nanny writes the worker's environment (the
``school`` console script is re-imported in every spawned process), so a ``NUMBA_NUM_THREADS``
written there later makes numba raise at its next compilation (docs/sweep.md, "Threads"). The
count is therefore never passed through the environment: :class:`NumbaThreads` fixes numba's
configuration as the worker joins, and :func:`set_numba_threads` sets each task's count with
``numba.set_num_threads`` (a per-thread setting, so every task sets it).
"""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin

from .. import threads


class NumbaThreads(WorkerPlugin):
    """Fixes numba's configuration in each worker process as it joins, before any task runs.

    Parameters
    ----------
    threads : int, optional
        numba threads of every task on these workers (a local cluster's share of the cores).
        None: the worker's ``NUMBA_NUM_THREADS``, else its host's cores shared by its processes.
    """

    name = "school-numba-threads"

    def __init__(self, threads: int | None = None):
        self.threads = threads

    def setup(self, worker) -> None:
        threads.pin_pool(self.threads)


def set_numba_threads(host_procs: dict | None = None) -> int:
    """Set numba's threads for the calling task's thread; return the number.

    ``host_procs``: worker processes per host (from :func:`school.distributed.cluster.host_procs`),
    so that the processes of one host share its cores, unless the worker was asked for a count
    (:class:`NumbaThreads`, or ``NUMBA_NUM_THREADS`` in its environment).
    """
    n = threads.pin_pool()  # again: a worker that joined without the plugin is fixed here
    if n is None:
        procs = 1
        try:
            from distributed import get_worker
            from distributed.comm import get_address_host

            procs = (host_procs or {}).get(get_address_host(get_worker().address), 1)
        except ValueError:  # not inside a worker
            pass
        n = threads.share(procs)
    threads.set_threads(n)
    return threads.current()


__all__ = ["NumbaThreads", "set_numba_threads"]
