"""Initial layout geometry of a species: where its fish start, how they face, how long they are.

Layouts (``[species.initial]``): line, grid, box, sphere, disc. Each holds a
number of fish that do not overlap (:func:`layout_capacity`, checked by
:func:`school.config.parse_config`); the positions, headings and lengths are
drawn whole-array from the run's one :class:`numpy.random.Generator`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .body import build_tables
from .errors import SchoolError
from .species import Body

if TYPE_CHECKING:  # for the annotations only: school.config imports this module
    from .config import Species

__all__ = ["body_reach", "min_separation", "abreast_width", "layout_capacity", "layout_positions",
           "initial_headings", "initial_lengths"]


# ---------------------------------------------------------------- separation


def body_reach(body: Body) -> float:
    """Largest distance from the centre of mass to the body surface, in L (straight body)."""
    t = build_tables(body)
    hw = max(body.profile.half_width) * body.profile.width_scale
    return float(np.max(np.abs(t.rest[:, 0]))) + hw


def min_separation(sp: Species) -> float:
    """Centre-to-centre distance (m) the 3-D layouts keep between fish so that no two overlap.

    Parallel fish (a fixed heading) need one longest body length; fish facing
    random directions need twice the reach from the centre of mass.
    """
    lmax = sp.length * (1.0 + sp.length_jitter)
    if sp.initial.heading == "random":
        return 2.0 * body_reach(sp) * lmax
    return lmax


def abreast_width(sp: Species) -> float:
    """Width (m) a fish sweeps side to side: 2·(tail half-amplitude + half-width), longest fish."""
    lmax = sp.length * (1.0 + sp.length_jitter)
    hw = max(sp.profile.half_width) * sp.profile.width_scale
    return 2.0 * (sp.amplitude + hw) * lmax


# ---------------------------------------------------------------- cells


def _cells_box(size: np.ndarray, d: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres (M,3) of a box of ``size`` (3,) split into cells of at least ``d``; and cell sizes (3,)."""
    n = np.maximum(1, np.floor(size / d + 1e-9).astype(np.int64))
    c = np.where(n > 1, size / n, size)
    axes = [(np.arange(k) + 0.5) * ck - 0.5 * s for k, ck, s in zip(n, c, size)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return g, np.where(n > 1, c, size)


def _cells(sp: Species) -> tuple[np.ndarray, np.ndarray, float]:
    """Candidate cells of a 3-D layout: centres (M,3) relative to ``center``, cell sizes (3,), separation d (m)."""
    ini = sp.initial
    d = min_separation(sp)
    if ini.layout == "box":
        g, c = _cells_box(np.asarray(ini.size, float), d)
        return g, c, d
    r = ini.radius
    if ini.layout == "sphere":
        g, c = _cells_box(np.full(3, 2.0 * r), d)
        keep = np.einsum("ij,ij->i", g, g) <= r * r * (1 + 1e-12)
    else:  # disc, horizontal
        g, c = _cells_box(np.array([2.0 * r, 2.0 * r, 0.0]), d)
        keep = np.einsum("ij,ij->i", g[:, :2], g[:, :2]) <= r * r * (1 + 1e-12)
    return g[keep], c, d


def _grid_points(sp: Species) -> np.ndarray:
    """Lattice points (M,3) of ``spacing`` inside ``size``, centred, nearest the centre first."""
    ini = sp.initial
    size = np.asarray(ini.size, float)
    n = np.floor(size / ini.spacing + 1e-9).astype(np.int64) + 1
    axes = [(np.arange(k) - 0.5 * (k - 1)) * ini.spacing for k in n]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    order = np.argsort(np.einsum("ij,ij->i", g, g), kind="stable")
    return g[order]


def _axis_single(sp: Species, axis: int) -> bool:
    """True if the 3-D layout has one cell along ``axis`` (fish never neighbour along it)."""
    ini = sp.initial
    d = min_separation(sp)
    extent = ini.size[axis] if ini.layout == "box" else (0.0 if (ini.layout == "disc" and axis == 2) else 2 * ini.radius)
    return math.floor(extent / d + 1e-9) <= 1


# ---------------------------------------------------------------- layouts


def layout_capacity(sp: Species) -> tuple[int, float, str]:
    """How many fish the layout holds without overlap.

    Returns
    -------
    capacity : int
        Largest count (``2**62`` for a line, which grows with the count).
    need : float
        Smallest ``spacing`` (m) for line and grid, the separation (m) otherwise.
    what : str
        How the separation was chosen, for messages.
    """
    ini = sp.initial
    rnd = ini.heading == "random"
    what = "facing random directions" if rnd else "side by side"
    if ini.layout == "line":
        return 2**62, (min_separation(sp) if rnd else abreast_width(sp)), what
    what = "facing random directions" if rnd else "one body length apart"
    if ini.layout == "grid":
        size = np.asarray(ini.size, float)
        n = np.floor(size / ini.spacing + 1e-9).astype(np.int64) + 1
        return int(np.prod(n)), min_separation(sp), what
    g, _, d = _cells(sp)
    return int(g.shape[0]), d, what


def layout_positions(sp: Species, rng: np.random.Generator) -> np.ndarray:
    """Initial centres of mass (N,3), m, of one species.

    line: abreast, ``spacing`` apart, perpendicular to the heading in the
    horizontal plane (along y for random headings). grid: the ``spacing``
    lattice inside ``size`` (world axes), filled from the centre outward.
    box, sphere, disc: a random choice of distinct cells of at least the
    separation :func:`min_separation`, each fish jittered inside its cell so
    that no two come closer than the separation.
    """
    ini = sp.initial
    N = sp.count
    center = np.asarray(ini.center, float)
    if N == 0:
        return np.zeros((0, 3))
    if N == 1:
        return center[None, :].copy()
    if ini.layout == "line":
        if ini.heading == "random":
            lat = np.array([0.0, 1.0, 0.0])
        else:
            h = np.asarray(ini.heading, float)
            lat = np.array([-h[1], h[0], 0.0])
            nl = np.linalg.norm(lat)
            lat = lat / nl if nl > 1e-12 else np.array([0.0, 1.0, 0.0])
        off = (np.arange(N) - 0.5 * (N - 1)) * ini.spacing
        return center + off[:, None] * lat[None, :]
    if ini.layout == "grid":
        g = _grid_points(sp)
        if g.shape[0] < N:
            raise SchoolError(f"species {sp.name!r}: the grid holds {g.shape[0]} fish, not {N}")
        return center + g[:N]
    g, c, d = _cells(sp)
    if g.shape[0] < N:
        raise SchoolError(f"species {sp.name!r}: the {ini.layout} holds {g.shape[0]} fish, not {N}")
    pick = rng.choice(g.shape[0], size=N, replace=False)
    single = np.array([_axis_single(sp, a) for a in range(3)])
    half = np.where(single, 0.5 * c, np.maximum(0.5 * (c - d), 0.0))
    if ini.layout == "disc":
        half[2] = 0.0
    jitter = rng.uniform(-1.0, 1.0, size=(N, 3)) * half
    return center + g[pick] + jitter


def initial_headings(sp: Species, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Yaw and pitch (N,), rad.

    A vector heading gives every fish the same yaw and pitch. ``"random"``
    draws yaw uniform in [−π, π) and directions uniform over the sphere band
    |pitch| ≤ ``climb.max_pitch`` (the whole sphere for point agents).
    """
    N = sp.count
    h = sp.initial.heading
    if h == "random":
        pmax = math.radians(sp.climb.max_pitch) if sp.body == "swimmer" else 0.5 * math.pi
        u = rng.uniform(-1.0, 1.0, size=(2, N))
        yaw = math.pi * u[0]
        pitch = np.arcsin(u[1] * math.sin(pmax))
        return yaw, pitch
    v = np.asarray(h, float)
    return (np.full(N, math.atan2(v[1], v[0])), np.full(N, math.atan2(v[2], math.hypot(v[0], v[1]))))


def initial_lengths(sp: Species, rng: np.random.Generator) -> np.ndarray:
    """Body lengths (N,), m: uniform in ``length·(1 ± length_jitter)``."""
    u = rng.uniform(-1.0, 1.0, size=sp.count)
    return sp.length * (1.0 + sp.length_jitter * u)
