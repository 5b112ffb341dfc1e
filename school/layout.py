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

__all__ = ["body_reach", "body_extent", "min_separation", "abreast_width", "layout_capacity", "layout_positions",
           "initial_headings", "initial_lengths"]


# ---------------------------------------------------------------- separation


def body_reach(body: Body) -> float:
    """Largest distance from the centre of mass to the body surface, in L (straight body)."""
    t = build_tables(body)
    hw = max(body.profile.half_width) * body.profile.width_scale
    return float(np.max(np.abs(t.rest[:, 0]))) + hw


def body_extent(body: Body) -> float:
    """Length (L) of one body with its rounded ends: the backbone and the end caps of the capsules
    the contact model and :func:`school.measure.overlap` see (each segment a capsule of its
    midpoint's half-width). The drawn surface ends at the snout and tail, inside the caps; the
    backbone does not stretch, so a bent body is never longer."""
    p, n = body.profile, body.segments
    s = np.linspace(0.0, 1.0, n + 1)
    r = np.interp(0.5 * (s[:-1] + s[1:]), p.s, p.half_width) * p.width_scale  # (n,) capsule radii, L
    return float(np.max(s[1:] + r) - np.min(s[:-1] - r))


def min_separation(sp: Species) -> float:
    """Centre-to-centre distance (m) the 3-D layouts keep between fish so that no two overlap.

    Parallel fish (a fixed heading) need the body's extent (:func:`body_extent`: one body length
    and its rounded head and tail) along their axis and, for tail beats in any phase, the width
    they sweep (:func:`abreast_width`) across it. The layouts put fish at the centres of cells at
    least this wide, so a heading along a world axis needs the larger of the two (a neighbour is
    either in line, one extent ahead, or off the axis by a whole cell), and any other heading their
    hypotenuse (two centres that close are either that far apart along the heading or that far
    across it). Fish facing random directions need twice the reach from the centre of mass. Longest
    fish. Point agents facing one way keep one body length (the spacing before the extent was
    counted).
    """
    lmax = sp.length * (1.0 + sp.length_jitter)
    if sp.initial.heading == "random":
        return 2.0 * body_reach(sp) * lmax
    if sp.body != "swimmer":  # point agents keep one length: the seeded point-agent scenes of
        return lmax            # tests/test_predators.py depend on their start (their caps may touch)
    along, across = body_extent(sp) * lmax, abreast_width(sp)
    h = np.abs(np.asarray(sp.initial.heading, float))
    if np.count_nonzero(h > 1e-12 * h.max()) == 1:
        return max(along, across)
    return math.hypot(along, across)


def abreast_width(sp: Species) -> float:
    """Width (m) a fish sweeps side to side: 2·(tail half-amplitude + half-width), longest fish."""
    lmax = sp.length * (1.0 + sp.length_jitter)
    hw = max(sp.profile.half_width) * sp.profile.width_scale
    return 2.0 * (sp.amplitude + hw) * lmax


# ---------------------------------------------------------------- cells
#
# Nothing here builds every cell: a layout of radius 1e5 m has ~1e17 cells. Capacities are counted
# per row of cells (a row's cells inside a sphere or disc are one run of indices, found from its
# ends), and positions map N drawn indices to their cells. The counts, the order of the cells and
# the draws are those of listing every cell, so a seed gives the layout that listing would give.

EXACT_ROWS = 1 << 18   # rows of a sphere or disc counted one by one; beyond, a lower bound (see _ball_bound)
MAX_CELLS = 2**62      # larger cell counts are reported as this (int64 indices end near 2**63)
COARSE = 1 << 20       # cells per axis of a lattice too fine to index: coarser cells keep the separation


def _per_axis(s: float, d: float) -> int:
    """Cells of at least ``d`` along a length ``s`` (a Python int, 1 if ``s < 2d``; 2**62 if uncountable)."""
    q = s / d if d > 0 else math.inf
    return max(1, math.floor(q + 1e-9)) if q < MAX_CELLS else MAX_CELLS


def _lattice(size, d: float, coarse: bool = False) -> tuple[list[int], np.ndarray]:
    """Cells per axis (3 Python ints) and cell sizes (3,) m of a box ``size`` (3,) split into cells of at
    least ``d``; ``coarse``: at most :data:`COARSE` cells per axis."""
    size = np.asarray(size, float)
    n = [_per_axis(s, d) for s in size]
    if coarse:
        n = [min(k, COARSE) for k in n]
    c = np.array([s / k if k > 1 else s for s, k in zip(size, n)])
    return n, c


def _axis(idx: np.ndarray, c: float, s: float) -> np.ndarray:
    """Centres (m) of cells ``idx`` along one axis of length ``s`` cut into cells of ``c``, centred on 0."""
    return (idx + 0.5) * c - 0.5 * s


def _sq(*cols: np.ndarray) -> np.ndarray:
    """Squared norms of the points whose coordinates are ``cols`` (the einsum every count uses)."""
    g = np.stack(np.broadcast_arrays(*cols), axis=-1)
    return np.einsum("ij,ij->i", g, g)


def _round(sp: Species) -> tuple[list[int], np.ndarray, np.ndarray, float]:
    """A sphere's or disc's lattice: cells per axis, cell sizes (3,), the box (3,) m, and r² with its tolerance."""
    r = sp.initial.radius
    box = np.array([2.0 * r, 2.0 * r, 2.0 * r if sp.initial.layout == "sphere" else 0.0])
    n, c = _lattice(box, min_separation(sp))
    return n, c, box, r * r * (1 + 1e-12)


def _rows(sp: Species) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Cells of a sphere or disc, row by row: row coordinates (R, 2) int64 (sphere: ix, iy; disc: ix, 0),
    first and end index (R,) of the run of cells inside along the row's axis (z; y for a disc).
    None when there are more than :data:`EXACT_ROWS` rows."""
    n, c, box, r2 = _round(sp)
    disc = sp.initial.layout == "disc"
    if (n[0] if disc else n[0] * n[1]) > EXACT_ROWS:
        return None
    if disc:
        ij = np.stack([np.arange(n[0]), np.zeros(n[0], np.int64)], axis=1)
        fixed = [_axis(ij[:, 0], c[0], box[0])]
    else:
        ij = np.stack(np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij"), axis=-1).reshape(-1, 2)
        fixed = [_axis(ij[:, 0], c[0], box[0]), _axis(ij[:, 1], c[1], box[1])]
    ax = 1 if disc else 2
    m, cm, sm = n[ax], c[ax], box[ax]

    def inside(k):  # the enumeration's own test of cell k of every row; False off the row
        on = (k >= 0) & (k < m)
        return on & (_sq(*fixed, _axis(np.clip(k, 0, m - 1), cm, sm)) <= r2)

    # A row's cells inside are one run of indices around the middle (z² only grows away from it).
    # Start from where the circle crosses the row, then move each end to the exact test's answer.
    mid = np.full(ij.shape[0], m // 2, np.int64)
    mid = np.where(inside(mid), mid, (m - 1) // 2)
    has = inside(mid)
    w = np.sqrt(np.maximum(r2 - _sq(*fixed), 0.0))
    lo = np.minimum(np.clip(np.ceil((0.5 * sm - w) / cm - 0.5), 0, m).astype(np.int64), mid)
    hi = np.maximum(np.clip(np.floor((0.5 * sm + w) / cm - 0.5) + 1, 0, m).astype(np.int64), mid + 1)
    while True:  # one cell per pass; one or two passes in practice
        step_lo = (~inside(lo)).astype(np.int64) - inside(lo - 1)
        step_hi = inside(hi).astype(np.int64) - ~inside(hi - 1)
        step_lo[~has] = 0
        step_hi[~has] = 0
        if not (step_lo.any() or step_hi.any()):
            break
        lo += step_lo
        hi += step_hi
    return ij, np.where(has, lo, 0), np.where(has, hi, 0)


def _ball_bound(sp: Species) -> int:
    """A lower bound of the cells of a sphere or disc whose rows are not counted: every point of the ball
    (disc) of radius r − (half a cell diagonal + one cell) lies in a cell whose centre is inside."""
    n, c, box, _ = _round(sp)
    if sp.initial.layout == "disc":
        rc = 0.5 * n[0] - 0.5 * math.sqrt(2.0) - 1.0
        return int(math.pi * max(rc, 0.0) ** 2)
    rc = 0.5 * n[0] - 0.5 * math.sqrt(3.0) - 1.0
    return int(4.0 / 3.0 * math.pi * max(rc, 0.0) ** 3)


def _grid_axes(sp: Species) -> list[int]:
    """Lattice points per axis of a grid (Python ints)."""
    step = sp.initial.spacing
    return [min(math.floor(s / step + 1e-9), MAX_CELLS) + 1 if s / step < MAX_CELLS else MAX_CELLS + 1
            for s in sp.initial.size]


def _grid_points(sp: Species, N: int) -> np.ndarray:
    """The ``N`` lattice points (N,3) of ``spacing`` inside ``size`` nearest the centre, nearest first (ties
    in lattice order), from a cube around the centre grown until it surely holds them."""
    n = _grid_axes(sp)
    step = sp.initial.spacing
    h = step * ((3.0 * N / (4.0 * math.pi)) ** (1.0 / 3.0) + 2.0)
    while True:
        axes, whole = [], True
        for k in n:
            mid = 0.5 * (k - 1)
            a = max(0, math.floor(mid - h / step) - 1)
            b = min(k, math.ceil(mid + h / step) + 2)
            whole &= a == 0 and b == k
            axes.append((np.arange(a, b) - mid) * step)
        g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        d2 = np.einsum("ij,ij->i", g, g)
        # every point within h·(1 - 1e-9) of the centre is in the cube: if N are, the N nearest are too
        if whole or np.count_nonzero(d2 <= (h * (1.0 - 1e-9)) ** 2) >= N:
            break
        h *= 2.0
    order = np.argsort(d2, kind="stable")
    return g[order[:N]]


def _axis_single(sp: Species, axis: int) -> bool:
    """True if the 3-D layout has one cell along ``axis`` (fish never neighbour along it)."""
    ini = sp.initial
    d = min_separation(sp)
    extent = ini.size[axis] if ini.layout == "box" else (0.0 if (ini.layout == "disc" and axis == 2) else 2 * ini.radius)
    return math.floor(extent / d + 1e-9) <= 1


def _cell_count(sp: Species) -> int:
    """Cells of a box, sphere or disc (exact; a lower bound for a sphere or disc of more than
    :data:`EXACT_ROWS` rows, which already exceeds the largest count a species may have)."""
    if sp.initial.layout == "box":
        return math.prod(_lattice(sp.initial.size, min_separation(sp))[0])
    rows = _rows(sp)
    if rows is None:
        return _ball_bound(sp)
    return int((rows[2] - rows[1]).sum())


def _pick_box(sp: Species, N: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Centres (N,3) of N distinct cells of a box, drawn uniformly, and the cell sizes (3,)."""
    size = np.asarray(sp.initial.size, float)
    d = min_separation(sp)
    n, c = _lattice(size, d)
    if math.prod(n) > MAX_CELLS:  # too fine to index: coarser cells, still >= d apart
        n, c = _lattice(size, d, coarse=True)
    pick = rng.choice(math.prod(n), size=N, replace=False)
    idx = np.unravel_index(pick, n)
    return np.stack([_axis(i, ck, s) for i, ck, s in zip(idx, c, size)], axis=1), c


def _pick_round(sp: Species, N: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Centres (N,3) of N distinct cells of a sphere or disc, drawn uniformly, and the cell sizes (3,)."""
    rows = _rows(sp)
    _, c, box, r2 = _round(sp)
    ax = 1 if sp.initial.layout == "disc" else 2
    if rows is not None:  # the k-th cell inside, in lattice order, as if every cell were listed
        ij, lo, hi = rows
        count = hi - lo
        end = np.cumsum(count)
        if end[-1] < N:
            raise SchoolError(f"species {sp.name!r}: the {sp.initial.layout} holds {int(end[-1])} fish, not {N}")
        pick = rng.choice(int(end[-1]), size=N, replace=False)
        row = np.searchsorted(end, pick, side="right")
        k = lo[row] + pick - (end[row] - count[row])
        idx = [ij[row, 0], k, np.zeros(N, np.int64)] if ax == 1 else [ij[row, 0], ij[row, 1], k]
        return np.stack([_axis(i, ck, s) for i, ck, s in zip(idx, c, box)], axis=1), c
    # more rows than can be counted: at least _ball_bound cells, far more than N, so distinct cells
    # are drawn by rejection (uniform over the cells inside, each batch's repeats dropped)
    n, c = _lattice(box, min_separation(sp), coarse=True)
    flat = np.zeros(0, np.int64)
    while flat.size < N:
        b = 2 * (N - flat.size) + 16
        idx = [rng.integers(0, k, size=b) for k in n]
        xyz = [_axis(i, ck, s) for i, ck, s in zip(idx, c, box)]
        ok = _sq(*xyz[:ax + 1]) <= r2
        f = ((idx[0] * n[1] + idx[1]) * n[2] + idx[2])[ok]
        f = f[~np.isin(f, flat)]
        _, first = np.unique(f, return_index=True)
        flat = np.concatenate([flat, f[np.sort(first)]])
    idx = np.unravel_index(flat[:N], n)
    return np.stack([_axis(i, ck, s) for i, ck, s in zip(idx, c, box)], axis=1), c


# ---------------------------------------------------------------- layouts


def layout_capacity(sp: Species) -> tuple[int, float, str]:
    """How many fish the layout holds without overlap, computed without listing its cells.

    Returns
    -------
    capacity : int
        Largest count (``2**62`` for a line, which grows with the count; at most ``2**62``). A sphere
        or disc of more than :data:`EXACT_ROWS` rows of cells gives a lower bound, above 10^7.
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
    what = "facing random directions" if rnd else "a body's extent apart"
    if ini.layout == "grid":
        return min(math.prod(_grid_axes(sp)), MAX_CELLS), min_separation(sp), what
    return min(_cell_count(sp), MAX_CELLS), min_separation(sp), what


def layout_positions(sp: Species, rng: np.random.Generator) -> np.ndarray:
    """Initial centres of mass (N,3), m, of one species.

    line: abreast, ``spacing`` apart, perpendicular to the heading in the
    horizontal plane (along y for random headings). grid: the ``spacing``
    lattice inside ``size`` (world axes), filled from the centre outward.
    box, sphere, disc: a random choice of distinct cells of at least the
    separation :func:`min_separation`, each fish jittered inside its cell so
    that no two come closer than the separation. Memory is O(N) whatever the
    layout's size: only the N chosen cells are ever built.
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
        cap = math.prod(_grid_axes(sp))
        if cap < N:
            raise SchoolError(f"species {sp.name!r}: the grid holds {cap} fish, not {N}")
        return center + _grid_points(sp, N)
    if ini.layout == "box":
        cap = math.prod(_lattice(ini.size, min_separation(sp))[0])
        if cap < N:
            raise SchoolError(f"species {sp.name!r}: the box holds {cap} fish, not {N}")
        g, c = _pick_box(sp, N, rng)
    else:
        g, c = _pick_round(sp, N, rng)
    d = min_separation(sp)
    single = np.array([_axis_single(sp, a) for a in range(3)])
    half = np.where(single, 0.5 * c, np.maximum(0.5 * (c - d), 0.0))
    if ini.layout == "disc":
        half[2] = 0.0
    jitter = rng.uniform(-1.0, 1.0, size=(N, 3)) * half
    return center + g + jitter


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
