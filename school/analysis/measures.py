"""The measures of a whole run, simulated or tracked: distributions over fish and frames.

What analyses of real schools compare (Katz et al. 2011, PNAS 108:18720; Herbert-Read et al.
2011, PNAS 108:18726; Tunstrøm et al. 2013):

==================== ======= ============================================================
name                 unit    one sample per
==================== ======= ============================================================
polarization         –       frame (O_p of the fish counted in it)
rotation             –       frame (O_r)
nnd                  BL      fish and frame: distance to the nearest other fish / own length
speed                BL/s    fish and frame: ‖v‖ / own length
turning_rate         deg/s   fish and pair of consecutive frames: angle between its headings / Δt
spread               BL      frame: RMS distance from the centroid / mean length
neighbour_distance   BL      fish, frame and each of its ``k`` nearest neighbours
neighbour_bearing    deg     the same: angle of the neighbour from the focal fish's heading,
                             + to its left, in the horizontal plane
==================== ======= ============================================================

plus ``neighbour_xy`` (M, 2): where those neighbours are in the focal fish's frame (x ahead,
y to its left, BL), the neighbour density map, and ``speed_polarization``: Pearson's r of the
frames' mean speed and polarization.

Per-frame numbers come from :mod:`school.analysis.frame`, the functions a run recorder calls, so a
run's recorded polarization is the sample here. Fish are counted in a frame when ``alive`` is set
and their position and heading are finite (a tracked fish missing from a frame is not alive there).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import frame as fr

K_NEIGHBOURS = 3     # neighbours per focal fish in the neighbour distributions
BLOCK = 256          # frames read from a run file at once

# name: (unit, axis label)
MEASURES = {
    "polarization": ("", "polarization $O_p$"),
    "rotation": ("", "rotation $O_r$"),
    "nnd": ("BL", "nearest-neighbour distance"),
    "speed": ("BL/s", "speed"),
    "turning_rate": ("deg/s", "turning rate"),
    "spread": ("BL", "group spread"),
    "neighbour_distance": ("BL", "neighbour distance"),
    "neighbour_bearing": ("deg", "neighbour bearing"),
}
SCALARS = {"speed_polarization": ("", "speed–polarization correlation r")}


@dataclass
class Measures:
    """The measures of one species over a run.

    Attributes
    ----------
    samples : dict of str to ndarray (S,)
        One array per name of :data:`MEASURES`, in its unit.
    neighbour_xy : ndarray (M, 2)
        Neighbours in the focal fish's frame, BL (x ahead, y left).
    scalars : dict of str to float
        :data:`SCALARS`.
    frames : int
        Frames measured.
    dims : int
        2 (horizontal plane) or 3.
    label : str
        What was measured (file and species), for legends.
    """

    samples: dict = field(default_factory=dict)
    neighbour_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    scalars: dict = field(default_factory=dict)
    frames: int = 0
    dims: int = 3
    label: str = ""


def _flat(v: np.ndarray, dims: int) -> np.ndarray:
    """Vectors (..., 3) with z set to 0 when ``dims`` is 2."""
    if dims == 3:
        return v
    out = np.array(v, np.float64, copy=True)
    out[..., 2] = 0.0
    return out


class _Accumulator:
    """Samples of frames fed in time order (blocks of whole arrays over fish)."""

    def __init__(self, length: np.ndarray, dims: int, k: int):
        self.length = np.asarray(length, np.float64)
        self.dims, self.k = dims, k
        self.lists: dict[str, list] = {name: [] for name in MEASURES}
        self.xy: list = []
        self.mean_speed: list = []
        self.frames = 0
        self._last = None   # (time, heading (N, 3), counted (N,)) of the previous frame

    def add(self, times, position, velocity, heading, alive) -> None:
        """Frames (F,) s, position (F, N, 3), velocity (F, N, 3), heading (F, N, 3), alive (F, N)."""
        pos = _flat(np.asarray(position, np.float64), self.dims)
        vel = _flat(np.asarray(velocity, np.float64), self.dims)
        head = _flat(np.asarray(heading, np.float64), self.dims)
        norm = np.linalg.norm(head, axis=2)
        ok = np.asarray(alive, bool) & np.isfinite(pos).all(axis=2) & np.isfinite(vel).all(axis=2) & (norm > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(ok[..., None], head / norm[..., None], 0.0)
        self._turning(np.asarray(times, np.float64), u, ok)
        L = self.length
        for f in range(pos.shape[0]):   # one frame at a time: the recorder's per-frame functions
            m = ok[f]
            p, v, h, Lm = pos[f][m], vel[f][m], u[f][m], L[m]
            self.lists["polarization"].append([fr.polarization(h)])
            self.lists["rotation"].append([fr.rotation(p, h)])
            self.lists["spread"].append([fr.spread(p, Lm)])
            s = np.linalg.norm(v, axis=1) / Lm
            self.lists["speed"].append(s)
            self.mean_speed.append(float(s.mean()) if s.size else np.nan)
            self._neighbours(p, h, Lm)
        self.frames += pos.shape[0]

    def _turning(self, t, u, ok) -> None:
        """Angles between consecutive headings of fish counted in both frames, / Δt, deg/s."""
        if self._last is not None:
            t = np.concatenate([[self._last[0]], t])
            u = np.concatenate([self._last[1][None], u])
            ok = np.concatenate([self._last[2][None], ok])
        if t.size >= 2:
            both = ok[1:] & ok[:-1]
            cross = np.linalg.norm(np.cross(u[1:], u[:-1]), axis=2)
            dot = np.einsum("fnj,fnj->fn", u[1:], u[:-1])
            dt = np.diff(t)[:, None]
            rate = np.degrees(np.arctan2(cross, dot)) / np.where(dt > 0, dt, np.nan)
            r = rate[both]
            self.lists["turning_rate"].append(r[np.isfinite(r)])
        self._last = (t[-1], u[-1], ok[-1])

    def _neighbours(self, p, h, L) -> None:
        n = p.shape[0]
        if n < 2:
            return
        k = min(self.k, n - 1)
        focal, d, idx = fr.nearest(p, k)
        Lf = L[focal][:, None]
        self.lists["nnd"].append(d[:, 0] / L[focal])
        rel = p[idx] - p[focal][:, None, :]                     # (M, k, 3)
        ahead = fr.unit(np.column_stack([h[focal, 0], h[focal, 1], np.zeros(focal.size)]))
        x = (rel[..., 0] * ahead[:, None, 0] + rel[..., 1] * ahead[:, None, 1]) / Lf
        y = (rel[..., 1] * ahead[:, None, 0] - rel[..., 0] * ahead[:, None, 1]) / Lf
        self.lists["neighbour_distance"].append((d / Lf).ravel())
        self.lists["neighbour_bearing"].append(np.degrees(np.arctan2(y, x)).ravel())
        self.xy.append(np.column_stack([x.ravel(), y.ravel()]))

    def result(self, label: str) -> Measures:
        samples = {}
        for name, parts in self.lists.items():
            a = np.concatenate([np.asarray(x, np.float64).ravel() for x in parts]) if parts else np.zeros(0)
            samples[name] = a[np.isfinite(a)]
        pol = np.concatenate([np.asarray(x, np.float64) for x in self.lists["polarization"]]) \
            if self.lists["polarization"] else np.zeros(0)
        return Measures(samples=samples, neighbour_xy=np.concatenate(self.xy) if self.xy else np.zeros((0, 2)),
                        scalars={"speed_polarization": _correlation(np.asarray(self.mean_speed), pol)},
                        frames=self.frames, dims=self.dims, label=label)


def _correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson's r of the finite pairs; NaN with fewer than 3 or without variation."""
    m = np.isfinite(a) & np.isfinite(b)
    flat = lambda x: np.ptp(x) <= 1e-9 * max(1.0, float(np.abs(x).max()))  # noqa: E731 - rounding is no variation
    if m.sum() < 3 or flat(a[m]) or flat(b[m]):
        return float("nan")
    return float(np.corrcoef(a[m], b[m])[0, 1])


def measure_arrays(times, position, velocity, heading, alive, length, dims: int = 3, k: int = K_NEIGHBOURS,
                   label: str = "") -> Measures:
    """The measures of frames held in memory.

    Parameters
    ----------
    times : ndarray (T,) s
    position, velocity, heading : ndarray (T, N, 3)
        In any length unit; ``length`` in the same unit makes the results BL.
    alive : ndarray (T, N) bool
        Fish counted in each frame.
    length : ndarray (N,)
    dims : {2, 3}
        2: the horizontal plane only (z dropped, headings projected), for planar tracking data.
    k : int
        Neighbours per focal fish.
    label : str

    Returns
    -------
    Measures
    """
    acc = _Accumulator(length, _dims(dims), k)
    acc.add(times, position, velocity, heading, alive)
    return acc.result(label)


def _dims(dims) -> int:
    if dims not in (2, 3):
        raise ValueError(f"dims {dims!r} (allowed: 2 or 3)")
    return int(dims)


def default_species(run) -> str:
    """The species measured when none is named: the first prey (tracked fish are prey)."""
    return next((n for n in run.species if run[n].role == "prey"), run.species[0])


def space_dims(run) -> int:
    """2 for planar tracking data (``/parameters`` ``space_dimensions`` = 2), else 3."""
    return int(run.f["parameters"].attrs.get("space_dimensions", 3)) if "parameters" in run.f else 3


def heading_source(run) -> str:
    """``velocity`` for tracks whose headings are their velocities' directions (animals tracked as
    points), else ``recorded`` (a simulation's bodies, or keypoint headings)."""
    if "parameters" not in run.f:
        return "recorded"
    return "velocity" if run.f["parameters"].attrs.get("heading_source", "") == "velocity" else "recorded"


def measure_run(run, species: str | None = None, t_from: float = 0.0, dims: int | None = None,
                k: int = K_NEIGHBOURS, kinematics: str = "recorded") -> Measures:
    """The measures of one species of a run file, from its frames at t >= ``t_from``.

    Parameters
    ----------
    run : str, Path or :class:`school.io.reader.Run`
        A simulation's or an imported tracks file.
    species : str, optional
        Default :func:`default_species`.
    t_from : float
        s: frames before it (a transient) are left out.
    dims : {2, 3}, optional
        Default: the file's own (:func:`space_dims`).
    k : int
        Neighbours per focal fish.
    kinematics : {'recorded', 'positions'}
        ``positions``: velocities and headings derived from the frames' positions as the tracks
        importer derives them (:mod:`school.tracks.convert`), to measure a model the way a tracker
        sees it; else the recorded ones.

    Returns
    -------
    Measures
    """
    from ..io.reader import Run, open_run

    if kinematics not in ("recorded", "positions"):
        raise ValueError(f"kinematics {kinematics!r} (allowed: recorded, positions)")
    own = not isinstance(run, Run)
    r = open_run(run) if own else run
    try:
        name = species or default_species(r)
        sp = r[name]
        t = np.asarray(r.times, np.float64)
        first = int(np.searchsorted(t, t_from - 1e-9))
        acc = _Accumulator(sp.length, _dims(dims or space_dims(r)), k)
        if kinematics == "positions":   # differences span frames: the whole stretch at once
            from ..tracks.convert import heading_from_velocity, velocity

            p = _flat(np.asarray(sp.position[first:], np.float64), acc.dims)
            v = velocity(t[first:], p)
            acc.add(t[first:], p, v, heading_from_velocity(v), sp.alive[first:])
            return acc.result(f"{Path(r.path).name} ({name})")
        for a in range(first, r.n_frames, BLOCK):
            b = min(r.n_frames, a + BLOCK)
            acc.add(t[a:b], sp.position[a:b], sp.velocity[a:b], sp.heading[a:b], sp.alive[a:b])
        return acc.result(f"{Path(r.path).name} ({name})")
    finally:
        if own:
            r.close()


__all__ = ["Measures", "MEASURES", "SCALARS", "K_NEIGHBOURS", "measure_arrays", "measure_run", "default_species",
           "space_dims", "heading_source"]
