"""One sweep variant, as a Dask task in a worker process: skip, resume or run its run file.

The run file ``OUT_DIR/<variant>.h5`` decides what happens:

* complete (closed cleanly at ``simulation.duration``): skipped;
* partial with a checkpoint (a killed worker, an interrupted sweep): resumed by
  :func:`school.runner.run` from its newest checkpoint;
* without a checkpoint (killed before its first): run again from t = 0;
* missing: run.

Only a run file that school wrote for this variant's config is resumed or replaced. Anything
else at that path (another program's HDF5 file, a text file, a file too damaged to tell, a run of
another config) is an error of the variant, and the file is left byte for byte as it was. After
the run, ``/parameters`` gets the attributes ``sweep_variant``, ``sweep_overrides`` (JSON),
``sweep_file`` and ``sweep_wall_time``.
"""

from __future__ import annotations

import json
import math
import threading
import time
import tomllib
from pathlib import Path

from ..errors import SchoolError

# One simulation per worker process at a time: its numba kernels already use the cores given to
# the process, and two runs in one process would share (and fight over) that thread pool.
_LOCK = threading.Lock()


def _flat(d, prefix=""):
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out.update(_flat(v, f"{prefix}.{i}"))
    else:
        out[prefix] = d
    return out


class NotThisVariant(SchoolError):
    """A file at the variant's path that this sweep may not touch."""


def _not_ours(path: Path, why: str) -> NotThisVariant:
    why = why.removeprefix(f"{path}: ")
    return NotThisVariant(f"{path}: not a run file of this variant ({why}); left as it is (allowed: move or "
                          "delete it, or sweep into another -o directory)")


def _state(path: Path, cfg) -> str:
    """missing | fresh (no checkpoint) | complete | partial, for the run file of ``cfg``.

    Raises
    ------
    NotThisVariant
        For a file that school did not write for ``cfg``: not HDF5, another program's, unreadable,
        or a run of another config.
    """
    from ..io import checkpoint as ckpt
    from ..io.reader import open_run

    if not path.exists():
        return "missing"
    try:
        run = open_run(path)
    except SchoolError as exc:
        raise _not_ours(path, str(exc).splitlines()[0]) from None
    with run:
        try:
            old = run.config
        except SchoolError as exc:
            raise _not_ours(path, f"its config cannot be read: {str(exc).splitlines()[0]}") from None
        a, b = _flat(old.resolved().model_dump(mode="json")), _flat(cfg.resolved().model_dump(mode="json"))
        if a != b:
            key = next(k for k in sorted(set(a) | set(b)) if a.get(k, "(none)") != b.get(k, "(none)"))
            raise NotThisVariant(f"{path}: holds a run of another config ({key} = {a.get(key, '(none)')!r} in the "
                                 f"file, {b.get(key, '(none)')!r} in the sweep) (allowed: delete the file, or sweep "
                                 "into another -o directory)")
        st = run.status
        if st["closed_cleanly"] and st["stop_reason"] == "completed":
            return "complete"
        if ckpt.latest_slot(run.f, max_frames=run.n_frames) is None:
            return "fresh"
        return "partial"


def _simulate(path: Path, cfg, name: str) -> str:
    """Bring the run file to completion; return what was done (ran | resumed | restarted | skipped)."""
    from ..memory import check_memory
    from ..runner import run

    state = _state(path, cfg)
    if state == "complete":
        return "skipped"
    check_memory(cfg, f"variant {name}")  # this worker's memory, before anything is allocated
    if state == "partial":
        summary = run(None, path, resume=True, progress=False)
        action = "resumed"
    else:
        if state == "fresh":
            path.unlink()  # ours, killed before its first checkpoint: nothing to keep
        path.parent.mkdir(parents=True, exist_ok=True)
        summary = run(cfg, path, progress=False)
        action = "ran" if state == "missing" else "restarted"
    if not summary.completed:
        raise SchoolError(f"{path}: stopped before the end: {summary.stop_reason} (rerun the sweep to resume)")
    return action


def _record(path: Path, spec: dict, wall: float | None) -> float:
    """Write the sweep attributes into ``/parameters``; return the wall time they hold."""
    import h5py

    if wall is None:  # skipped: keep the time of the run that completed it, and the file untouched
        with h5py.File(path, "r", locking=False) as f:
            a = f["parameters"].attrs if "parameters" in f else {}
            if "sweep_variant" in a:
                return float(a.get("sweep_wall_time", math.nan))
        wall = math.nan  # completed, then killed before this was written
    with h5py.File(path, "r+", locking=False) as f:
        p = f.require_group("parameters")
        p.attrs["sweep_variant"] = spec["name"]
        p.attrs["sweep_overrides"] = json.dumps(spec["overrides"], default=str)
        p.attrs["sweep_file"] = spec["sweep_file"]
        p.attrs["sweep_wall_time"] = float(wall)
    return float(wall)


def run_variant(spec: dict) -> dict:
    """The Dask task of one variant: run it and return its summary row.

    Parameters
    ----------
    spec : dict
        ``name``, ``path`` (run file), ``config_text`` (resolved TOML), ``overrides`` (key → value),
        ``seed``, ``species`` and ``mean_from`` (summary), ``sweep_file``, ``host_procs``
        (worker processes per host, for the numba thread count).

    Returns
    -------
    dict
        A row of :func:`school.distributed.summary.columns`. Errors of the variant are caught
        and recorded (``status`` failed, ``message``); a dying worker is left to Dask.
    """
    from ..config import parse_config
    from .workers import set_numba_threads
    from .summary import run_stats

    path = Path(spec["path"])
    row = {"variant": spec["name"], "seed": spec["seed"], "file": str(path), **spec["overrides"]}
    with _LOCK:
        set_numba_threads(spec.get("host_procs"))
        t0 = time.monotonic()
        try:
            cfg = parse_config(tomllib.loads(spec["config_text"]), file=f"variant {spec['name']}")
            action = _simulate(path, cfg, spec["name"])
            wall = _record(path, spec, None if action == "skipped" else time.monotonic() - t0)
            row.update(status="complete", action=action, message="", wall_time=wall)
        except NotThisVariant as exc:  # someone else's file: not even read for the summary
            row.update(status="failed", message=" | ".join(str(exc).splitlines()), wall_time=time.monotonic() - t0)
            return row
        except SchoolError as exc:
            row.update(status="failed", message=" | ".join(str(exc).splitlines()))
        except Exception as exc:  # noqa: BLE001 - one variant's bug must not stop the sweep
            row.update(status="failed", message=f"{type(exc).__name__}: {' | '.join(str(exc).splitlines())}")
        if path.exists():
            try:
                # a file just completed here, or probed by _state, needs no second probe
                row.update(run_stats(path, spec["species"], spec["mean_from"], check=row["status"] != "complete"))
            except SchoolError as exc:
                if row["status"] == "complete":
                    row.update(status="failed", message=str(exc))
        if row["status"] == "failed" and "wall_time" not in row:
            row["wall_time"] = time.monotonic() - t0
    return row


__all__ = ["run_variant"]
