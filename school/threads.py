"""The thread policy: the cores this process may use, and how many numba threads its kernels run on.

Every place that picks a thread count asks here: the simulation step (small groups), the live
modes, the recorder (a spare core for gzip), the Dask workers and the test suite.

numba has two numbers. Its *pool* (``numba.config.NUMBA_NUM_THREADS``) is fixed when numba is
imported, from ``NUMBA_NUM_THREADS`` in the environment, else ``NUMBA_NUM_THREADS`` of a
``.numba_config.yaml`` in the working directory, else the cores. The threads *in use*
(``numba.set_num_threads``, at most the pool) are chosen per calling thread at any time. numba
re-reads its configuration before every compilation (``numba.core.config.reload_config``), and
raises ``RuntimeError: Cannot set NUMBA_NUM_THREADS to a different value once the threads have
been launched`` if the environment (or the YAML file) then gives another pool size. So the pool
is set once, before numba is imported (:func:`cores`, :func:`share` give the number), and after
that only :func:`set_threads` / :func:`using` change the threads in use; :func:`pin_pool` keeps
the re-read from ever finding another pool size (docs/sweep.md, "Threads").

This module imports numba only inside its functions, so a process can size the pool from it
before numba starts.
"""

from __future__ import annotations

import math
import os
from contextlib import contextmanager, nullcontext
from pathlib import Path

# Groups smaller than this step on one thread: waking the thread pool costs more
# than it saves (measured 0.07 vs 7.6 ms a step for 64 fish on a busy 2-core box).
PARALLEL_MIN = 1024
ENV = "NUMBA_NUM_THREADS"
_CGROUP = Path("/sys/fs/cgroup")
_KEEP = nullcontext()
_REQUEST: list = []  # the thread count this process was asked for, as pin_pool first found it


def _cgroup_limit() -> int | None:
    """Cores the CPU quota of this process's cgroup allows (v2 ``cpu.max``, v1 ``cfs_quota_us``), or None."""
    try:
        lines = Path("/proc/self/cgroup").read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        _, controllers, path = (line.split(":", 2) + ["", ""])[:3]
        try:
            if controllers == "":  # v2: "0::/path", "quota period" or "max period"
                quota, period = (_CGROUP / path.lstrip("/") / "cpu.max").read_text().split()
            elif "cpu" in controllers.split(","):
                d = _CGROUP / controllers / path.lstrip("/")
                quota, period = (d / "cpu.cfs_quota_us").read_text(), (d / "cpu.cfs_period_us").read_text()
            else:
                continue
            if quota.strip() not in ("max", "-1") and float(period) > 0:
                return max(1, math.ceil(float(quota) / float(period)))
        except (OSError, ValueError):
            continue
    return None


def cores() -> int:
    """Cores this process may run on: its affinity mask (taskset, SLURM, cpusets), within its cgroup's CPU quota."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        n = os.cpu_count() or 1
    limit = _cgroup_limit()
    return max(1, min(n, limit) if limit else n)


def share(processes: int) -> int:
    """Threads for each of ``processes`` processes sharing this host's :func:`cores` (at least 1)."""
    return max(1, cores() // max(1, int(processes)))


def pool() -> int:
    """numba's pool size in this process: the most threads :func:`set_threads` can use."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def current() -> int:
    """Threads numba's kernels use in the calling thread now."""
    import numba

    return int(numba.get_num_threads())


def set_threads(n: int) -> int:
    """Run numba's kernels on ``n`` threads (clipped to 1 .. :func:`pool`) in the calling thread.

    Returns
    -------
    int
        The previous count, for a later ``set_threads`` back.
    """
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(n), pool())))
    return old


@contextmanager
def using(n: int):
    """Run numba's kernels on ``n`` threads (clipped to the pool) in the calling thread inside the block."""
    old = set_threads(n)
    try:
        yield
    finally:
        set_threads(old)


def fish_threads(n_fish: int) -> int:
    """Threads for kernels over ``n_fish`` fish: one below :data:`PARALLEL_MIN`, else the current count."""
    return 1 if n_fish < PARALLEL_MIN else current()


def group_threads(n_fish: int):
    """Context manager for one step of a group of ``n_fish`` fish: one thread if the group is small.

    A large group keeps the caller's count (no numba call at all).
    """
    return using(1) if n_fish < PARALLEL_MIN else _KEEP


def _env_threads() -> int | None:
    value = os.environ.get(ENV, "").strip()
    return int(value) if value.isdigit() and int(value) >= 1 else None


def pin_pool(request: int | None = None) -> int | None:
    """Make numba's configuration re-read its own pool size for the rest of this process.

    Writes the pool size numba runs with into ``NUMBA_NUM_THREADS`` and lets numba re-read it
    now, so that no later re-read (before each compilation) finds another number, whatever the
    environment or a ``.numba_config.yaml`` said since numba's import. The pool itself and the
    threads in use are unchanged. Safe before and after the pool's threads start; idempotent.

    Parameters
    ----------
    request : int, optional
        The thread count this process should run on (a local cluster's share of the cores).
        Without it, the first call takes ``NUMBA_NUM_THREADS`` as the environment had it.

    Returns
    -------
    int or None
        The requested thread count (None: nobody asked for one).
    """
    import numba

    if request is not None:
        _REQUEST[:] = [int(request)]
    elif not _REQUEST:
        _REQUEST.append(_env_threads())
    os.environ[ENV] = str(numba.config.NUMBA_NUM_THREADS)
    numba.config.reload_config()  # the same pool size: only the reloader's copy of the environment changes
    return _REQUEST[0]


__all__ = ["PARALLEL_MIN", "cores", "share", "pool", "current", "set_threads", "using", "fish_threads",
           "group_threads", "pin_pool"]
