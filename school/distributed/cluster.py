"""The Dask cluster of a sweep or a render: an existing scheduler, or a local cluster of processes.

Threads: each worker process runs one simulation (or render) at a time, and numba's parallel
kernels inside it get ``cores // worker processes on the host`` threads, so the host is not
oversubscribed. ``NUMBA_NUM_THREADS`` in a remote worker's environment wins (e.g. on SLURM,
``NUMBA_NUM_THREADS=$SLURM_CPUS_PER_TASK``). :mod:`.workers` sets the count, never through a
worker's environment.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager

from .. import threads
from ..errors import SchoolError
from ..threads import cores as cpus

CONNECT_TIMEOUT = 20.0   # s to reach a scheduler
WORKERS_TIMEOUT = 120.0  # s to wait for --workers N workers to join it


def host_procs(client) -> dict[str, int]:
    """Worker processes per host of the cluster, as the scheduler knows them now."""
    from distributed.comm import get_address_host

    out: dict[str, int] = {}
    for addr in client.scheduler_info(n_workers=-1)["workers"]:
        h = get_address_host(addr)
        out[h] = out.get(h, 0) + 1
    return out


def _check_workers(workers) -> None:
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise SchoolError(f"--workers {workers}: not a number of workers (allowed: an integer >= 1)")


@contextmanager
def connect(scheduler: str | None = None, workers: int | None = None, tasks: int | None = None):
    """A ``distributed.Client`` for the duration of the block.

    Parameters
    ----------
    scheduler : str, optional
        ``tcp://host:port`` of a running scheduler (``dask scheduler``, dask-jobqueue, ...).
        Without it a ``LocalCluster`` of worker processes is started and stopped with the block.
    workers : int, optional
        Local cluster: its number of worker processes (default ``min(cores, tasks)``). With a
        scheduler: wait until that many workers have joined before going on.
    tasks : int, optional
        Number of tasks to come, to size the default local cluster.

    Raises
    ------
    SchoolError
        A scheduler that cannot be reached, or workers that do not join in time.
    """
    from distributed import Client, LocalCluster

    from .workers import NumbaThreads

    _check_workers(workers)
    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SchoolError(f"--scheduler {scheduler}: cannot connect ({why}) "
                              "(allowed: the address of a running scheduler, e.g. tcp://host:8786)") from None
        try:
            if workers:
                try:
                    client.wait_for_workers(workers, timeout=WORKERS_TIMEOUT)
                except TimeoutError:
                    have = len(client.scheduler_info(n_workers=-1)["workers"])
                    raise SchoolError(f"--workers {workers}: only {have} worker(s) joined {scheduler} in "
                                      f"{WORKERS_TIMEOUT:g} s (allowed: at most the workers the cluster has)") from None
            client.register_plugin(NumbaThreads())
            yield client
        finally:
            client.close()
        return
    n = workers or max(1, min(cpus(), tasks or cpus()))
    # The workers inherit this environment. Pinned here, the NUMBA_NUM_THREADS they start with is the
    # pool numba has here, whatever Dask's nanny environ settings say (the environment wins over them).
    threads.pin_pool()
    try:
        # the scheduler's HTTP server on a free loopback port: two local sweeps must not fight over 8787
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                               silence_logs=logging.ERROR)
    except (RuntimeError, OSError) as exc:
        raise SchoolError(f"--workers {n}: cannot start a local Dask cluster ({exc}) (allowed: a script that "
                          "starts one must do so under `if __name__ == \"__main__\":`)") from None
    try:
        with Client(cluster) as client:
            client.register_plugin(NumbaThreads(threads.share(n)))
            yield client
    finally:
        cluster.close()


__all__ = ["connect", "cpus", "host_procs"]
