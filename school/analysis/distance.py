"""How far two runs' measures are apart: one number per measure, and their sum.

* a distribution (:data:`~school.analysis.measures.MEASURES`): the two-sample Kolmogorov–Smirnov
  statistic D (0 … 1, unitless) is the ``distance``; the Wasserstein (earth mover's) distance is
  reported beside it in the measure's own unit;
* the neighbour density map: the total-variation distance ½ Σ |p − q| of the two maps binned on
  one grid (0 … 1);
* the speed–polarization correlation: |r_a − r_b| / 2 (0 … 1).

Every ``distance`` lies in 0 … 1, so their sum ranks model variants against data (``school fit``).
A measure that neither side has (one fish: no neighbours) is left out of the sum; one that only
one side has counts 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .measures import MEASURES, SCALARS, Measures

MAP_HALF = 4.0      # BL: the neighbour map covers ±MAP_HALF around the focal fish
MAP_BINS = 32       # bins per axis (0.25 BL)


@dataclass(frozen=True)
class Distance:
    """One measure's distance: ``name``, ``distance`` (0 … 1), ``wasserstein`` (in ``unit``; NaN for
    the map and the correlation), ``unit``, ``a`` and ``b`` (each side's median, or its r)."""

    name: str
    distance: float
    wasserstein: float
    unit: str
    a: float
    b: float


def neighbour_map(xy: np.ndarray, half: float = MAP_HALF, bins: int = MAP_BINS) -> np.ndarray:
    """Neighbour density map: the share of neighbours (M, 2) in each bin of a square grid
    (bins, bins) over ±``half`` BL, x ahead (rows) and y to the left (columns); sums to the share
    of neighbours within the square."""
    if len(xy) == 0:
        return np.zeros((bins, bins))
    edges = np.linspace(-half, half, bins + 1)
    h, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=(edges, edges))
    return h / len(xy)


def _sample_distance(name: str, a: np.ndarray, b: np.ndarray) -> Distance:
    unit = MEASURES[name][0]
    if a.size == 0 or b.size == 0:
        d = math.nan if a.size == b.size else 1.0
        return Distance(name, d, math.nan, unit, _median(a), _median(b))
    ks = float(stats.ks_2samp(a, b).statistic)
    return Distance(name, ks, float(stats.wasserstein_distance(a, b)), unit, _median(a), _median(b))


def _median(a: np.ndarray) -> float:
    return float(np.median(a)) if a.size else math.nan


def distances(a: Measures, b: Measures) -> list[Distance]:
    """Every measure's :class:`Distance` between ``a`` and ``b``, in the order of
    :data:`MEASURES`, then ``neighbour_map``, then :data:`SCALARS`."""
    out = [_sample_distance(name, a.samples[name], b.samples[name]) for name in MEASURES]
    pa, pb = neighbour_map(a.neighbour_xy), neighbour_map(b.neighbour_xy)
    if len(a.neighbour_xy) and len(b.neighbour_xy):
        # both normalised over every neighbour: what lies outside the square differs too
        tv = 0.5 * (np.abs(pa - pb).sum() + abs((1 - pa.sum()) - (1 - pb.sum())))
    else:
        tv = math.nan if len(a.neighbour_xy) == len(b.neighbour_xy) else 1.0
    out.append(Distance("neighbour_map", float(tv), math.nan, "", math.nan, math.nan))
    for name in SCALARS:
        ra, rb = a.scalars.get(name, math.nan), b.scalars.get(name, math.nan)
        d = abs(ra - rb) / 2 if math.isfinite(ra) and math.isfinite(rb) else \
            (math.nan if math.isfinite(ra) == math.isfinite(rb) else 1.0)
        out.append(Distance(name, float(d), math.nan, "", ra, rb))
    return out


def total(ds: list[Distance]) -> float:
    """Sum of the finite distances."""
    return float(sum(d.distance for d in ds if math.isfinite(d.distance)))


def compare_runs(a, b, species_a: str | None = None, species_b: str | None = None, t_from: float = 0.0,
                 t_from_b: float = 0.0) -> tuple[Measures, Measures, list[Distance]]:
    """Measure two run files alike and return (measures of ``a``, measures of ``b``, their
    :func:`distances`).

    Alike: in the space both have (2D when either is planar tracking data), and when one holds
    animals tracked as points (headings along their velocities) the other's velocities and headings
    are derived from its positions the same way. ``t_from`` and ``t_from_b`` (s) leave out each
    run's frames before them (a model's transient).
    """
    from ..io import open_run
    from .measures import heading_source, measure_run, space_dims

    with open_run(a) as ra, open_run(b) as rb:
        dims = min(space_dims(ra), space_dims(rb))
        kin = "positions" if "velocity" in (heading_source(ra), heading_source(rb)) else "recorded"
        ma = measure_run(ra, species_a, t_from, dims, kinematics=kin)
        mb = measure_run(rb, species_b, t_from_b, dims, kinematics=kin)
    return ma, mb, distances(ma, mb)


__all__ = ["Distance", "distances", "total", "compare_runs", "neighbour_map", "MAP_HALF", "MAP_BINS"]
