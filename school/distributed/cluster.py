"""The Dask cluster of a sweep or a render: an existing scheduler, or a local cluster of processes.

A scheduler you connect to sends back results that are unpickled in this process: it can run code
here. Connect only to schedulers you trust, over ``tls://`` where the network is not yours
(:func:`security`; docs/sweep.md, "Trust and TLS"). Before Dask's handshake, the address's TCP port
is probed with a short connect, so an address nobody answers fails at once.

Threads: each worker process runs one simulation (or render) at a time, and numba's parallel
kernels inside it get ``cores // worker processes on the host`` threads, so the host is not
oversubscribed. ``NUMBA_NUM_THREADS`` in a remote worker's environment wins (e.g. on SLURM,
``NUMBA_NUM_THREADS=$SLURM_CPUS_PER_TASK``). :mod:`.workers` sets the count, never through a
worker's environment.
"""

from __future__ import annotations

import logging
import socket
from contextlib import contextmanager
from pathlib import Path

from .. import threads
from ..errors import SchoolError
from ..threads import cores as cpus

PROBE_TIMEOUT = 2.0      # s for the scheduler's TCP port to accept a connection
CONNECT_TIMEOUT = 10.0   # s for Dask's handshake (TLS included) once the port has answered
WORKERS_TIMEOUT = 120.0  # s to wait for --workers N workers to join it
ALLOWED = "the address of a running scheduler, e.g. tcp://host:8786 or tls://host:8786"
TLS_FLAGS = {"tls_ca_file": "--tls-ca-file", "tls_client_cert": "--tls-cert", "tls_client_key": "--tls-key"}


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


def _parse(address: str) -> tuple[str, str]:
    """(scheme, location) of a scheduler address; ``host:port`` alone is tcp."""
    from distributed.comm.addressing import parse_address

    try:
        return parse_address(address)
    except (ValueError, TypeError) as exc:
        raise SchoolError(f"--scheduler {address}: not an address ({exc}) (allowed: {ALLOWED})") from None


def probe(address: str, timeout: float = PROBE_TIMEOUT) -> None:
    """Check that a tcp:// or tls:// scheduler address accepts a TCP connection within ``timeout`` s.

    Raises
    ------
    SchoolError
        One line naming the address: nothing listens there, no answer in time, no such host.
    """
    from distributed.comm.addressing import parse_host_port

    scheme, loc = _parse(address)
    if scheme not in ("tcp", "tls"):
        return  # other transports (inproc, ucx, ws): Dask's connect decides
    try:
        host, port = parse_host_port(loc)
    except ValueError as exc:
        raise SchoolError(f"--scheduler {address}: not an address ({exc}) (allowed: {ALLOWED})") from None
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except ConnectionRefusedError:
        why = f"nothing listens on port {port} of {host}"
    except TimeoutError:
        why = f"no answer from {host}:{port} within {timeout:g} s"
    except socket.gaierror as exc:
        why = f"no host {host!r}: {exc.strerror}"
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
    else:
        return
    raise SchoolError(f"--scheduler {address}: cannot connect ({why}) (allowed: {ALLOWED})")


def security(address: str | None, **files: str | None):
    """The ``distributed.security.Security`` of a scheduler address, or None.

    Parameters
    ----------
    address : str or None
        The scheduler address.
    **files : str or None
        ``tls_ca_file``, ``tls_client_cert``, ``tls_client_key``: PEM files (the ``--tls-ca-file``,
        ``--tls-cert``, ``--tls-key`` flags). None of them: None, and a ``tls://`` address uses
        Dask's own configuration (``distributed.comm.tls.*``).

    Raises
    ------
    SchoolError
        Files given without a ``tls://`` address, or a file that does not exist.
    """
    given = {k: v for k, v in files.items() if v}
    if not given:
        return None
    flag = TLS_FLAGS[next(iter(given))]
    if not address or _parse(address)[0] != "tls":
        raise SchoolError(f"{flag}: TLS files need a tls:// scheduler, not {address or 'a local cluster'} "
                          "(allowed: --scheduler tls://host:port)")
    for k, v in given.items():
        if not Path(v).is_file():
            raise SchoolError(f"{TLS_FLAGS[k]} {v}: no such file (allowed: a PEM file)")
    from distributed.security import Security

    return Security(require_encryption=True, **given)


@contextmanager
def connect(scheduler: str | None = None, workers: int | None = None, tasks: int | None = None, security=None):
    """A ``distributed.Client`` for the duration of the block.

    Parameters
    ----------
    scheduler : str, optional
        ``tcp://host:port`` or ``tls://host:port`` of a running scheduler (``dask scheduler``,
        dask-jobqueue, ...), probed first (:func:`probe`). Without it a ``LocalCluster`` of worker
        processes is started and stopped with the block.
    workers : int, optional
        Local cluster: its number of worker processes (default ``min(cores, tasks)``). With a
        scheduler: wait until that many workers have joined before going on.
    tasks : int, optional
        Number of tasks to come, to size the default local cluster.
    security : distributed.security.Security, optional
        TLS settings for the scheduler (:func:`security`); default Dask's configuration.

    Raises
    ------
    SchoolError
        A scheduler that cannot be reached, or workers that do not join in time.
    """
    from distributed import Client, LocalCluster

    from .workers import NumbaThreads

    _check_workers(workers)
    if scheduler:
        probe(scheduler)
        if security is None and _parse(scheduler)[0] == "tls":
            import dask

            if not dask.config.get("distributed.comm.tls.ca-file", None):
                raise SchoolError(f"--scheduler {scheduler}: a tls:// scheduler needs TLS settings, and Dask's "
                                  "config has none (allowed: --tls-ca-file, --tls-cert and --tls-key of school "
                                  "sweep, or distributed.comm.tls in Dask's config)")
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT, security=security)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SchoolError(f"--scheduler {scheduler}: cannot connect ({why}) (allowed: {ALLOWED})") from None
        except Exception as exc:  # noqa: BLE001 - e.g. a web server: its reply read as Dask frames
            raise SchoolError(f"--scheduler {scheduler}: something answers there, but not a Dask scheduler "
                              f"({type(exc).__name__}) (allowed: {ALLOWED})") from None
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


__all__ = ["connect", "cpus", "host_procs", "probe", "security"]
