"""`school export` (issues 8 and 17): USD stages for animation pipelines (meshes, curves, instancer, UsdSkel
crowds, level of detail, motion blur), tidy CSV/Parquet tables.

The run file is synthetic (school.viz.synthetic: the real recorder, a prescribed swimming wave)
with 6 mackerel, one tuna predator, one obstacle and a fish that dies at frame 1; swim modes
and two events are then written into it (the run-file contract of docs/run-file.md), so that
mode changes and events have something to round-trip.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from school.cli import main
from school.errors import SchoolError
from school.export import export
from school.io import open_run
from school.viz.mesh import fill_surface, straight_backbone, template_for_species
from school.viz.synthetic import write_synthetic_run

N_FISH, N_FRAMES, DEAD = 6, 6, 2
OBSTACLE = ((2.0, 0.5, 0.6), 0.4)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = write_synthetic_run(tmp_path_factory.mktemp("run") / "run.h5", n_fish=N_FISH, frames=N_FRAMES,
                               predators=1, obstacles=[OBSTACLE], seed=11, dead=(DEAD,))
    with h5py.File(path, "r+") as f:
        mode = f["particles/mackerel/mode/value"]
        m = mode[()]
        m[2:4, 1] = 1            # fish 1 turns at frames 2-3
        m[4:, 3] = 2             # fish 3 makes a rapid start from frame 4
        mode[...] = m
        t = f["particles/mackerel/position/time"][()]
        ev = f["events"]
        for k, v in {"time": [t[2], t[4]], "species": [0, 0], "fish": [1, 3], "kind": [0, 1],
                     "value": [0.75, -2.0]}.items():
            ev[k].resize((2,))
            ev[k][:] = v
    return path


@pytest.fixture(scope="module")
def exported(run_file, tmp_path_factory):
    """``exported(name, **kw) -> Path``: the run exported once per (name, options) for the module."""
    out_dir = tmp_path_factory.mktemp("out")
    cache = {}

    def get(name, **kw):
        key = (name, tuple(sorted(kw.items())))
        if key not in cache:
            cache[key] = export(run_file, out_dir / name, **kw).path
        return cache[key]

    return get


def usd_problems(path) -> list[str]:
    """What usdchecker reports on the stage: UsdUtils.ComplianceChecker where usd-core still has it,
    else the UsdValidation validators usdchecker runs (all but the usdz package ones). Warnings count."""
    from pxr import Usd, UsdUtils

    if hasattr(UsdUtils, "ComplianceChecker"):
        c = UsdUtils.ComplianceChecker(arkit=False, skipARKitRootLayerCheck=False, rootPackageOnly=False,
                                       skipVariants=False, verbose=False)
        c.CheckCompliance(str(path))
        return list(c.GetErrors()) + list(c.GetFailedChecks()) + list(c.GetWarnings())
    from pxr import UsdValidation as V

    reg = V.ValidationRegistry()
    names = [m.name for m in reg.GetAllValidatorMetadata() if "UsdzValidators" not in m.GetKeywords()
             and not m.isSuite]
    ctx = V.ValidationContext(reg.GetOrLoadValidatorsByName(names))
    errors = ctx.Validate(Usd.Stage.Open(str(path)))
    return [e.GetErrorAsString() for e in errors
            if e.GetType() in (V.ValidationErrorType.Error, V.ValidationErrorType.Warn)]


def stage(path):
    from pxr import Usd

    s = Usd.Stage.Open(str(path))
    assert s is not None
    return s


def vec(value) -> np.ndarray:
    return np.asarray(value, np.float64)


# -- USD validity and metadata ---------------------------------------------------------------
@pytest.mark.parametrize("name,kw", [
    ("mesh.usdc", {}), ("mesh_pf.usda", {"per_fish": True}), ("curves.usda", {"as_": "curves"}),
    ("curves_pf.usdc", {"as_": "curves", "per_fish": True}), ("inst.usd", {"as_": "instancer"}),
    ("skel.usdc", {"as_": "skel"}), ("skel_lod.usda", {"as_": "skel", "lod_distance": 1000.0})])
def test_stage_passes_usdchecker(exported, name, kw):
    """USD validity: every representation (merged and per fish, .usd/.usda/.usdc) passes the compliance checker."""
    assert usd_problems(exported(name, **kw)) == []


def test_checker_flags_a_stage_without_metadata(tmp_path):
    """USD validity: the checker used above does fail a stage without upAxis, metersPerUnit and defaultPrim."""
    from pxr import Usd, UsdGeom

    s = Usd.Stage.CreateNew(str(tmp_path / "bad.usda"))
    UsdGeom.Xform.Define(s, "/X")
    s.Save()
    assert len(usd_problems(tmp_path / "bad.usda")) >= 2


def test_stage_metadata_species_predators_obstacles(exported, run_file):
    """Stage metadata (Z up, 1 m per unit, time codes per second = run frame rate, start/end = the frames
    exported), one Xform per species with predators included, the obstacle of the config as a sphere."""
    from pxr import UsdGeom

    s = stage(exported("meta.usda", frames="1:5"))
    assert UsdGeom.GetStageUpAxis(s) == "Z"
    assert UsdGeom.GetStageMetersPerUnit(s) == 1.0
    assert s.GetTimeCodesPerSecond() == 30.0 and s.GetFramesPerSecond() == 30.0
    assert (s.GetStartTimeCode(), s.GetEndTimeCode()) == (1.0, 4.0)
    assert s.GetDefaultPrim().GetPath().pathString == "/School"
    with open_run(run_file) as run:
        clock = s.GetPrimAtPath("/School").GetAttribute("school:time")
        assert clock.GetTimeSamples() == [1.0, 2.0, 3.0, 4.0]
        assert [clock.Get(i) for i in range(1, 5)] == list(run.times[1:5])
    roles = {p.GetName(): p.GetAttribute("school:role").Get() for p in s.GetPrimAtPath("/School").GetChildren()
             if p.HasAttribute("school:role")}
    assert roles == {"mackerel": "prey", "tuna": "predator"}
    assert s.GetPrimAtPath("/School/tuna").IsA(UsdGeom.Xform)
    sphere = UsdGeom.Sphere(s.GetPrimAtPath("/School/Obstacles/Sphere_0"))
    assert sphere.GetRadiusAttr().Get() == pytest.approx(OBSTACLE[1])
    m = sphere.ComputeLocalToWorldTransform(1.0)
    assert vec(m.ExtractTranslation()) == pytest.approx(np.array(OBSTACLE[0]))


# -- USD round trips ---------------------------------------------------------------------------
def expected_surface(run, sp, frame, alive=None):
    """The renderer's surface of one species at one frame (same template, same kernel); ``alive`` overrides
    the run's (True draws caught fish too)."""
    from school.export.usd import surface_detail

    tpl = template_for_species(sp, *surface_detail(sum(s.count for s in (run[n] for n in run.species))))
    pts = np.zeros((sp.count * tpl.n_vertices, 3), np.float32)
    nrm = np.zeros_like(pts)
    fill_surface(tpl, sp.backbone[frame], sp.length, np.asarray(sp.alive[frame] if alive is None else alive, bool),
                 pts, nrm)
    return tpl, pts, nrm


@pytest.mark.parametrize("per_fish", [False, True])
def test_mesh_round_trip(exported, run_file, per_fish):
    """USD round trip (--as mesh, merged and --per-fish): the stage's points and normals at sampled frames are
    the renderer's surface of the run's backbones, to float32; topology is fixed and the same as the renderer's."""
    from pxr import UsdGeom

    s = stage(exported(f"rt_mesh_{per_fish}.usdc", per_fish=per_fish))
    with open_run(run_file) as run:
        for name in run.species:
            sp = run[name]
            for frame in (0, 3, N_FRAMES - 1):
                tpl, pts, nrm = expected_surface(run, sp, frame)
                V = tpl.n_vertices
                if per_fish:
                    meshes = [UsdGeom.Mesh(s.GetPrimAtPath(f"/School/{name}/fish_{i:04d}")) for i in range(sp.count)]
                    got = np.concatenate([vec(m.GetPointsAttr().Get(frame)) for m in meshes])
                    got_n = np.concatenate([vec(m.GetNormalsAttr().Get(frame)) for m in meshes])
                    idx = vec(meshes[-1].GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
                    assert np.array_equal(idx, tpl.faces)
                else:
                    m = UsdGeom.Mesh(s.GetPrimAtPath(f"/School/{name}/Fish"))
                    got, got_n = vec(m.GetPointsAttr().Get(frame)), vec(m.GetNormalsAttr().Get(frame))
                    idx = vec(m.GetFaceVertexIndicesAttr().Get()).reshape(sp.count, -1, 3)
                    assert np.array_equal(idx - V * np.arange(sp.count)[:, None, None],
                                          np.broadcast_to(tpl.faces, idx.shape))
                    assert m.GetFaceVertexIndicesAttr().GetNumTimeSamples() == 0
                np.testing.assert_array_equal(got, pts.astype(np.float64))
                np.testing.assert_array_equal(got_n, nrm.astype(np.float64))
                if name == "mackerel" and frame > 0:     # the dead fish collapses onto its head, as drawn
                    dead = got[DEAD * V:(DEAD + 1) * V]
                    assert np.ptp(dead, axis=0).max() == 0.0


def test_mesh_colours_are_the_renderers(exported, run_file):
    """--as mesh: the per-vertex displayColor is the renderer's colour (per-fish tint and countershading),
    stored linear; fish differ in colour."""
    from pxr import UsdGeom

    from school.viz.scene import Scene

    s = stage(exported("rt_mesh_False.usdc", per_fish=False))
    with Scene(run_file, size=(64, 48)) as scene:
        rgb = np.asarray(scene.mesh.point_data["rgb"], np.float64)
    lin = np.concatenate([vec(UsdGeom.Mesh(s.GetPrimAtPath(f"/School/{n}/Fish")).GetDisplayColorAttr().Get())
                          for n in ("mackerel", "tuna")])
    srgb = np.where(lin <= 0.0031308, lin * 12.92, 1.055 * lin ** (1 / 2.4) - 0.055)
    assert np.abs(srgb * 255.0 - rgb).max() < 0.51
    with open_run(run_file) as run:
        V = template_for_species(run["mackerel"]).n_vertices
    per_fish_mean = lin[:N_FISH * V].reshape(N_FISH, V, 3).mean(axis=1)
    assert per_fish_mean.std(axis=0).max() > 1e-3


@pytest.mark.parametrize("per_fish", [False, True])
def test_curves_round_trip(exported, run_file, per_fish):
    """USD round trip (--as curves): one linear curve per fish whose points at sampled frames are the run's
    backbone to float32 (a dead fish collapses onto its head), widths = the profile's full width × L."""
    from pxr import UsdGeom
    from scipy.interpolate import PchipInterpolator

    s = stage(exported(f"rt_curves_{per_fish}.usda", as_="curves", per_fish=per_fish))
    with open_run(run_file) as run:
        for name in run.species:
            sp = run[name]
            P = sp.backbone.shape[2]
            if per_fish:
                curves = [UsdGeom.BasisCurves(s.GetPrimAtPath(f"/School/{name}/fish_{i:04d}")) for i in range(sp.count)]
            else:
                curves = [UsdGeom.BasisCurves(s.GetPrimAtPath(f"/School/{name}/Backbones"))]
            assert all(c.GetTypeAttr().Get() == "linear" for c in curves)
            counts = np.concatenate([vec(c.GetCurveVertexCountsAttr().Get()) for c in curves])
            assert np.array_equal(counts, np.full(sp.count, P))
            widths = np.concatenate([vec(c.GetWidthsAttr().Get()) for c in curves]).reshape(sp.count, P)
            half = PchipInterpolator(sp.profile_s, sp.profile_half_width)(np.linspace(0, 1, P))
            np.testing.assert_allclose(widths, 2 * half[None] * sp.length[:, None], rtol=1e-6)
            for frame in (0, 2, N_FRAMES - 1):
                got = np.concatenate([vec(c.GetPointsAttr().Get(frame)) for c in curves]).reshape(sp.count, P, 3)
                want = sp.backbone[frame].astype(np.float64)
                alive = np.asarray(sp.alive[frame], bool)
                np.testing.assert_array_equal(got[alive], want[alive])
                if (~alive).any():
                    np.testing.assert_array_equal(got[~alive], np.repeat(want[~alive, :1], P, axis=1))


def test_instancer_round_trip(exported, run_file):
    """USD round trip (--as instancer): positions are the run's centres of mass and scales its lengths (float32);
    orientations (quath, x y z w) turn the prototype's +x to the heading; each instance of the prototype is the
    renderer's surface of a straight fish at that pose (float32 with orientationsf; the rigid level of detail)."""
    from pxr import Gf, UsdGeom

    s = stage(exported("rt_inst.usdc", as_="instancer"))
    with open_run(run_file) as run:
        for name in run.species:
            sp = run[name]
            inst = UsdGeom.PointInstancer(s.GetPrimAtPath(f"/School/{name}/Instancer"))
            proto = UsdGeom.Mesh(s.GetPrimAtPath(inst.GetPrototypesRel().GetTargets()[0]))
            local = vec(proto.GetPointsAttr().Get())
            bb0, p0, h0 = sp.backbone[0], sp.position[0], sp.heading[0]
            c = float(np.median(np.einsum("ij,ij->i", bb0[:, 0] - p0, h0) / sp.length))
            tpl = template_for_species(sp)
            for frame in (0, 3, N_FRAMES - 1):
                pos, head = sp.position[frame], sp.heading[frame]
                np.testing.assert_array_equal(vec(inst.GetPositionsAttr().Get(frame)), pos.astype(np.float64))
                np.testing.assert_array_equal(vec(inst.GetScalesAttr().Get(frame)),
                                              np.repeat(sp.length[:, None], 3, axis=1).astype(np.float64))
                quats = inst.GetOrientationsAttr().Get(frame)
                fwd = np.array([np.array(Gf.Matrix3d(Gf.Quatd(q)))[0] for q in quats])   # row vectors: +x → row 0
                np.testing.assert_allclose(fwd, head, atol=3e-3)
                xf = inst.ComputeInstanceTransformsAtTime(frame, frame, UsdGeom.PointInstancer.IncludeProtoXform,
                                                          UsdGeom.PointInstancer.IgnoreMask)
                for i in range(sp.count):
                    M = np.array(xf[i])
                    got = np.c_[local, np.ones(len(local))] @ M
                    want = np.zeros((tpl.n_vertices, 3), np.float32)
                    straight = straight_backbone(tpl.segments, sp.length[i], pos[i] + c * sp.length[i] * head[i],
                                                 head[i])
                    fill_surface(tpl, straight[None], sp.length[i], True, want, np.zeros_like(want))
                    np.testing.assert_allclose(got[:, :3], want, atol=2e-6 * max(1.0, np.abs(want).max()))
            if name == "mackerel":
                assert list(inst.GetInvisibleIdsAttr().Get(0)) == []
                assert list(inst.GetInvisibleIdsAttr().Get(1)) == [DEAD]


@pytest.mark.parametrize("name,kw", [("rt_mesh_False.usdc", {}), ("rt_mesh_True.usdc", {"per_fish": True}),
                                     ("rt_curves_False.usda", {"as_": "curves"}),
                                     ("rt_inst.usdc", {"as_": "instancer"})])
def test_fish_id_mode_alive_attributes(exported, run_file, name, kw):
    """Custom attributes: every fish prim or instance carries its fish id, its swim mode at every frame and
    alive at every frame (primvars:school:*), as the run file has them; mode names sit on the species Xform."""
    from pxr import UsdGeom

    s = stage(exported(name, **kw))
    prim_name = {"curves": "Backbones", "instancer": "Instancer"}.get(kw.get("as_"), "Fish")
    with open_run(run_file) as run:
        sp = run["mackerel"]
        assert list(s.GetPrimAtPath("/School/mackerel").GetAttribute("school:modeNames").Get()) == list(sp.mode.names)
        mode, alive = np.asarray(sp.mode[:]), np.asarray(sp.alive[:])
        assert len(np.unique(mode)) == 3 and not alive.all()          # the fixture changes both
        for frame in range(N_FRAMES):
            if kw.get("per_fish"):
                pvs = [UsdGeom.PrimvarsAPI(s.GetPrimAtPath(f"/School/mackerel/fish_{i:04d}")) for i in range(sp.count)]
                got = {k: [p.GetPrimvar(f"school:{k}").Get(frame) for p in pvs] for k in ("fish", "mode", "alive")}
            else:
                pv = UsdGeom.PrimvarsAPI(s.GetPrimAtPath(f"/School/mackerel/{prim_name}"))
                got = {k: list(pv.GetPrimvar(f"school:{k}").Get(frame)) for k in ("fish", "mode", "alive")}
                flat = pv.GetPrimvar("school:mode").ComputeFlattened(frame)
                per = len(flat) // sp.count
                assert list(flat) == list(np.repeat(mode[frame], per))
            assert got["fish"] == list(range(sp.count))
            assert got["mode"] == list(mode[frame])
            assert got["alive"] == list(alive[frame])


# -- tables ------------------------------------------------------------------------------------
def test_csv_round_trip(exported, run_file):
    """CSV round trip: read with the standard library csv module, one row per fish per frame gives the run
    file's time, species, fish, position, velocity, heading, mode and alive; the events table gives its events."""
    path = exported("tracks.csv")
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    with open(path.with_name("tracks.events.csv"), newline="") as fh:
        events = list(csv.DictReader(fh))
    with open_run(run_file) as run:
        counts = [run[n].count for n in run.species]
        assert len(rows) == N_FRAMES * sum(counts)
        k = 0
        for frame in range(N_FRAMES):
            for name in run.species:
                sp = run[name]
                for i in range(sp.count):
                    r = rows[k]
                    k += 1
                    assert (int(r["frame"]), float(r["time"]), r["species"], int(r["fish"])) == \
                        (frame, run.times[frame], name, i)
                    for el, cols in (("position", "x y z"), ("velocity", "vx vy vz"), ("heading", "hx hy hz")):
                        got = np.array([np.float32(r[c]) for c in cols.split()])
                        np.testing.assert_array_equal(got, sp[el][frame, i])
                    assert r["mode"] == sp.mode.names[sp.mode[frame, i]]
                    assert r["alive"] == ("1" if sp.alive[frame, i] else "0")
        ev = run.events
        assert [(float(e["time"]), e["species"], int(e["fish"]), e["kind"], float(e["value"])) for e in events] == \
            [(t, ev["species_names"][s], f, ev["kind_names"][kd], v) for t, s, f, kd, v in
             zip(ev["time"], ev["species"], ev["fish"], ev["kind"], ev["value"])]
        assert len(events) == 2


def test_csv_frame_range_and_events_in_it(run_file, tmp_path):
    """--frames A:B for tables: only those frames, and only the events between their times."""
    res = export(run_file, tmp_path / "part.csv", frames="3:6")
    with open(res.path, newline="") as fh:
        frames = sorted({int(r["frame"]) for r in csv.DictReader(fh)})
    with open(tmp_path / "part.events.csv", newline="") as fh:
        kinds = [r["kind"] for r in csv.DictReader(fh)]
    assert frames == [3, 4, 5] and res.frames == range(3, 6)
    assert kinds == ["rapid_start"]


def test_parquet_without_pyarrow_is_one_clear_error(run_file, tmp_path, monkeypatch):
    """.parquet without pyarrow: one SchoolError naming the file and saying to install pyarrow; nothing written."""
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(SchoolError, match=r"tracks\.parquet: .*pip install pyarrow"):
        export(run_file, tmp_path / "tracks.parquet")
    assert list(tmp_path.iterdir()) == []


def test_parquet_round_trip(run_file, tmp_path):
    """.parquet (when pyarrow is installed): typed columns give the run file's values and its events."""
    pq = pytest.importorskip("pyarrow.parquet")
    export(run_file, tmp_path / "tracks.parquet")
    t = pq.read_table(tmp_path / "tracks.parquet").to_pydict()
    with open_run(run_file) as run:
        sp = run["mackerel"]
        sel = [k for k, (s, f) in enumerate(zip(t["species"], t["fish"])) if s == "mackerel" and f == 4]
        np.testing.assert_array_equal(np.array([[t[c][k] for c in "xyz"] for k in sel], np.float32),
                                      sp.position[:, 4])
        assert [t["alive"][k] for k in sel] == list(sp.alive[:, 4])
    assert pq.read_table(tmp_path / "tracks.events.parquet").num_rows == 2


# -- errors and the command ----------------------------------------------------------------------
def _corrupt(run_file, tmp_path):
    p = tmp_path / "corrupt.h5"
    data = bytearray(run_file.read_bytes())
    data[:64] = b"\x00" * 64            # no HDF5 signature any more
    p.write_bytes(bytes(data))
    return p


def _truncated(run_file, tmp_path):
    p = tmp_path / "truncated.h5"
    p.write_bytes(run_file.read_bytes()[:4096])
    return p


def _foreign(run_file, tmp_path):
    p = tmp_path / "foreign.h5"
    with h5py.File(p, "w") as f:
        f["x"] = np.arange(3)
    return p


@pytest.mark.parametrize("make,out,opts,names", [
    (_corrupt, "shot.usdc", [], ["corrupt.h5", "allowed"]),
    (_truncated, "tracks.csv", [], ["truncated.h5", "allowed"]),
    (_foreign, "shot.usda", [], ["foreign.h5", "allowed"]),
    (None, "shot.usdc", ["--frames", "3:3"], ["run.h5", "selects no frames", "allowed: A:B"]),
    (None, "tracks.csv", ["--frames", "9:20"], ["run.h5", "allowed: A:B"]),
    (None, "shot.abc", [], ["shot.abc", "allowed: .usd, .usda, .usdc, .csv, .parquet"]),
    (None, "tracks.csv", ["--as", "curves"], ["tracks.csv", "allowed"]),
    (None, "shot.usda", ["--as", "instancer", "--per-fish"], ["--per-fish", "allowed"]),
])
def test_bad_input_is_one_clear_error(run_file, tmp_path, capsys, monkeypatch, make, out, opts, names):
    """Bad input (corrupt, truncated or foreign run file, empty frame range, unknown extension, an option that
    does not apply): `school export` exits 2 with one line naming the file and the allowed values, no traceback,
    and leaves no output behind."""
    src = make(run_file, tmp_path) if make else run_file
    out_dir = tmp_path / "out"
    code = main(["export", str(src), "-o", str(out_dir / out), "--no-progress", *opts])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("school: ") and "Traceback" not in err
    for n in names:
        assert n in err
    assert not out_dir.exists() or list(out_dir.iterdir()) == []


def test_cli_exports_with_progress_bar(run_file, tmp_path, capsys):
    """`school export RUN.h5 -o SHOT.usda --as curves --frames A:B`: writes the stage, shows a progress bar on
    stderr, reports the frames and rate."""
    out = tmp_path / "shot.usda"
    assert main(["export", str(run_file), "-o", str(out), "--as", "curves", "--frames", "1:4"]) == 0
    cap = capsys.readouterr()
    assert "export shot.usda" in cap.err and "3/3" in cap.err
    assert f"wrote {out}" in cap.out and "3 frames (1..3) at 30 fps" in cap.out
    assert stage(out).GetEndTimeCode() == 3.0


# -- issue 17: skeletal fish, motion blur, level of detail ---------------------------------------
def skinned_world_points(s, root_path: str, frame: float) -> np.ndarray:
    """The points (V, 3) of the one mesh bound under the SkelRoot at root_path, skinned by usd-core's own
    UsdSkel (Cache + skinning query, through the instance) and placed in the world by the fish prim."""
    from pxr import Usd, UsdGeom, UsdSkel

    cache = UsdSkel.Cache()
    root = UsdSkel.Root(s.GetPrimAtPath(root_path))
    pred = Usd.TraverseInstanceProxies()
    cache.Populate(root, pred)
    (binding,) = cache.ComputeSkelBindings(root, pred)
    skel = binding.GetSkeleton()
    xf = cache.GetSkelQuery(skel).ComputeSkinningTransforms(frame)
    (target,) = binding.GetSkinningTargets()
    pts = UsdGeom.Mesh(target.GetPrim()).GetPointsAttr().Get(frame)
    assert target.ComputeSkinnedPoints(xf, pts, frame)
    world = np.array(UsdGeom.Xformable(skel.GetPrim()).ComputeLocalToWorldTransform(frame))
    return (np.c_[vec(pts), np.ones(len(pts))] @ world)[:, :3]


def renderer_camera(run_file) -> np.ndarray:
    """(T, 3) camera positions of `school render`'s default camera (follow, 1280×720) at every frame."""
    from school.viz.scene import Scene

    with open_run(run_file) as run:
        T = run.n_frames
    out = np.zeros((T, 3))
    with Scene(run_file) as scene:
        for i in range(T):
            scene.update(i)
            out[i] = scene.plotter.camera.position
    return out


def test_skel_skinning_equals_the_renderers_surface(exported, run_file):
    """--as skel: the points usd-core's own UsdSkel skinning computes for every fish at sampled frames equal the
    renderer's surface of the run's backbones within 1 % of the fish's length (the linear blend of the two joints
    of each vertex's segment; the test run's synthetic backbones even stretch, which the tail joint's scale follows)."""
    s = stage(exported("skel.usdc", as_="skel"))
    worst = 0.0
    with open_run(run_file) as run:
        for name in run.species:
            sp = run[name]
            for frame in (0, 3, N_FRAMES - 1):
                tpl, want, _ = expected_surface(run, sp, frame)
                want = want.reshape(sp.count, tpl.n_vertices, 3)
                alive = np.asarray(sp.alive[frame], bool)
                for i in np.flatnonzero(alive):
                    got = skinned_world_points(s, f"/School/{name}/Skel/fish_{i:04d}", frame)
                    err = np.linalg.norm(got - want[i], axis=1).max() / sp.length[i]
                    worst = max(worst, err)
    assert worst < 0.01
    assert worst > 0.0          # a real comparison: the blend is not the renderer's kernel


def test_skel_follows_usdskel_crowd_conventions(exported, run_file):
    """--as skel: per species one skeleton of n + 1 joints (head first) and one skinned mesh, bound once in an
    instanced bind state (one scene-graph prototype per species); each fish an instanceable SkelRoot whose
    skel:animationSource is its own SkelAnimation; rotations time-sampled, and no per-vertex samples anywhere."""
    from pxr import Usd, UsdGeom, UsdSkel

    s = stage(exported("skel.usdc", as_="skel"))
    with open_run(run_file) as run:
        names = list(run.species)
        for name in names:
            sp = run[name]
            n = sp.backbone.shape[2] - 1
            skel = UsdSkel.Skeleton(s.GetPrimAtPath(f"/School/{name}/Skel/Prototype/Skeleton"))
            joints = list(skel.GetJointsAttr().Get())
            assert len(joints) == n + 1 and joints[-1].count("/") == n
            body = UsdSkel.BindingAPI(s.GetPrimAtPath(f"/School/{name}/Skel/Prototype/Body"))
            assert body.GetJointIndicesPrimvar().GetElementSize() == 2
            anims = set()
            for i in range(sp.count):
                fish = s.GetPrimAtPath(f"/School/{name}/Skel/fish_{i:04d}")
                assert fish.IsInstance() and fish.IsA(UsdSkel.Root)
                (src,) = UsdSkel.BindingAPI(fish).GetAnimationSourceRel().GetTargets()
                anim = UsdSkel.Animation(s.GetPrimAtPath(src))
                assert list(anim.GetJointsAttr().Get()) == joints
                assert anim.GetRotationsAttr().GetTimeSamples() == list(map(float, range(N_FRAMES)))
                anims.add(src)
            assert len(anims) == sp.count
    assert len(s.GetPrototypes()) == len(names)
    for prim in Usd.PrimRange.Stage(s, Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)):
        if prim.IsA(UsdGeom.PointBased):
            assert UsdGeom.PointBased(prim).GetPointsAttr().GetNumTimeSamples() == 0, prim.GetPath()


def test_skel_writes_translations_once_for_bodies_that_keep_their_length(run_file, tmp_path):
    """--as skel: a run whose bodies keep their segment lengths (here every backbone moved rigidly, as float32
    stores it) writes each fish's joint translations and scales once, not per frame; the skinning still matches."""
    from pxr import UsdSkel

    rigid = tmp_path / "rigid.h5"
    rigid.write_bytes(run_file.read_bytes())
    with h5py.File(rigid, "r+") as f:
        for g in f["particles"].values():
            bb, pos = g["backbone/value"], g["position/value"][()]
            b0 = bb[0].astype(np.float64)
            bb[...] = (b0[None] + (pos - pos[:1])[:, :, None, :]).astype(np.float32)
    s = stage(export(rigid, tmp_path / "rigid.usdc", as_="skel").path)
    anim = UsdSkel.Animation(s.GetPrimAtPath("/School/mackerel/Skel/Animations/fish_0001"))
    assert anim.GetTranslationsAttr().GetNumTimeSamples() == 0 and anim.GetScalesAttr().GetNumTimeSamples() == 0
    assert anim.GetRotationsAttr().GetNumTimeSamples() == N_FRAMES
    with open_run(rigid) as run:
        sp = run["mackerel"]
        tpl, want, _ = expected_surface(run, sp, N_FRAMES - 1)
        got = skinned_world_points(s, "/School/mackerel/Skel/fish_0001", N_FRAMES - 1)
        assert np.linalg.norm(got - want.reshape(sp.count, -1, 3)[1], axis=1).max() < 0.01 * sp.length[1]


def test_skel_fish_id_mode_alive_and_visibility(exported, run_file):
    """--as skel: each fish prim carries its id, its swim mode and alive at every frame (constant primvars), and is
    invisible once caught."""
    from pxr import UsdGeom

    s = stage(exported("skel.usdc", as_="skel"))
    with open_run(run_file) as run:
        sp = run["mackerel"]
        mode, alive = np.asarray(sp.mode[:]), np.asarray(sp.alive[:])
        for i in range(sp.count):
            prim = s.GetPrimAtPath(f"/School/mackerel/Skel/fish_{i:04d}")
            pv = UsdGeom.PrimvarsAPI(prim)
            assert pv.GetPrimvar("school:fish").Get() == i
            for frame in range(N_FRAMES):
                assert pv.GetPrimvar("school:mode").Get(frame) == mode[frame, i]
                assert pv.GetPrimvar("school:alive").Get(frame) == alive[frame, i]
                vis = UsdGeom.Imageable(prim).ComputeVisibility(frame)
                assert vis == ("inherited" if alive[frame, i] else "invisible")


def _velocity_check(points, velocity, run, sp, frame, stage_points_at):
    """Velocities at ``frame`` of the fish alive there and at both neighbours: the run's velocity plus the central
    difference of the points' offsets from the centre of mass (docs/export.md), and an extrapolation over one frame
    that lands much nearer the next frame's points than standing still does."""
    T = run.n_frames
    p, n = max(frame - 1, 0), min(frame + 1, T - 1)
    t = run.times
    ok = np.asarray(sp.alive[p], bool) & np.asarray(sp.alive[frame], bool) & np.asarray(sp.alive[n], bool)
    P = points.reshape(sp.count, -1, 3)
    Vel = velocity.reshape(sp.count, -1, 3)
    off = lambda k: stage_points_at(k) - sp.position[k].astype(np.float64)[:, None]  # noqa: E731
    want = sp.velocity[frame].astype(np.float64)[:, None] + (off(n) - off(p)) / (t[n] - t[p])
    np.testing.assert_allclose(Vel[ok], want[ok], atol=2e-4)
    if frame < T - 1:
        ahead = P[ok] + Vel[ok] * (t[frame + 1] - t[frame])
        nxt = stage_points_at(frame + 1)[ok]
        assert np.linalg.norm(ahead - nxt, axis=-1).mean() < 0.25 * np.linalg.norm(P[ok] - nxt, axis=-1).mean()
    assert np.all(Vel[~np.asarray(sp.alive[frame], bool)] == 0.0)


@pytest.mark.parametrize("name,kw", [("rt_mesh_False.usdc", {}), ("rt_curves_False.usda", {"as_": "curves"})])
def test_point_velocities_for_motion_blur(exported, run_file, name, kw):
    """Motion blur (--as mesh, --as curves): `velocities` at every frame, one per point, m/s: the run's centre-of-mass
    velocity plus the backbone's rate (central differences of the body's offsets, one-sided at the ends); zero on
    caught fish."""
    from pxr import UsdGeom

    s = stage(exported(name, **kw))
    with open_run(run_file) as run:
        for sp_name in run.species:
            sp = run[sp_name]
            if kw:
                prim = UsdGeom.PointBased(s.GetPrimAtPath(f"/School/{sp_name}/Backbones"))

                def at(k, sp=sp):
                    return sp.backbone[k].astype(np.float64)
            else:
                prim = UsdGeom.PointBased(s.GetPrimAtPath(f"/School/{sp_name}/Fish"))

                def at(k, sp=sp):
                    return expected_surface(run, sp, k, alive=True)[1].reshape(sp.count, -1, 3).astype(np.float64)
            assert prim.GetVelocitiesAttr().GetTimeSamples() == list(map(float, range(N_FRAMES)))
            for frame in (0, 2, N_FRAMES - 1):
                pts, vel = vec(prim.GetPointsAttr().Get(frame)), vec(prim.GetVelocitiesAttr().Get(frame))
                assert vel.shape == pts.shape
                _velocity_check(pts, vel, run, sp, frame, at)


YAW_RATE = 1.5       # rad/s, the turning run's mackerel
PITCH_RATE = 0.8     # rad/s, its tuna


@pytest.fixture(scope="module")
def turning_run(run_file, tmp_path_factory):
    """The module's run with headings that turn at known rates: the mackerel yaw about +z, the tuna pitches."""
    path = tmp_path_factory.mktemp("turn") / "turn.h5"
    path.write_bytes(run_file.read_bytes())
    with h5py.File(path, "r+") as f:
        t = f["particles/mackerel/heading/time"][()]
        for name, rate in (("mackerel", YAW_RATE), ("tuna", PITCH_RATE)):
            h = f[f"particles/{name}/heading/value"]
            phase = np.arange(h.shape[1]) * 0.7
            a = rate * t[:, None] + phase[None]
            if name == "mackerel":
                h[...] = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=2).astype(np.float32)
            else:
                h[...] = np.stack([np.cos(a), np.zeros_like(a), np.sin(a)], axis=2).astype(np.float32)
    return path


def test_instancer_velocities_and_angular_velocities(turning_run, tmp_path):
    """Motion blur (--as instancer): `velocities` are the run's velocities, `angularVelocities` (deg/s, world axes)
    the rate of the body frames; usd-core's own extrapolation from a frame then turns each instance halfway to the
    heading half a frame later, and a caught fish stands still."""
    from pxr import Gf, UsdGeom

    s = stage(export(turning_run, tmp_path / "turn.usdc", as_="instancer").path)
    rate = s.GetTimeCodesPerSecond()
    with open_run(turning_run) as run:
        for name, axis, w in (("mackerel", np.array([0.0, 0.0, 1.0]), YAW_RATE),
                              ("tuna", np.array([0.0, -1.0, 0.0]), PITCH_RATE)):
            sp = run[name]
            inst = UsdGeom.PointInstancer(s.GetPrimAtPath(f"/School/{name}/Instancer"))
            for frame in (0, 2, N_FRAMES - 1):
                alive = np.asarray(sp.alive[frame], bool)
                v = vec(inst.GetVelocitiesAttr().Get(frame))
                np.testing.assert_array_equal(v[alive], sp.velocity[frame][alive].astype(np.float64))
                assert np.all(v[~alive] == 0.0)
                omega = vec(inst.GetAngularVelocitiesAttr().Get(frame))
                np.testing.assert_allclose(omega[alive], np.degrees(w) * np.broadcast_to(axis, omega[alive].shape),
                                           rtol=1e-3, atol=1e-3)
                assert np.all(omega[~alive] == 0.0)
                half = 0.5 / rate                                # s: half a time code
                xf = inst.ComputeInstanceTransformsAtTime(frame + 0.5, frame, UsdGeom.PointInstancer.IncludeProtoXform,
                                                          UsdGeom.PointInstancer.IgnoreMask)
                h = sp.heading[frame].astype(np.float64)
                a = w * half
                if name == "mackerel":
                    c, s_ = np.cos(a), np.sin(a)
                    want = np.stack([c * h[:, 0] - s_ * h[:, 1], s_ * h[:, 0] + c * h[:, 1], h[:, 2]], axis=1)
                else:
                    c, s_ = np.cos(a), np.sin(a)
                    want = np.stack([c * h[:, 0] - s_ * h[:, 2], h[:, 1], s_ * h[:, 0] + c * h[:, 2]], axis=1)
                for i in np.flatnonzero(alive):
                    row = np.array(Gf.Matrix4d(xf[int(i)]).ExtractRotationMatrix())[0]
                    np.testing.assert_allclose(row / np.linalg.norm(row), want[i], atol=3e-3)
                assert np.abs(want - h).max() > 5e-3             # half a frame does turn the fish


def test_lod_stage_near_fish_skeletal_far_fish_points(run_file, tmp_path):
    """--lod-distance D: in one stage the fish within D of the renderer's default camera are skeletal and the others
    instancer points: at every frame each living fish is drawn by exactly one of them, and a skeletal fish's
    school:fish is its instancer id."""
    from pxr import UsdGeom

    cam = renderer_camera(run_file)
    with open_run(run_file) as run:
        dist = {n: np.linalg.norm(np.asarray(run[n].position[:], np.float64) - cam[:, None], axis=2)
                for n in run.species}
    D = float(np.median(dist["mackerel"]))
    s = stage(export(run_file, tmp_path / "lod.usda", lod_distance=D).path)
    assert s.GetRootLayer().customLayerData["school:lod_distance"] == D
    assert usd_problems(tmp_path / "lod.usda") == []
    with open_run(run_file) as run:
        for name in run.species:
            sp = run[name]
            near = dist[name] <= D
            inst = UsdGeom.PointInstancer(s.GetPrimAtPath(f"/School/{name}/Instancer"))
            assert list(inst.GetIdsAttr().Get()) == list(range(sp.count))
            fish_pv = list(UsdGeom.PrimvarsAPI(inst.GetPrim()).GetPrimvar("school:fish").Get())
            assert fish_pv == list(range(sp.count))
            skel = {i: s.GetPrimAtPath(f"/School/{name}/Skel/fish_{i:04d}") for i in range(sp.count)}
            for i, prim in skel.items():
                assert bool(prim) == bool(near[:, i].any())
                if prim:
                    assert UsdGeom.PrimvarsAPI(prim).GetPrimvar("school:fish").Get() == i
            for frame in range(N_FRAMES):
                alive = np.asarray(sp.alive[frame], bool)
                hidden = set(inst.GetInvisibleIdsAttr().Get(frame))
                for i in range(sp.count):
                    as_points = i not in hidden
                    as_skel = bool(skel[i]) and UsdGeom.Imageable(skel[i]).ComputeVisibility(frame) == "inherited"
                    assert (as_points, as_skel) == ((alive[i] and not near[frame, i]), (alive[i] and near[frame, i]))
    assert (dist["mackerel"] <= D).any() and (dist["mackerel"] > D).any()


def test_school_export_skel_with_lod_through_the_installed_command(run_file, tmp_path):
    """The installed `school export RUN.h5 -o SHOT.usd --as skel --lod-distance D`, as a subprocess: exit 0, the
    report line, and a skeletal stage with its instancer."""
    import os
    import shutil
    import subprocess

    exe = Path(sys.executable).with_name("school")
    exe = str(exe) if exe.exists() else shutil.which("school")
    assert exe, "the `school` command is not installed (pip install -e .)"
    out = tmp_path / "shot.usd"
    r = subprocess.run([exe, "export", str(run_file), "-o", str(out), "--as", "skel", "--lod-distance", "1000",
                        "--no-progress"], capture_output=True, text=True, env={**os.environ, "NUMBA_NUM_THREADS": "1"},
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"wrote {out}" in r.stdout and f"{N_FRAMES} frames" in r.stdout
    s = stage(out)
    assert s.GetRootLayer().customLayerData["school:representation"] == "skel"
    assert s.GetPrimAtPath("/School/mackerel/Skel/fish_0000").IsInstance()
    assert s.GetPrimAtPath("/School/mackerel/Instancer")


@pytest.mark.parametrize("out,opts,names", [
    ("shot.usda", ["--as", "mesh", "--lod-distance", "5"], ["--lod-distance", "allowed: --lod-distance with --as skel"]),
    ("shot.usda", ["--lod-distance", "-1"], ["--lod-distance", "allowed: a positive distance"]),
    ("shot.usda", ["--lod-distance", "near"], ["--lod-distance", "allowed: a positive distance"]),
    ("tracks.csv", ["--lod-distance", "5"], ["tracks.csv", "allowed"]),
    ("shot.usda", ["--as", "skel", "--per-fish"], ["--per-fish", "allowed"]),
])
def test_bad_skel_and_lod_options_are_one_clear_error(run_file, tmp_path, capsys, out, opts, names):
    """--as skel / --lod-distance misuse: exit 2, one line naming the option and the allowed values, nothing written."""
    out_dir = tmp_path / "out"
    code = main(["export", str(run_file), "-o", str(out_dir / out), "--no-progress", *opts])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("school: ")
    for n in names:
        assert n in err
    assert not out_dir.exists() or list(out_dir.iterdir()) == []


def test_velocities_use_the_runs_neighbouring_frames_whatever_the_step(exported, run_file, tmp_path):
    """--frames A:B:S: velocities at an exported frame are those of the full export (the run's frames k ± 1, not
    k ± S), for points and instances alike."""
    full_mesh, full_inst = stage(exported("rt_mesh_False.usdc")), stage(exported("rt_inst.usdc", as_="instancer"))
    step_mesh = stage(export(run_file, tmp_path / "step.usdc", frames="1:6:2").path)
    step_inst = stage(export(run_file, tmp_path / "step_inst.usdc", as_="instancer", frames="1:6:2").path)
    for frame in (1, 3, 5):
        for full, step, path in ((full_mesh, step_mesh, "/School/mackerel/Fish"),
                                 (full_inst, step_inst, "/School/tuna/Instancer")):
            want = vec(full.GetPrimAtPath(path).GetAttribute("velocities").Get(frame))
            np.testing.assert_array_equal(vec(step.GetPrimAtPath(path).GetAttribute("velocities").Get(frame)), want)
            assert np.abs(want).max() > 0.1


def test_checker_looks_into_the_skeletal_fish(exported, tmp_path):
    """USD validity: the validators used above do inspect the skel data, through the instances: a fish whose
    SkelBindingAPI is removed (its skel:animationSource then stands unbound) fails them."""
    from pxr import Sdf

    bad = tmp_path / "bad_skel.usda"
    layer = Sdf.Layer.FindOrOpen(str(exported("skel.usdc", as_="skel")))
    layer.Export(str(bad))
    layer = Sdf.Layer.FindOrOpen(str(bad))
    fish = next(p for p in layer.GetPrimAtPath("/School/mackerel/Skel").nameChildren if p.name.startswith("fish_"))
    fish.SetInfo("apiSchemas", Sdf.TokenListOp())
    layer.Save()
    problems = usd_problems(bad)
    assert problems and all("SkelBindingAPI" in p for p in problems)
