"""What every USD representation of the fish shares: colours, surface detail, body frames,
quaternions, the static prototype mesh, and the per-species group base class.

:mod:`school.export.usd` (mesh, curves, instancer) and :mod:`school.export.skel` (UsdSkel)
build on these; :mod:`school.export.motion` uses the quaternions.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import SchoolError
from .source import Source


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The renderer's colours are display (sRGB) values; USD's displayColor is linear."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def surface_detail(n_fish: int) -> tuple[int, int]:
    """(rings, ring_points) of the renderer's fish for a scene of n_fish (``Scene._build_fish``)."""
    from ..viz.scene import LOD_FISH, Look

    look = Look()
    many = n_fish > LOD_FISH
    return look.rings or (10 if many else 14), look.ring_points or (8 if many else 10)


def species_colors(src: Source, k: int, sp, tpl) -> np.ndarray:
    """Vertex colours (N·V, 3) linear 0..1 of species k, as the renderer tints them (``Scene._build_fish``)."""
    from ..viz.color import fish_tints, vertex_colors
    from ..viz.scene import Look

    look = Look()
    seed = int(src.run.seed) if src.run.seed >= 0 else 0
    base = sp.color if sp.color is not None and sp.color.shape == (sp.count, 3) else np.full((sp.count, 3), 0.6)
    tints = fish_tints(base, seed * 1009 + k, look.color_jitter)
    return srgb_to_linear(vertex_colors(tpl, tints, look.back_darkness) / 255.0).astype(np.float32)


def body_frames(heading: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3), columns = forward, left, dorsal in world axes, for unit headings (N, 3).

    The dorsal axis is the one ⟂ to the heading nearest world +z, as the surface kernel takes it.
    """
    f = np.asarray(heading, np.float64)
    f = f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-12)
    d = np.stack([-f[:, 2] * f[:, 0], -f[:, 2] * f[:, 1], 1.0 - f[:, 2] ** 2], axis=1)
    nd = np.linalg.norm(d, axis=1)
    vertical = nd < 1e-6
    if vertical.any():   # a vertical fish: any horizontal dorsal axis (the kernel's choice)
        fv = f[vertical]
        d[vertical] = np.stack([1.0 - fv[:, 0] ** 2, -fv[:, 0] * fv[:, 1], -fv[:, 0] * fv[:, 2]], axis=1)
        nd = np.linalg.norm(d, axis=1)
    d /= nd[:, None]
    return np.stack([f, np.cross(d, f), d], axis=2)


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) as (x, y, z, w) of rotations (N, 3, 3) (Shepperd's method)."""
    m = R
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    case = np.argmax(np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1), axis=1)
    q = np.empty((R.shape[0], 4))
    for c in range(4):
        i = case == c
        if not i.any():
            continue
        a = m[i]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[i])
            q[i] = np.stack([(a[:, 2, 1] - a[:, 1, 2]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s,
                             (a[:, 1, 0] - a[:, 0, 1]) / s, 0.25 * s], axis=1)
        elif c == 1:
            s = 2.0 * np.sqrt(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2])
            q[i] = np.stack([0.25 * s, (a[:, 0, 1] + a[:, 1, 0]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s,
                             (a[:, 2, 1] - a[:, 1, 2]) / s], axis=1)
        elif c == 2:
            s = 2.0 * np.sqrt(1.0 + a[:, 1, 1] - a[:, 0, 0] - a[:, 2, 2])
            q[i] = np.stack([(a[:, 0, 1] + a[:, 1, 0]) / s, 0.25 * s, (a[:, 1, 2] + a[:, 2, 1]) / s,
                             (a[:, 0, 2] - a[:, 2, 0]) / s], axis=1)
        else:
            s = 2.0 * np.sqrt(1.0 + a[:, 2, 2] - a[:, 0, 0] - a[:, 1, 1])
            q[i] = np.stack([(a[:, 0, 2] + a[:, 2, 0]) / s, (a[:, 1, 2] + a[:, 2, 1]) / s, 0.25 * s,
                             (a[:, 1, 0] - a[:, 0, 1]) / s], axis=1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def profile_widths(sp, n_points: int) -> np.ndarray:
    """Full lateral width / L at n_points evenly spaced control points, head first (the mesh's outline)."""
    from scipy.interpolate import PchipInterpolator

    s = np.asarray(sp.profile_s, np.float64)
    w = np.asarray(sp.profile_half_width, np.float64)
    u = np.linspace(0.0, 1.0, n_points)
    if s.ndim != 1 or s.size < 2 or w.shape != s.shape or np.any(np.diff(s) <= 0):
        raise SchoolError(f"particles/{sp.name}: profile_s / profile_half_width are not a rising table "
                          "(allowed: the species profile of docs/run-file.md)")
    return 2.0 * np.maximum(PchipInterpolator(s, w)(np.clip(u, s[0], s[-1])), 0.0)


@njit(cache=True)
def _bounds(points):
    """(2, 3) min and max of points (M, 3): one pass (numpy's axis-0 min/max cost 5x more here)."""
    out = np.empty((2, 3), points.dtype)
    for k in range(3):
        out[0, k] = np.inf
        out[1, k] = -np.inf
    for i in range(points.shape[0]):
        for k in range(3):
            v = points[i, k]
            if v < out[0, k]:
                out[0, k] = v
            if v > out[1, k]:
                out[1, k] = v
    return out


def static_mesh(stage, path: str, tpl, pts: np.ndarray, nrm: np.ndarray):
    """A UsdGeom.Mesh of one fish that does not move: the template's triangles, points and vertex normals (V, 3)."""
    from pxr import UsdGeom, Vt

    m = UsdGeom.Mesh.Define(stage, path)
    m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    m.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)     # the template winds outward, CCW
    m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    m.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(nrm)).SetMetadata("interpolation", UsdGeom.Tokens.vertex)
    m.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(tpl.n_faces, 3, np.int32)))
    m.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(tpl.faces.reshape(-1).astype(np.int32)))
    m.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([pts.min(axis=0), pts.max(axis=0)])))
    return m


class _Held:
    """Author an int/bool per-fish value only at frames where it changes (USD holds them between samples)."""

    def __init__(self):
        self.last = None

    def changed(self, value: np.ndarray) -> np.ndarray:
        """Indices of fish whose value differs from the last authored one (all on the first call)."""
        if self.last is None:
            idx = np.arange(value.shape[0])
        else:
            idx = np.flatnonzero(value != self.last)
        self.last = value.copy()
        return idx


class _Group:
    """One species in one representation: defines its prims, then takes frames."""

    def __init__(self, stage, path: str, sp, k: int, src: Source, per_fish: bool):
        self.stage, self.path, self.sp, self.k, self.src, self.per_fish = stage, path, sp, k, src, per_fish
        self.N = sp.count
        self.length = np.asarray(sp.length, np.float64)
        self.mode_held, self.alive_held = _Held(), _Held()
        self.fish_paths = [f"{path}/fish_{i:0{max(4, len(str(self.N - 1)))}d}" for i in range(self.N)]
        self.elements = ("backbone", "alive", "mode")

    @property
    def active(self) -> bool:
        """Whether the group takes frames (it has fish)."""
        return self.N > 0

    # -- per-fish attributes -------------------------------------------
    def _fish_primvars(self, prim, fish: int):
        from pxr import Sdf, UsdGeom

        pv = UsdGeom.PrimvarsAPI(prim)
        pv.CreatePrimvar("school:fish", Sdf.ValueTypeNames.Int, UsdGeom.Tokens.constant).Set(int(fish))
        return (pv.CreatePrimvar("school:mode", Sdf.ValueTypeNames.Int, UsdGeom.Tokens.constant),
                pv.CreatePrimvar("school:alive", Sdf.ValueTypeNames.Bool, UsdGeom.Tokens.constant))

    def _merged_primvars(self, prim, interpolation: str, per_element: int):
        """Per-fish primvars on a merged prim: values (N,), indexed to every point when per_element > 1."""
        from pxr import Sdf, UsdGeom, Vt

        pv = UsdGeom.PrimvarsAPI(prim)
        out = []
        for name, tp in (("school:fish", Sdf.ValueTypeNames.IntArray), ("school:mode", Sdf.ValueTypeNames.IntArray),
                         ("school:alive", Sdf.ValueTypeNames.BoolArray)):
            p = pv.CreatePrimvar(name, tp, interpolation)
            if per_element > 1:
                p.SetIndices(Vt.IntArray.FromNumpy(np.repeat(np.arange(self.N, dtype=np.int32), per_element)))
            out.append(p)
        out[0].Set(Vt.IntArray.FromNumpy(np.arange(self.N, dtype=np.int32)))
        return out[1], out[2]

    def held_states(self, t, mode: np.ndarray, alive: np.ndarray) -> None:
        from pxr import Vt

        mode = np.asarray(mode, np.int32)
        alive = np.asarray(alive, bool)
        if self.per_fish:
            for i in self.mode_held.changed(mode):
                self.fish_mode[i].Set(int(mode[i]), t)
            for i in self.alive_held.changed(alive):
                self.fish_alive[i].Set(bool(alive[i]), t)
        else:
            if self.mode_held.changed(mode).size:
                self.mode_pv.Set(Vt.IntArray.FromNumpy(mode), t)
            if self.alive_held.changed(alive).size:
                self.alive_pv.Set(Vt.BoolArray.FromNumpy(alive), t)
