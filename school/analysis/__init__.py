"""The school measures, one implementation for simulated runs and tracked fish.

* :mod:`.frame`: the per-frame observables a run file records (polarization, rotation, nnd,
  speed, alive) and group spread; the recorder of a simulation and the tracks importer both call
  :func:`recorders`;
* :mod:`.measures`: a whole run's distributions (speed, turning rate, nnd, neighbour bearing and
  distance, the neighbour density map, spread, speed–polarization correlation);
* :mod:`.distance`: how far two runs' measures are apart (``school compare``, ``school fit``);
* :mod:`.fit`: a sweep of model variants ranked by their distance to tracked data.

>>> from school.analysis import measure_run, distances, total
>>> d = distances(measure_run("runs/couzin.h5"), measure_run("tracks.h5"))   # doctest: +SKIP
>>> total(d)                                                               # doctest: +SKIP
"""

from __future__ import annotations

from .distance import Distance, compare_runs, distances, neighbour_map, total
from .frame import NAMES, classify, mean_speed, nnd, observe, polarization, recorders, rotation, spread
from .measures import MEASURES, SCALARS, Measures, measure_arrays, measure_run

__all__ = ["NAMES", "classify", "mean_speed", "nnd", "observe", "polarization", "recorders", "rotation", "spread",
           "MEASURES", "SCALARS", "Measures", "measure_arrays", "measure_run", "Distance", "distances", "total", "compare_runs",
           "neighbour_map"]
