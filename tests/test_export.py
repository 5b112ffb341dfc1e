"""`school export` (issue 8): USD stages for animation pipelines, tidy CSV/Parquet tables.

The run file is synthetic (school.viz.synthetic: the real recorder, a prescribed swimming wave)
with 6 mackerel, one tuna predator, one obstacle and a fish that dies at frame 1; swim modes
and two events are then written into it (the run-file contract of docs/run-file.md), so that
mode changes and events have something to round-trip.
"""

from __future__ import annotations

import csv
import sys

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
    ("curves_pf.usdc", {"as_": "curves", "per_fish": True}), ("inst.usd", {"as_": "instancer"})])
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
def expected_surface(run, sp, frame):
    """The renderer's surface of one species at one frame (same template, same kernel)."""
    from school.export.usd import surface_detail

    tpl = template_for_species(sp, *surface_detail(sum(s.count for s in (run[n] for n in run.species))))
    pts = np.zeros((sp.count * tpl.n_vertices, 3), np.float32)
    nrm = np.zeros_like(pts)
    fill_surface(tpl, sp.backbone[frame], sp.length, np.asarray(sp.alive[frame], bool), pts, nrm)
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
    monkeypatch.setattr("school.io.reader.PROBE_TIMEOUT", 1.0)    # a truncated file hangs HDF5 until the probe ends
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
