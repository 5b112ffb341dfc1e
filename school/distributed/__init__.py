"""Many runs on Dask (dask.distributed): parameter sweeps and parallel rendering.

* :mod:`.sweep_config` reads and validates a sweep file into its variants;
* :mod:`.variant` runs one variant inside a worker (skip, resume or run);
* :mod:`.summary` turns a run file into a ``summary.csv`` row;
* :mod:`.cluster` connects to a scheduler or starts a local cluster;
* :mod:`.sweep` submits the variants and writes the summary;
* :mod:`.render` renders a shot in frame chunks, or many runs, on workers.

>>> from school.distributed import run_sweep
>>> result = run_sweep("configs/sweep_couzin.toml", "runs/sweep_couzin", workers=2)   # doctest: +SKIP
"""

from __future__ import annotations

from .sweep import SweepResult, run_sweep
from .sweep_config import Sweep, Variant, load_sweep

__all__ = ["run_sweep", "SweepResult", "load_sweep", "Sweep", "Variant"]
