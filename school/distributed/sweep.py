"""A sweep on Dask: one task per variant, a progress bar over the tasks, ``summary.csv``.

>>> from school.distributed import run_sweep
>>> res = run_sweep("configs/sweep_couzin.toml", "runs/sweep_couzin", workers=2)         # doctest: +SKIP
>>> res = run_sweep("configs/sweep_couzin.toml", scheduler="tcp://10.0.0.5:8786")          # doctest: +SKIP

Every variant is submitted, complete ones too: the task itself skips a complete run file and
resumes a partial one (:mod:`.variant`), on whichever worker gets it, so a rerun or a task that
Dask reschedules after a worker died continues where the file stops.
"""

from __future__ import annotations

import time
import uuid
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from ..errors import SchoolError
from .cluster import connect, host_procs
from .lock import sweep_lock
from .summary import write_summary
from .sweep_config import Sweep, load_sweep
from .variant import run_variant

WRITE_EVERY = 1.0  # s: the summary is rewritten at most this often while the sweep runs


@dataclass
class SweepResult:
    """What a sweep did: ``out_dir``, ``summary`` (the CSV path) and its ``rows``."""

    out_dir: Path
    summary: Path
    rows: list

    def count(self, **match) -> int:
        return sum(all(r.get(k) == v for k, v in match.items()) for r in self.rows)

    @property
    def failed(self) -> int:
        return self.count(status="failed")

    def text(self) -> str:
        n = len(self.rows)
        done = self.count(status="complete")
        how = ", ".join(f"{self.count(action=a)} {a}" for a in ("ran", "resumed", "restarted", "skipped")
                        if self.count(action=a))
        fail = f"; {self.failed} failed (see the message column)" if self.failed else ""
        return f"{done}/{n} variants complete ({how or 'none run'}){fail}; wrote {self.summary}"


def _spec(sw: Sweep, v, out_dir: Path, hosts: dict) -> dict:
    return {"name": v.name, "path": str(out_dir / f"{v.name}.h5"), "config_text": v.config_text,
            "overrides": v.overrides, "seed": v.seed, "species": sw.species, "mean_from": sw.mean_from,
            "sweep_file": str(sw.path.resolve()), "host_procs": hosts}


def run_sweep(sweep: str | Path | Sweep, out_dir: str | Path | None = None, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True, security=None) -> SweepResult:
    """Run every variant of a sweep file as a Dask task and write ``OUT_DIR/summary.csv``.

    Parameters
    ----------
    sweep : str, Path or Sweep
        The sweep file (validated whole before anything runs).
    out_dir : str or Path, optional
        Where the run files and the summary go; default ``runs/<sweep file stem>``. On a
        cluster it must be a path every worker can write (a shared file system).
    scheduler : str, optional
        ``tcp://host:port`` or ``tls://host:port`` of a running Dask scheduler; default a local
        cluster. Its results are unpickled here: connect only to a scheduler you trust.
    workers : int, optional
        Local worker processes (default ``min(cores, variants)``), or, with ``scheduler``,
        the number of workers to wait for.
    progress : bool
        A tqdm bar over the variants on stderr.
    security : distributed.security.Security, optional
        TLS settings (:func:`school.distributed.cluster.security`); default Dask's configuration.

    Returns
    -------
    SweepResult
        Failed variants are rows with ``status`` failed and their ``message``; they do not raise.

    Raises
    ------
    SchoolError
        A bad sweep file or base config, an unusable OUT_DIR or one that another sweep is writing
        (``OUT_DIR/.sweep.lock``, :mod:`.lock`), an unreachable scheduler.
    """
    from distributed import as_completed
    from tqdm import tqdm

    sw = sweep if isinstance(sweep, Sweep) else load_sweep(sweep)
    out = Path(out_dir) if out_dir is not None else Path("runs") / sw.path.stem
    if out.exists() and not out.is_dir():
        raise SchoolError(f"-o {out}: is a file (allowed: a directory for the run files and summary.csv)")
    out = out.resolve()
    summary = out / "summary.csv"
    rows = [{"variant": v.name, "status": "pending", "seed": v.seed, **v.overrides,
             "file": str(out / f"{v.name}.h5")} for v in sw.variants]

    with ExitStack() as hold:
        # one sweep per OUT_DIR: an existing one is locked first, so a second sweep is refused at once
        locked = out.is_dir() and hold.enter_context(sweep_lock(out))
        client = hold.enter_context(connect(scheduler, workers, len(rows), security=security))  # nothing new before it answers
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SchoolError(f"-o {out}: cannot create the directory ({exc.strerror}) (allowed: a writable "
                              "directory)") from None
        if not locked:
            hold.enter_context(sweep_lock(out))
        write_summary(summary, rows, sw.keys)
        hosts = host_procs(client)
        token = uuid.uuid4().hex[:8]  # keys unique per sweep: a long-lived cluster may hold old ones
        futures = {client.submit(run_variant, _spec(sw, v, out, hosts), key=f"sweep-{v.name}-{token}",
                                 pure=False): v.index for v in sw.variants}
        bar = tqdm(total=len(rows), unit="variant", desc=f"sweep {sw.path.name}", disable=not progress,
                   dynamic_ncols=True)
        last = time.monotonic()
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    rows[i] = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the task killed its workers
                    rows[i] = {**rows[i], "status": "failed",
                               "message": f"{type(exc).__name__}: {' '.join(str(exc).split())}"}
                fut.release()
                bar.update(1)
                failed = sum(r["status"] == "failed" for r in rows)
                if failed:
                    bar.set_postfix_str(f"{failed} failed")
                if time.monotonic() - last > WRITE_EVERY:
                    write_summary(summary, rows, sw.keys)
                    last = time.monotonic()
        finally:
            bar.close()
            write_summary(summary, rows, sw.keys)
    return SweepResult(out, summary, rows)


__all__ = ["run_sweep", "SweepResult"]
