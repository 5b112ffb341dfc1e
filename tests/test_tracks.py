"""Issue 16 §2: tracking files in (idtracker.ai, TRex, and movement's DeepLabCut, SLEAP,
LightningPose, Anipose and NWB loaders), the same observables out; §3: a run out as poses
that movement loads.

Every importer is tested on a file written in that tool's own format from a simulated Couzin run
with gaps cut in: the imported file's recorded observables equal the ones the documented rules
give from the original run, within float32 error."""

from __future__ import annotations

import warnings

import h5py
import numpy as np
import pandas as pd
import pytest
from analysis_helpers import PX, gaps, image_xy, reference_observables, school_command, simulate

from school.errors import SchoolError
from school.io import open_run
from school.tracks import detect, import_tracks
from school.tracks.runfile import is_tracked

FPS = 5.0


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """A 12-agent Couzin run: times (T,), positions (T, N, 3) BL, headings (T, N, 3), backbones (T, N, P, 3)."""
    path = simulate(tmp_path_factory.mktemp("tracks") / "couzin.h5", width=10.0, count=12, duration=8.0)
    with open_run(path) as r:
        sp = r["agents"]
        return {"path": path, "t": np.asarray(r.times, np.float64), "p": sp.position[:].astype(np.float64),
                "h": sp.heading[:].astype(np.float64), "bb": sp.backbone[:].astype(np.float64)}


def _planar(sim, cut):
    """The run as a camera above sees it: z dropped, gaps NaN."""
    p = sim["p"].copy()
    p[..., 2] = 0.0
    p[cut] = np.nan
    return p


def _check(out, ref, n_fish):
    with open_run(out) as r:
        assert is_tracked(r)
        assert r.species == ["fish"] and r["fish"].count == n_fish
        obs = r.observables["fish"]
        for name, want in ref.items():
            got = obs[name].astype(np.float64)
            assert got.shape == want.shape
            np.testing.assert_allclose(got, want, rtol=2e-5, atol=2e-5, equal_nan=True, err_msg=name)


def _movement_dataset(kp, names, fps=FPS):
    """Keypoints (T, N, K, D) → a movement poses dataset (names sort head first: some formats,
    NWB among them, list keypoints in name order)."""
    from movement.io import load_poses

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_poses.from_numpy(position_array=kp.transpose(0, 3, 2, 1),
                                     confidence_array=np.where(np.isfinite(kp).all(axis=3), 0.9, np.nan).transpose(0, 2, 1),
                                     individual_names=[f"fish{i}" for i in range(kp.shape[1])],
                                     keypoint_names=names, fps=fps, source_software="test")


def _keypoints(sim, cut, nodes=(0, 10, 20)):
    """Head, middle and tail of each backbone in image pixels (T, N, 3, 2), gaps NaN, and the
    reference: positions (T, N, 3) BL and headings (T, N, 3) in the image plane."""
    kp = image_xy(sim["bb"][:, :, list(nodes)])
    kp[cut] = np.nan
    p = _planar(sim, cut)
    axis = sim["bb"][:, :, nodes[0]] - sim["bb"][:, :, nodes[-1]]
    axis[..., 2] = 0.0
    h = axis / np.linalg.norm(axis, axis=2, keepdims=True)
    return kp, p, h


def test_idtracker_trajectories_with_gaps_import_to_the_same_observables(sim, tmp_path):
    """Requirement: idtracker.ai's pickled trajectories.npy (frames, N, 2) px with NaN gaps,
    frames_per_second and body_length import to a run file marked as tracked data whose
    observables equal those of the original run, gaps skipped per frame and counted in alive."""
    cut = gaps(sim["p"].shape[:2])
    f = tmp_path / "trajectories.npy"
    xy = image_xy(_planar(sim, cut))
    np.save(f, {"trajectories": xy, "frames_per_second": FPS, "body_length": PX, "id_probabilities": None},
            allow_pickle=True)
    res = import_tracks(f, tmp_path / "tracks.h5")
    assert res.format == "idtracker" and res.body_length == PX and res.fps == FPS and res.dims == 2
    _check(res.path, reference_observables(sim["t"], _planar(sim, cut)), 12)
    with open_run(res.path) as r:
        alive = r["fish"].alive[:]
        assert not alive[cut].any()                                   # a gap is not alive
        assert r.f["parameters"].attrs["tracks_format"] == "idtracker"
        assert r.f["parameters"].attrs["space_dimensions"] == 2
        # image pixels → BL, y flipped up
        np.testing.assert_allclose(r["fish"].position[:][~cut][:, :2] * PX, xy[~cut] * [1, -1], atol=1e-3)


def test_trex_npz_per_fish_aligned_on_frame_with_late_starts_and_inf_gaps(sim, tmp_path):
    """Requirement: TRex's per-animal .npz (X#wcentroid/Y#wcentroid in cm, frame, time, missing;
    infinite values where not tracked; an animal first seen late holds only its own frames) import
    aligned on frame, with --body-length in cm."""
    cut = gaps(sim["p"].shape[:2], seed=2)
    cut[:7, 3] = True                      # fish 3 is first detected at frame 7
    cm = 2.5                               # cm per body length
    p = _planar(sim, cut)
    T = p.shape[0]
    for i in range(p.shape[1]):
        first = 7 if i == 3 else 0
        x, y = p[first:, i, 0] * cm + 40.0, -p[first:, i, 1] * cm + 30.0
        miss = ~np.isfinite(x)
        x[miss], y[miss] = np.inf, np.inf
        np.savez(tmp_path / f"video_id{i}.npz", **{"X#wcentroid": x, "Y#wcentroid": y, "X": x, "Y": y,
                                                    "missing": miss.astype(np.float32),
                                                    "frame": np.arange(first, T), "time": np.arange(first, T) / FPS,
                                                    "SPEED": np.zeros(T - first)})
    assert detect(tmp_path / "video_id0.npz") == "trex"
    with pytest.raises(SchoolError, match="--body-length"):
        import_tracks(tmp_path / "video_id0.npz", tmp_path / "no.h5")
    res = import_tracks(tmp_path / "video_id5.npz", tmp_path / "tracks.h5", body_length=cm)
    assert res.fps == pytest.approx(FPS) and res.animals == 12 and res.frames == T
    _check(res.path, reference_observables(sim["t"], p), 12)


@pytest.mark.parametrize("fmt", ["deeplabcut", "sleap"])
def test_multi_animal_pose_files_through_movement(sim, tmp_path, fmt):
    """Requirement: multi-animal DeepLabCut and SLEAP files (written by movement's savers, the
    tools' own layouts) import through movement's loaders: centres from the keypoints, headings
    from tail to head, observables equal to the original run's."""
    from movement.io import save_poses

    cut = gaps(sim["p"].shape[:2], seed=3)
    kp, p, h = _keypoints(sim, cut)
    ds = _movement_dataset(kp, ["a_snout", "b_mid", "c_tail"])
    f = tmp_path / ("fish.analysis.h5" if fmt == "sleap" else "fish_dlc.h5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (save_poses.to_sleap_analysis_file if fmt == "sleap" else save_poses.to_dlc_file)(ds, f)
    assert detect(f) == fmt
    res = import_tracks(f, tmp_path / "tracks.h5", body_length=PX, fps=FPS)
    assert res.format == fmt
    _check(res.path, reference_observables(sim["t"], p, h), 12)
    with open_run(res.path) as r:
        assert r["fish"].backbone.shape[2] == 3                       # the keypoints are the backbone


@pytest.mark.parametrize("fmt", ["lightningpose", "nwb"])
def test_single_animal_pose_files_through_movement(sim, tmp_path, fmt):
    """Requirement: LightningPose and NWB (ndx-pose) files, one animal each as the formats hold,
    import through movement; a lone fish has no neighbour (nnd NaN) and its body length is
    estimated from the keypoints when none is given."""
    from movement.io import save_poses

    cut = gaps(sim["p"].shape[:2], seed=4)
    kp, p, h = _keypoints(sim, cut)
    ds = _movement_dataset(kp[:, :1], ["a_snout", "b_mid", "c_tail"])
    if fmt == "lightningpose":
        save_poses.to_lp_file(ds, tmp_path / "fish_lp.csv")
        f = tmp_path / "fish_lp_fish0.csv"          # LightningPose names its file per animal
    else:
        from pynwb import NWBHDF5IO

        f = tmp_path / "fish.nwb"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            nwb = save_poses.to_nwb_file(ds)
            with NWBHDF5IO(str(f), "w") as io:
                io.write(nwb)
    res = import_tracks(f, tmp_path / "tracks.h5", fmt=fmt, fps=FPS, body_length=PX)
    _check(res.path, reference_observables(sim["t"], p[:, :1], h[:, :1]), 1)
    est = import_tracks(f, tmp_path / "est.h5", fmt=fmt, fps=FPS)      # body length from the keypoints
    assert 0.3 * PX < est.body_length <= PX * (1 + 1e-4)             # the image shortens a climbing body


def test_anipose_3d_csv_through_movement(sim, tmp_path):
    """Requirement: an Anipose triangulation CSV (3D, one animal) imports in 3D, its observables
    equal to the original fish's (speed from its 3D positions)."""
    cut = gaps(sim["p"].shape[:2], seed=5)[:, :1]
    nodes = {"a_head": 0, "b_mid": 10, "c_tail": 20}
    mm = 50.0                                                           # mm per body length
    cols = {}
    for name, j in nodes.items():
        xyz = sim["bb"][:, 0, j] * mm
        xyz[cut[:, 0]] = np.nan
        for a, c in enumerate("xyz"):
            cols[f"{name}_{c}"] = xyz[:, a]
        cols[f"{name}_error"] = np.zeros(len(xyz))
        cols[f"{name}_ncams"] = np.full(len(xyz), 2)
        cols[f"{name}_score"] = np.ones(len(xyz))
    extra = {"fnum": np.arange(len(xyz)), **{f"center_{i}": np.zeros(len(xyz)) for i in range(3)},
             **{f"M_{i}{j}": np.full(len(xyz), float(i == j)) for i in range(3) for j in range(3)}}
    f = tmp_path / "pose-3d.csv"
    pd.DataFrame({**cols, **extra}).to_csv(f, index=False)
    assert detect(f) == "anipose"
    res = import_tracks(f, tmp_path / "tracks.h5", fps=FPS, body_length=mm)
    assert res.dims == 3
    p = sim["p"][:, :1].copy()
    p[cut] = np.nan
    axis = sim["bb"][:, :1, 0] - sim["bb"][:, :1, 20]
    _check(res.path, reference_observables(sim["t"], p, axis / np.linalg.norm(axis, axis=2, keepdims=True)), 1)


def test_tracks_import_command_and_the_other_commands_on_its_file(sim, tmp_path):
    """Requirement: `school tracks import FILE -o TRACKS.h5` (the installed command) writes the
    tracks file; `school info` and `school export` read it like a run."""
    cut = gaps(sim["p"].shape[:2])
    np.save(tmp_path / "without_gaps.npy", {"trajectories": image_xy(_planar(sim, cut)), "frames_per_second": FPS,
                                            "body_length": PX}, allow_pickle=True)
    r = school_command("tracks", "import", tmp_path / "without_gaps.npy", "-o", tmp_path / "t.h5")
    assert r.returncode == 0, r.stderr
    assert "12 animals (idtracker, 2D)" in r.stdout
    r = school_command("info", tmp_path / "t.h5")
    assert r.returncode == 0 and "stop reason: imported" in r.stdout and "polarization" in r.stdout
    r = school_command("export", tmp_path / "t.h5", "-o", tmp_path / "t.csv")
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(tmp_path / "t.csv")
    assert (table["alive"].to_numpy().reshape(-1, 12) == ~cut).all()
    bad = school_command("tracks", "import", tmp_path / "nothing.npy", "-o", tmp_path / "x.h5")
    assert bad.returncode == 2 and "no such file" in bad.stderr and "Traceback" not in bad.stderr


def test_foreign_files_are_one_line_errors(tmp_path):
    """Requirement: a file that is not the format it claims is one SchoolError line."""
    np.save(tmp_path / "a.npy", np.zeros((3, 2)))
    with pytest.raises(SchoolError, match="not an idtracker.ai trajectories file"):
        import_tracks(tmp_path / "a.npy", tmp_path / "o.h5")
    np.savez(tmp_path / "b_id0.npz", other=np.zeros(3))
    with pytest.raises(SchoolError, match="not a TRex export"):
        import_tracks(tmp_path / "b_id0.npz", tmp_path / "o.h5", body_length=1.0)
    (tmp_path / "c.txt").write_text("x")
    with pytest.raises(SchoolError, match="unknown tracking file type"):
        import_tracks(tmp_path / "c.txt", tmp_path / "o.h5")


@pytest.mark.parametrize("ext, dims", [(".dlc.h5", 3), (".dlc.csv", 3), (".analysis.h5", 2)])
def test_export_poses_loads_in_movement_with_equal_positions(sim, tmp_path, ext, dims):
    """Requirement §3: `school export RUN.h5 -o POSES.<ext>` writes a file movement.io.load_dataset
    loads: individuals = fish, keypoints = backbone nodes, 3D in DeepLabCut, positions equal."""
    from movement.io import load_dataset

    out = tmp_path / f"poses{ext}"
    from school.export import export

    res = export(sim["path"], out)
    assert res.kind == "poses" and res.rows == 12
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = load_dataset(out, "SLEAP" if ext == ".analysis.h5" else "DeepLabCut", fps=res.fps)
    assert ds.sizes["individuals"] == 12 and ds.sizes["keypoints"] == sim["bb"].shape[2]
    assert ds.sizes["space"] == dims
    got = ds.position.transpose("time", "individuals", "keypoints", "space").values
    np.testing.assert_allclose(got, sim["bb"][..., :dims], rtol=0, atol=1e-6)
    with h5py.File(sim["path"]) as f:
        assert "tracked" not in f["parameters"].attrs
