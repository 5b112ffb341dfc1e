"""School measures of one frame: the per-frame observables a run file records.

* ``polarization`` O_p = ‖Σ u_i‖ / N and ``rotation`` O_r = ‖Σ u_i × r̂_i‖ / N, u_i the unit
  direction of fish i and r̂_i the unit vector from the group centre to it (Couzin et al. 2002,
  J. Theor. Biol. 218:1; Tunstrøm et al. 2013, PLoS Comput. Biol. 9:e1002915);
* ``nnd``: mean nearest-neighbour distance, in body lengths of each fish;
* ``speed``: mean speed, in the file's length unit per second (m/s for a simulation);
* ``alive``: count (of live fish in a simulation, of fish present in the frame in tracked data);
* ``spread``: root-mean-square distance of the fish from their centroid, BL.

Every function takes the fish of one frame that are to be counted (live, or present in tracked
data) as whole arrays; :func:`recorders` wraps them for the recorder of a simulation and of an
import (:mod:`school.tracks`), so that both files hold the same numbers for the same frames.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

NAMES = ("polarization", "rotation", "nnd", "speed", "alive")
NND_SAMPLE = 4096  # fish whose nearest neighbour is measured in a larger school


def unit(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` (N, D) scaled to length 1; zero rows stay zero."""
    n = np.linalg.norm(v, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0.0, v / n, 0.0)


def polarization(direction: np.ndarray) -> float:
    """O_p of directions (N, 3) (normalised here); NaN for N = 0."""
    if direction.shape[0] == 0:
        return float("nan")
    return float(np.linalg.norm(unit(direction).sum(axis=0)) / direction.shape[0])


def rotation(position: np.ndarray, direction: np.ndarray) -> float:
    """O_r of positions (N, 3) and directions (N, 3) about their centroid; NaN for N = 0."""
    if position.shape[0] == 0:
        return float("nan")
    r = unit(position - position.mean(axis=0))
    return float(np.linalg.norm(np.cross(unit(direction), r).sum(axis=0)) / position.shape[0])


def sample(n: int) -> np.ndarray:
    """Indices of the fish whose neighbours are measured: all of them up to ``NND_SAMPLE``,
    else an evenly spread, fixed sample of ``NND_SAMPLE`` (each against the whole school)."""
    return np.arange(n) if n <= NND_SAMPLE else np.linspace(0, n - 1, NND_SAMPLE).astype(np.int64)


def nearest(position: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``k`` nearest other fish of each sampled fish (:func:`sample`).

    Parameters
    ----------
    position : ndarray (N, 3)
    k : int
        Neighbours per fish, 1 <= k <= N - 1.

    Returns
    -------
    focal : ndarray (M,) int
        The sampled fish.
    dist : ndarray (M, k)
        Distances to their neighbours, nearest first, in the unit of ``position``.
    idx : ndarray (M, k) int
        The neighbours' indices.
    """
    n = position.shape[0]
    focal = sample(n)
    if n <= NND_SAMPLE:
        d, i = cKDTree(position).query(position, k=k + 1)
        return focal, d[:, 1:], i[:, 1:]
    from behaviours.neighbours import neighbours

    reach = float(np.ptp(position, axis=0).max()) + 1e-9  # anything is found within the cloud's extent
    nb = neighbours(position[focal], reach, k_nearest=k + 1, sources=position)  # itself first, at 0
    return focal, np.sqrt(nb.dist2[:, 1:k + 1]), nb.index[:, 1:k + 1]


def nnd(position: np.ndarray, length: np.ndarray) -> float:
    """Mean over fish of (distance to the nearest other fish) / own length, BL; NaN below 2 fish.

    Above ``NND_SAMPLE`` fish the mean is taken over an evenly spread, fixed sample of them (each
    against the whole school): a frame of a million fish then costs a cell list, not a tree, and
    the sampling error of the mean is below 1 %.
    """
    if position.shape[0] < 2:
        return float("nan")
    focal, d, _ = nearest(position, 1)
    return float(np.mean(d[:, 0] / length[focal]))


def mean_speed(velocity: np.ndarray) -> float:
    """Mean of ‖v‖ over fish (N, 3); NaN for N = 0."""
    return float(np.linalg.norm(velocity, axis=1).mean()) if velocity.shape[0] else float("nan")


def spread(position: np.ndarray, length: np.ndarray) -> float:
    """Root-mean-square distance of the fish (N, 3) from their centroid, in mean body lengths; NaN
    for N = 0."""
    if position.shape[0] == 0:
        return float("nan")
    r = position - position.mean(axis=0)
    return float(np.sqrt(np.einsum("ij,ij->i", r, r).mean()) / np.mean(length))


def observe(group, direction: str = "heading") -> dict[str, float]:
    """Every observable of :data:`NAMES` of one group (duck-typed: ``position``, ``velocity``,
    ``heading``, ``length``, ``alive``). ``direction`` picks u_i: the body ``heading`` (smooth for
    swimmers, whose centre of mass wiggles) or the ``velocity``."""
    return {name: fn(group) for name, fn in recorders(direction).items()}


def recorders(direction: str = "heading") -> dict:
    """``{name: f(group) -> float}`` for every observable of :data:`NAMES`, over the fish whose
    ``alive`` is set, as a run recorder takes them (one call per frame and species)."""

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


def classify(op: float, or_: float) -> str:
    """Tunstrøm et al. 2013 state: "swarm" (O_p, O_r < 0.35), "mill" (O_r > 0.65, O_p < 0.35),
    "polarized" (O_p > 0.65, O_r < 0.35), else "transition"."""
    if op < 0.35 and or_ < 0.35:
        return "swarm"
    if or_ > 0.65 and op < 0.35:
        return "mill"
    if op > 0.65 and or_ < 0.35:
        return "polarized"
    return "transition"


__all__ = ["NAMES", "NND_SAMPLE", "unit", "polarization", "rotation", "sample", "nearest", "nnd", "mean_speed",
           "spread", "observe", "recorders", "classify"]
