"""School observables per species (live fish only).

* ``polarization`` O_p = ‖Σ u_i‖ / N and ``rotation``
  O_r = ‖Σ u_i × r̂_i‖ / N, u_i the unit direction of fish i and r̂_i the unit
  vector from the group centre to it (Tunstrøm et al. 2013, PLoS Comput Biol 9:e1002915);
* ``nnd``: mean nearest-neighbour distance, in body lengths of each fish;
* ``speed``: mean speed, m/s;
* ``alive``: count.

:func:`classify` names the state by the Tunstrøm thresholds.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["polarization", "rotation", "nnd", "mean_speed", "observe", "observe_groups", "classify", "NAMES",
           "recorders"]

NAMES = ("polarization", "rotation", "nnd", "speed", "alive")


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0.0, v / n, 0.0)


def polarization(direction: np.ndarray) -> float:
    """O_p of directions (N, 3) (normalised here); NaN for N = 0."""
    if direction.shape[0] == 0:
        return float("nan")
    return float(np.linalg.norm(_unit(direction).sum(axis=0)) / direction.shape[0])


def rotation(position: np.ndarray, direction: np.ndarray) -> float:
    """O_r of positions (N, 3) m and directions (N, 3) about their centroid."""
    if position.shape[0] == 0:
        return float("nan")
    r = _unit(position - position.mean(axis=0))
    return float(np.linalg.norm(np.cross(_unit(direction), r).sum(axis=0)) / position.shape[0])


NND_SAMPLE = 4096  # fish whose nearest neighbour is measured in a larger school


def nnd(position: np.ndarray, length: np.ndarray) -> float:
    """Mean over fish of (distance to the nearest other fish) / own length, BL.

    Above ``NND_SAMPLE`` fish the mean is taken over an evenly spread, fixed sample of
    them (each against the whole school): a frame of a million fish then costs a cell
    list, not a tree, and the sampling error of the mean is below 1 %.
    """
    n = position.shape[0]
    if n < 2:
        return float("nan")
    if n <= NND_SAMPLE:
        d, _ = cKDTree(position).query(position, k=2)
        return float(np.mean(d[:, 1] / length))
    from .neighbours import neighbours

    idx = np.linspace(0, n - 1, NND_SAMPLE).astype(np.int64)
    reach = float(np.ptp(position, axis=0).max()) + 1e-9  # anything is found within the cloud's extent
    nb = neighbours(position[idx], reach, k_nearest=2, sources=position)  # itself first, at 0
    return float(np.mean(np.sqrt(nb.dist2[:, 1]) / length[idx]))


def mean_speed(velocity: np.ndarray) -> float:
    """Mean of ‖v‖, m/s."""
    return float(np.linalg.norm(velocity, axis=1).mean()) if velocity.shape[0] else float("nan")


def observe(group, direction: str = "heading") -> dict[str, float]:
    """All observables of one group (duck-typed: position, velocity, heading,
    length, alive). ``direction`` picks u_i: the body ``heading`` (smooth for
    swimmers, whose centre of mass wiggles) or the ``velocity``."""
    a = np.asarray(group.alive, bool)
    p = np.asarray(group.position)[a]
    v = np.asarray(group.velocity)[a]
    u = np.asarray(group.heading)[a] if direction == "heading" else v
    return {
        "polarization": polarization(u),
        "rotation": rotation(p, u),
        "nnd": nnd(p, np.asarray(group.length)[a]),
        "speed": mean_speed(v),
        "alive": float(a.sum()),
    }


def recorders(direction: str = "heading") -> dict:
    """``{name: f(group) -> float}`` for every observable of :data:`NAMES`,
    live fish only, as a run recorder takes them (one call per frame and species)."""

    def live(g):
        a = np.asarray(g.alive, bool)
        u = np.asarray(g.heading if direction == "heading" else g.velocity)[a]
        return a, u

    def pol(g):
        return polarization(live(g)[1])

    def rot(g):
        a, u = live(g)
        return rotation(np.asarray(g.position)[a], u)

    def near(g):
        a = np.asarray(g.alive, bool)
        return nnd(np.asarray(g.position)[a], np.asarray(g.length)[a])

    def speed(g):
        return mean_speed(np.asarray(g.velocity)[np.asarray(g.alive, bool)])

    def alive(g):
        return float(np.count_nonzero(g.alive))

    return {"polarization": pol, "rotation": rot, "nnd": near, "speed": speed, "alive": alive}


def observe_groups(groups, direction: str = "heading") -> dict[str, dict[str, float]]:
    """``{species name: observe(group)}`` for every group."""
    return {g.name: observe(g, direction) for g in groups}


def classify(op: float, or_: float) -> str:
    """Tunstrøm et al. 2013 state: "swarm" (O_p, O_r < 0.35), "mill"
    (O_r > 0.65, O_p < 0.35), "polarized" (O_p > 0.65, O_r < 0.35), else
    "transition"."""
    if op < 0.35 and or_ < 0.35:
        return "swarm"
    if or_ > 0.65 and op < 0.35:
        return "mill"
    if op > 0.65 and or_ < 0.35:
        return "polarized"
    return "transition"
