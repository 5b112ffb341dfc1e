"""``--as skel``: one UsdSkel skeleton per species, the renderer's fish bound once, one animation per fish.

Layout (``docs/export.md``), following UsdSkel's crowd conventions (instanced bind state,
per-instance animation sources)::

    /School/<species>/Skel                Scope
        Prototype                         class SkelRoot: the bind state every fish of the species shares
            Skeleton                      joints j00, j00/j01, ... j00/.../j<n>: n + 1, head first
            Body                          Mesh: the renderer's surface of a straight fish of unit length
        fish_0000, ...                    SkelRoot, instanceable, references Prototype; xformOp:translate =
                                          the head (m, per frame), xformOp:scale = L; skel:animationSource
        Animations/fish_0000, ...         SkelAnimation: joint rotations per frame, translations, scales

Joints. Joint j < n sits on backbone point j with the frame of the chord j → j+1 (x = forward, from
the tail toward the head; z = dorsal, ⟂ to x and nearest world +z, as the surface kernel takes it;
y = z × x); the tail joint n takes the last chord's frame. In the joint's parent frame a chord is
then a pure translation (−|c|/L, 0, 0), constant for a body that keeps its length (every simulated
one does), so a run's translations are written once per fish; the tail joint's x-scale n·|c|/L
stretches the fins behind the tail as the renderer does when a backbone stretches.

Skinning. A vertex of the template at station s in segment j (fraction u) is bound to joints j and
j + 1 with weights 1 − u and u; vertices behind the tail (fins, u > 1) to the tail joint alone. The
linear blend then puts the vertex on the chord between the two joints, exactly where the renderer
puts its station, and blends the two frames; it equals the renderer's surface to a few 0.1 % of L.
"""

from __future__ import annotations

import numpy as np

from .prims import _Group, _Held, body_frames, quaternions, species_colors, static_mesh, surface_detail

TRANSLATION_HOLD = 1e-5     # L: a chord changing less than this keeps its written value (float32 noise is ~3e-6)


def joint_paths(n: int) -> list[str]:
    """UsdSkel joint paths of a chain of n + 1 joints, head first: ``j00``, ``j00/j01``, ..."""
    names = [f"j{k:02d}" for k in range(n + 1)]
    return ["/".join(names[:k + 1]) for k in range(n + 1)]


def chord_frames(backbone: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint frames and chord lengths of backbones.

    Parameters
    ----------
    backbone : array (M, n+1, 3) m, head first

    Returns
    -------
    R : ndarray (M, n+1, 3, 3)
        Columns forward, left, dorsal in world axes: joint j < n takes chord j → j+1, the tail joint the last chord.
    length : ndarray (M, n) m
        Chord lengths.
    """
    bb = np.asarray(backbone, np.float64)
    c = bb[:, :-1] - bb[:, 1:]                                   # toward the head
    length = np.linalg.norm(c, axis=2)
    c = np.where(length[..., None] > 1e-12, c, np.array([1.0, 0.0, 0.0]))   # a zero chord: any frame
    M, n = c.shape[:2]
    R = body_frames(c.reshape(-1, 3)).reshape(M, n, 3, 3)
    return np.concatenate([R, R[:, -1:]], axis=1), length


def joint_pose(backbone: np.ndarray, length: np.ndarray):
    """UsdSkel joint-local pose of M fish.

    Parameters
    ----------
    backbone : array (M, n+1, 3) m
    length : array (M,) m, body lengths

    Returns
    -------
    rotations : ndarray (M, n+1, 4)
        Unit quaternions (x, y, z, w): the root's in skeleton space (= world axes), the others relative to the parent.
    translations : ndarray (M, n+1, 3)
        L; the root's is 0 (the fish prim carries the head position), joint j's (−|c_{j−1}|/L, 0, 0).
    scales : ndarray (M, n+1, 3)
        1, except the tail joint's x: n·|c_{n−1}|/L.
    head : ndarray (M, 3) m, backbone point 0.
    """
    bb = np.asarray(backbone, np.float64)
    M, P = bb.shape[:2]
    n = P - 1
    L = np.asarray(length, np.float64)
    R, chord = chord_frames(bb)
    local = R.copy()
    local[:, 1:] = np.swapaxes(R[:, :-1], -1, -2) @ R[:, 1:]           # R_{j−1}ᵀ · R_j
    rot = quaternions(local.reshape(-1, 3, 3)).reshape(M, P, 4)
    trans = np.zeros((M, P, 3))
    trans[:, 1:, 0] = -chord / L[:, None]
    scales = np.ones((M, P, 3))
    scales[:, -1, 0] = n * chord[:, -1] / L
    return rot, trans, scales, bb[:, 0].copy()


def skin_influences(tpl) -> tuple[np.ndarray, np.ndarray]:
    """(joint indices (V, 2) int32, weights (V, 2) float32) of the template's vertices (see the module doc)."""
    seg = np.asarray(tpl.seg, np.int64)
    u = np.asarray(tpl.frac, np.float64)
    n = tpl.segments
    idx = np.stack([seg, seg + 1], axis=1)
    w = np.stack([1.0 - u, u], axis=1)
    behind = u > 1.0
    idx[behind] = n
    w[behind] = (1.0, 0.0)
    return idx.astype(np.int32), w.astype(np.float32)


def rest_surface(tpl) -> tuple[np.ndarray, np.ndarray]:
    """Points and normals (V, 3) float32 of the renderer's straight fish of unit length, head at the origin, +x."""
    from ..viz.mesh import fill_surface, straight_backbone

    pts = np.zeros((tpl.n_vertices, 3), np.float32)
    nrm = np.zeros_like(pts)
    fill_surface(tpl, straight_backbone(tpl.segments, 1.0)[None], 1.0, True, pts, nrm)
    return pts, nrm


class _Sparse:
    """Per-fish arrays written as one default value while they stay within ``tol`` of it; a fish whose array
    moves further is time-sampled from then on (earlier frames back-filled with the held value)."""

    def __init__(self, layer, paths, make, tol: float):
        self.layer, self.paths, self.make, self.tol = layer, paths, make, tol
        self.value = None
        self.sampled = np.zeros(len(paths), bool)
        self.times: list[float] = []

    def author(self, t: float, value: np.ndarray) -> None:
        if self.value is None:
            self.value = value.copy()
            for p, v in zip(self.paths, self.value):
                self.layer.GetAttributeAtPath(p).default = self.make(v)
        else:
            moved = np.abs(value - self.value).reshape(len(value), -1).max(axis=1) > self.tol
            for m in np.flatnonzero(moved & ~self.sampled):
                old = self.make(self.value[m])
                for t0 in self.times:
                    self.layer.SetTimeSample(self.paths[m], t0, old)
            self.sampled |= moved
            self.value[moved] = value[moved]
        for m in np.flatnonzero(self.sampled):
            self.layer.SetTimeSample(self.paths[m], t, self.make(self.value[m]))
        self.times.append(t)


class _Spec:
    """An attribute written straight into the layer (``Set(value, time)``, as a UsdAttribute takes it)."""

    def __init__(self, layer, path):
        self.layer, self.path = layer, path

    def Set(self, value, t) -> None:  # noqa: N802  (UsdAttribute's name)
        self.layer.SetTimeSample(self.path, t.GetValue(), value)


def _attribute(prim, name: str, tp, value=None, uniform: bool = False, interpolation: str | None = None):
    from pxr import Sdf

    a = Sdf.AttributeSpec(prim, name, tp, Sdf.VariabilityUniform if uniform else Sdf.VariabilityVarying)
    if interpolation:
        a.SetInfo("interpolation", interpolation)
    if value is not None:
        a.default = value
    return a


def _animation_spec(layer, path: str, joints: list[str]) -> None:
    """An empty SkelAnimation over ``joints`` (its arrays are written per frame)."""
    from pxr import Sdf

    T = Sdf.ValueTypeNames
    prim = Sdf.CreatePrimInLayer(layer, path)
    prim.specifier, prim.typeName = Sdf.SpecifierDef, "SkelAnimation"
    _attribute(prim, "joints", T.TokenArray, joints, uniform=True)
    for name, tp in (("rotations", T.QuatfArray), ("translations", T.Float3Array), ("scales", T.Half3Array)):
        _attribute(prim, name, tp)


def _fish_spec(layer, path: str, proto: str, anim: str, length: float, fish: int, tint) -> None:
    """One fish: an instanceable SkelRoot referencing the species' bind state, driven by its animation."""
    from pxr import Gf, Sdf

    T = Sdf.ValueTypeNames
    prim = Sdf.CreatePrimInLayer(layer, path)
    prim.specifier, prim.typeName = Sdf.SpecifierDef, "SkelRoot"
    prim.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["SkelBindingAPI"]))
    prim.referenceList.Prepend(Sdf.Reference(primPath=Sdf.Path(proto)))
    prim.instanceable = True
    Sdf.RelationshipSpec(prim, "skel:animationSource", custom=False).targetPathList.explicitItems = [Sdf.Path(anim)]
    _attribute(prim, "xformOp:translate", T.Float3)
    _attribute(prim, "xformOp:scale", T.Float3, Gf.Vec3f(length))
    _attribute(prim, "xformOpOrder", T.TokenArray, ["xformOp:translate", "xformOp:scale"], uniform=True)
    _attribute(prim, "visibility", T.Token, uniform=False)
    _attribute(prim, "primvars:school:fish", T.Int, fish, interpolation="constant")
    _attribute(prim, "primvars:school:mode", T.Int, interpolation="constant")
    _attribute(prim, "primvars:school:alive", T.Bool, interpolation="constant")
    _attribute(prim, "primvars:school:tint", T.Color3f, Gf.Vec3f(*map(float, tint)), interpolation="constant")


class SkelGroup(_Group):
    """One species as skeletal fish: a shared bind state, one instance and one animation per member fish.

    ``members`` (sorted fish indices, default all) are the fish written; ``near`` (F, N) bool, optional, hides a
    member at the exported frames where it is not near (the level-of-detail stage of :func:`~school.export.usd.
    write_usd`).
    """

    def __init__(self, stage, path, sp, k, src, per_fish, members=None, near=None):
        super().__init__(stage, path, sp, k, src, True)
        self.members = np.arange(self.N) if members is None else np.asarray(members, np.int64)
        self.near = near
        self.elements = ("backbone", "alive", "mode")
        width = max(4, len(str(self.N - 1)))
        self.names = [f"fish_{i:0{width}d}" for i in self.members]

    @property
    def active(self) -> bool:
        return self.members.size > 0

    def define(self):
        from pxr import Gf, Sdf, UsdGeom, UsdSkel, Vt

        from ..viz.mesh import template_for_species

        if not self.active:
            return
        stage = self.stage
        rings, ring_points = surface_detail(sum(s.count for s in self.src.species))
        tpl = template_for_species(self.sp, rings, ring_points)
        n = tpl.segments
        joints = joint_paths(n)
        base = f"{self.path}/Skel"
        UsdGeom.Scope.Define(stage, base)
        proto = f"{base}/Prototype"
        root = UsdSkel.Root.Define(stage, proto)
        root.GetPrim().SetSpecifier(Sdf.SpecifierClass)       # a template: drawn only through the fish
        skel = UsdSkel.Skeleton.Define(stage, f"{proto}/Skeleton")
        skel.CreateJointsAttr(joints)
        bind = [Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(-k / n, 0.0, 0.0)) for k in range(n + 1)]
        rest = [Gf.Matrix4d(1.0)] + [Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(-1.0 / n, 0.0, 0.0))] * n
        skel.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
        skel.CreateRestTransformsAttr(Vt.Matrix4dArray(rest))

        pts, nrm = rest_surface(tpl)
        body = static_mesh(stage, f"{proto}/Body", tpl, pts, nrm)
        V = tpl.n_vertices
        colors = species_colors(self.src, self.k, self.sp, tpl).reshape(self.N, V, 3)
        # As the instancer: the mean countershaded colour on the shared mesh, each fish's tint on its prim.
        body.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex).Set(
            Vt.Vec3fArray.FromNumpy(colors.mean(axis=0).astype(np.float32)))
        binding = UsdSkel.BindingAPI.Apply(body.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        ji, jw = skin_influences(tpl)
        binding.CreateJointIndicesPrimvar(False, 2).Set(Vt.IntArray.FromNumpy(ji.reshape(-1)))
        binding.CreateJointWeightsPrimvar(False, 2).Set(Vt.FloatArray.FromNumpy(jw.reshape(-1)))
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))

        UsdGeom.Scope.Define(stage, f"{base}/Animations")
        layer = stage.GetRootLayer()
        tints = colors.mean(axis=1)
        names = [(f"{base}/Animations/{name}", f"{base}/{name}") for name in self.names]
        with Sdf.ChangeBlock():      # thousands of prims: written as specs, without recomposing between them
            for (anim, fish), i in zip(names, self.members):
                _animation_spec(layer, anim, joints)
                _fish_spec(layer, fish, proto, anim, float(self.length[i]), int(i), tints[i])
        P = Sdf.Path
        self.layer = layer
        self.rot_paths = [P(a).AppendProperty("rotations") for a, _ in names]
        self.head_paths = [P(f).AppendProperty("xformOp:translate") for _, f in names]
        self.fish_mode = [_Spec(layer, P(f).AppendProperty("primvars:school:mode")) for _, f in names]
        self.fish_alive = [_Spec(layer, P(f).AppendProperty("primvars:school:alive")) for _, f in names]
        self.visibility = [_Spec(layer, P(f).AppendProperty("visibility")) for _, f in names]
        self.translations = _Sparse(layer, [P(a).AppendProperty("translations") for a, _ in names],
                                    lambda v: Vt.Vec3fArray.FromNumpy(v.astype(np.float32)), TRANSLATION_HOLD)
        # Scales are half precision in UsdSkel: compared as written, so a body that keeps its length writes one.
        self.scales = _Sparse(layer, [P(a).AppendProperty("scales") for a, _ in names],
                              lambda v: Vt.Vec3hArray.FromNumpy(v.astype(np.float16)), 0.0)
        self.last_q = None
        self.shown = _Held()

    def frame(self, t, fd) -> None:
        from pxr import Gf, Vt

        m = self.members
        rot, trans, scales, head = joint_pose(fd.now["backbone"][m], self.length[m])
        if self.last_q is not None:     # q and −q are one rotation: keep the one nearest the last frame's
            rot = np.where((np.einsum("mjq,mjq->mj", rot, self.last_q) < 0.0)[..., None], -rot, rot)
        self.last_q = rot
        time = t.GetValue()
        q = rot.astype(np.float32)
        for j in range(m.size):
            self.layer.SetTimeSample(self.rot_paths[j], time, Vt.QuatfArray.FromNumpy(q[j]))
            self.layer.SetTimeSample(self.head_paths[j], time, Gf.Vec3f(*map(float, head[j])))
        self.translations.author(time, trans)
        self.scales.author(time, scales.astype(np.float16).astype(np.float64))
        alive = np.asarray(fd.now["alive"], bool)[m]
        shown = alive if self.near is None else alive & self.near[fd.k][m]
        for j in self.shown.changed(shown):
            self.visibility[j].Set("inherited" if shown[j] else "invisible", t)
        self.held_states(t, np.asarray(fd.now["mode"])[m], alive)


__all__ = ["SkelGroup", "joint_paths", "chord_frames", "joint_pose", "skin_influences", "rest_surface",
           "TRANSLATION_HOLD"]
