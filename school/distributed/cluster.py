"""The Dask cluster of a sweep or a render: an existing scheduler, or a local cluster of processes.

Threads: each worker process runs one simulation (or render) at a time, and numba's parallel
kernels inside it get ``cores // worker processes on the host`` threads, so the host is not
oversubscribed. ``NUMBA_NUM_THREADS`` set in a worker's environment wins (e.g. on SLURM,
``NUMBA_NUM_THREADS=$SLURM_CPUS_PER_TASK``).
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager

from ..errors import SchoolError

CONNECT_TIMEOUT = 20.0   # s to reach a scheduler
WORKERS_TIMEOUT = 120.0  # s to wait for --workers N workers to join it


def cpus() -> int:
    """Cores this process may run on (its affinity mask: cgroups, SLURM, taskset)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def set_numba_threads(host_procs: dict | None = None) -> int:
    """Set numba's threads for this worker thread; return the number.

    ``host_procs``: worker processes per host (from :func:`host_procs`), so that the processes of
    one host share its cores. ``NUMBA_NUM_THREADS`` in the environment is the user's choice.
    """
    import numba

    limit = numba.config.NUMBA_NUM_THREADS
    env = os.environ.get("NUMBA_NUM_THREADS", "")
    if env.strip().isdigit():  # read here: numba may have been imported before the worker's env was set
        n = int(env)
    else:
        procs = 1
        try:
            from distributed import get_worker
            from distributed.comm import get_address_host

            procs = (host_procs or {}).get(get_address_host(get_worker().address), 1)
        except ValueError:  # not inside a worker
            pass
        n = max(1, cpus() // max(1, procs))
    n = max(1, min(n, limit))
    numba.set_num_threads(n)
    return n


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
            yield client
        finally:
            client.close()
        return
    n = workers or max(1, min(cpus(), tasks or cpus()))
    threads = max(1, cpus() // n)
    try:
        # the scheduler's HTTP server on a free loopback port: two local sweeps must not fight over 8787
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                               silence_logs=logging.ERROR, env={"NUMBA_NUM_THREADS": str(threads)})
    except (RuntimeError, OSError) as exc:
        raise SchoolError(f"--workers {n}: cannot start a local Dask cluster ({exc}) (allowed: a script that "
                          "starts one must do so under `if __name__ == \"__main__\":`)") from None
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


__all__ = ["connect", "cpus", "set_numba_threads", "host_procs"]
