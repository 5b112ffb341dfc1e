"""``summary.csv`` of a sweep: one row per variant, read from its run file.

Columns, in order: ``variant``, ``status`` (complete | failed | pending), ``action`` (ran | resumed |
restarted | skipped), ``message``, one column per swept key, ``seed``, ``frames``, ``sim_time`` (s),
``wall_time`` (s), ``<observable>_final`` and ``<observable>_mean`` for polarization, rotation,
nnd, speed and alive, ``captures``, ``rapid_starts``, ``turns``, ``state``, ``file``.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

OBSERVABLES = ("polarization", "rotation", "nnd", "speed", "alive")
HEAD = ("variant", "status", "action", "message")
RUN = ("seed", "frames", "sim_time", "wall_time")
TAIL = ("captures", "rapid_starts", "turns", "state", "file")
EVENT_COLUMNS = {"capture": "captures", "rapid_start": "rapid_starts", "turn_start": "turns"}


def columns(keys) -> list[str]:
    """Every column of a sweep whose swept keys are ``keys``."""
    obs = [f"{n}_{w}" for n in OBSERVABLES for w in ("final", "mean")]
    return list(HEAD) + list(keys) + list(RUN) + obs + list(TAIL)


def run_stats(path: str | Path, species: str, mean_from: float = 0.0, check: bool = True) -> dict:
    """Frames, simulated time, final and mean observables of ``species``, event counts and the
    Tunstrøm state of a run file.

    Means are over the frames at t >= ``mean_from`` s, ignoring NaN (nnd of a lone fish);
    ``state`` classifies the mean polarization and rotation (behaviours.observables.classify).
    ``check``: probe the file in a child process first (:func:`school.io.reader.open_run`).
    """
    from behaviours.observables import classify

    from ..io.reader import open_run

    with open_run(path, check=check) as run:
        t = run.times
        obs = run.observables.get(species, {})
        counts = run.event_counts()
        row = {"frames": run.n_frames, "sim_time": float(t[-1]) if t.size else 0.0}
    keep = t >= mean_from - 1e-9
    for name in OBSERVABLES:
        a = np.asarray(obs.get(name, np.zeros(0)), np.float64)
        row[f"{name}_final"] = float(a[-1]) if a.size else math.nan
        m = a[keep[:a.size]] if a.size else a
        row[f"{name}_mean"] = float(np.mean(m[np.isfinite(m)])) if np.isfinite(m).any() else math.nan
    for kind, col in EVENT_COLUMNS.items():
        row[col] = int(counts.get(kind, 0))
    p, r = row["polarization_mean"], row["rotation_mean"]
    row["state"] = classify(p, r) if math.isfinite(p) and math.isfinite(r) else ""
    return row


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)  # shortest text that reads back to the same double
    if isinstance(v, (list, tuple, dict)):
        from .sweep_config import literal

        return literal(v)
    return str(v)


def write_summary(path: str | Path, rows: list[dict], keys, extra=()) -> Path:
    """Write ``rows`` (dicts keyed by :func:`columns`, then the ``extra`` columns) to ``path``, atomically
    (a reader never sees half a file)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    cols = columns(keys) + list(extra)
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in cols])
    os.replace(tmp, path)
    return path


def read_summary(path: str | Path) -> list[dict[str, str]]:
    """The rows of a ``summary.csv`` as dicts of text (column → cell)."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


__all__ = ["columns", "run_stats", "write_summary", "read_summary", "OBSERVABLES"]
