"""School observables per species (live fish only), for the behaviour layer and its recorder.

The measures themselves live in :mod:`school.analysis.frame`, the one implementation that
simulated runs and imported tracks share; this module is the behaviour layer's view of them:

* ``polarization`` O_p and ``rotation`` O_r (Tunstrøm et al. 2013, PLoS Comput Biol 9:e1002915);
* ``nnd``: mean nearest-neighbour distance, in body lengths of each fish;
* ``speed``: mean speed, m/s;
* ``alive``: count.

:func:`classify` names the state by the Tunstrøm thresholds.
"""

from __future__ import annotations

from school.analysis.frame import NAMES, NND_SAMPLE, classify, mean_speed, nnd, observe, polarization, recorders, \
    rotation

__all__ = ["polarization", "rotation", "nnd", "mean_speed", "observe", "observe_groups", "classify", "NAMES",
           "NND_SAMPLE", "recorders"]


def observe_groups(groups, direction: str = "heading") -> dict[str, dict[str, float]]:
    """``{species name: observe(group)}`` for every group."""
    return {g.name: observe(g, direction) for g in groups}
