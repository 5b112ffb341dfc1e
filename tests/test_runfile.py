"""Run files (issue 3 §2, §3, §4, §5): the `school` command, H5MD layout, crash safety, the reader."""

from __future__ import annotations

import shutil
import signal
import time

import h5py
import numpy as np
import pytest

import school
from school.cli import main
from school.errors import NonFiniteStateError, SchoolError
from school.io import open_run
from school.runner import run

from conftest import CONFIGS

ELEMENTS = ("position", "velocity", "heading", "backbone", "mode", "alive")


def _text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v.decode() if hasattr(v, "decode") else v)


def check_h5md(path) -> None:
    """The H5MD 1.1 checker: required groups and attributes, plus the issue's layout and storage rules."""
    with open(path, "rb") as fh:
        head = fh.read(9)
    assert head[:8] == b"\x89HDF\r\n\x1a\n"
    assert head[8] <= 3, "superblock newer than v110: HDF5 1.14 readers cannot open it"
    with h5py.File(path, "r", swmr=True) as f:
        h = f["h5md"]
        assert list(h.attrs["version"]) == [1, 1]
        assert _text(h["author"].attrs["name"])
        assert _text(h["creator"].attrs["name"]) == "school"
        assert _text(h["creator"].attrs["version"]) == school.__version__
        dt = float(f["parameters"].attrs["dt"])
        p = f["parameters"].attrs
        assert "[simulation]" in _text(p["config"]) and int(p["seed"]) >= 0
        assert _text(p["software_version"]) == school.__version__
        assert len(f["particles"]) >= 1
        T = None
        for name, g in f["particles"].items():
            box = g["box"]
            assert int(box.attrs["dimension"]) == 3
            assert [_text(b) for b in box.attrs["boundary"]] == ["none"] * 3
            N = g["length"].shape[0]
            assert g["length"].shape == (N,)
            for el in ELEMENTS:
                e = g[el]
                step, tim, val = e["step"], e["time"], e["value"]
                assert step.dtype.kind == "i" and tim.dtype.kind == "f"
                assert step.ndim == tim.ndim == 1 and step.shape[0] == tim.shape[0] == val.shape[0]
                T = val.shape[0] if T is None else T
                assert val.shape[0] == T
                assert val.shape[1] == N
                # whole frames, or whole parts of them along the fish axis (compressed on every core)
                assert val.chunks[2:] == val.shape[2:] and 1 <= val.chunks[1] <= max(1, val.shape[1])
                assert val.compression is None or (val.compression == "gzip" and val.shuffle)
                s = step[:]
                assert s[0] == 0 and tim[0] == 0.0 and np.all(np.diff(s) > 0)
                np.testing.assert_allclose(tim[:], s * dt, rtol=1e-12)
            for el in ("position", "velocity", "heading"):
                assert g[el]["value"].dtype == np.float32 and g[el]["value"].shape[2:] == (3,)
            bb = g["backbone/value"]
            assert bb.dtype == np.float32 and bb.ndim == 4 and bb.shape[3] == 3
            assert g["mode/value"].dtype == np.int8
            names = [_text(x) for x in g["mode/value"].attrs["names"]]
            assert names[:3] == ["steady", "turn", "rapid_start"]
            assert g["alive/value"].dtype == np.bool_
            if T and N:
                hd = g["heading/value"][-1]
                np.testing.assert_allclose(np.linalg.norm(hd, axis=1), 1.0, atol=1e-5)
                # head first: the first control point lies ahead of the centre of mass
                ahead = np.einsum("ij,ij->i", g["backbone/value"][-1][:, 0] - g["position/value"][-1], hd)
                assert np.all(ahead > 0)
            obs = f["observables"][name]["speed"]
            assert obs["value"].shape[0] == obs["step"].shape[0] == T
        ev = f["events"]
        n = {ev[k].shape[0] for k in ("time", "species", "fish", "kind", "value")}
        assert len(n) == 1
        assert ev["kind"].dtype == np.int8 and len(ev["kind"].attrs["names"]) >= 3


pytestmark = pytest.mark.usefixtures("one_numba_thread")  # small runs: one numba thread


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A complete 2 s run of four fish (one turn, one rapid start), written once for the module."""
    from conftest import small_scenario
    from school.config import parse_config

    out = tmp_path_factory.mktemp("run") / "small.h5"
    cfg = parse_config(small_scenario(), "small")
    summary = run(cfg, out, progress=False)
    return out, cfg, summary


@pytest.mark.parametrize("config", CONFIGS, ids=[c.stem for c in CONFIGS])
def test_h5md_every_config(config, tmp_path, capsys):
    """Acceptance "H5MD structure": the checker passes on a short run of every config in configs/."""
    out = tmp_path / f"{config.stem}.h5"
    code = main(["run", str(config), "-o", str(out), "--set", "simulation.duration=0.1", "--no-progress"])
    assert code == 0, capsys.readouterr().err
    check_h5md(out)
    with open_run(out) as r:
        assert r.status["closed_cleanly"] and r.n_frames >= 2


def test_reader_lazy(small_run):
    """§5: open_run gives species, times, element slices on demand, events and config, with no re-simulation."""
    out, cfg, summary = small_run
    with open_run(out) as r:
        assert r.species == ["mackerel"] and r.seed == 5 and r.config == cfg.resolved()  # every default written out
        assert r.n_frames == summary.frames == 61
        # each frame is the physics step nearest k / frame_rate
        np.testing.assert_allclose(r.times, np.arange(61) / 30.0, atol=0.5 * cfg.simulation.dt + 1e-12)
        sp = r["mackerel"]
        assert sp.count == 4 and sp.length.shape == (4,)
        part = sp.position[10:13]
        assert part.shape == (3, 4, 3) and part.dtype == np.float32
        assert sp.backbone[5, 2].shape == (21, 3)
        assert sp.mode.names[:3] == ("steady", "turn", "rapid_start")
        ev = r.events
        kinds = [ev["kind_names"][k] for k in ev["kind"]]
        assert kinds.count("turn_start") == 1 and kinds.count("rapid_start") == 1
        assert {int(ev["fish"][kinds.index("turn_start")]), int(ev["fish"][kinds.index("rapid_start")])} == {0, 3}
        assert abs(ev["time"][kinds.index("turn_start")] - 0.8) < 0.01
        assert np.isfinite(r.observables["mackerel"]["speed"]).all()
        with pytest.raises(SchoolError, match="no species"):
            r["tuna"]


def test_single_fish_script(tmp_path, capsys):
    """Acceptance "Configs": single_fish.toml swims steadily, then turns, then makes a rapid start."""
    out = tmp_path / "single.h5"
    assert main(["run", "configs/single_fish.toml", "-o", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    with open_run(out) as r:
        mode = r["mackerel"].mode[:, 0]
        t = r.times
        names = r["mackerel"].mode.names
        first = {names[m]: t[np.argmax(mode == m)] for m in np.unique(mode)}
        assert first["steady"] == 0.0 and 3.0 <= first["turn"] < 3.1 and 5.5 <= first["rapid_start"] < 5.6
        assert r.event_counts()["turn_start"] == 1 and r.event_counts()["rapid_start"] == 1
        yaw = np.degrees(np.unwrap(np.arctan2(r["mackerel"].heading[:, 0, 1], r["mackerel"].heading[:, 0, 0])))
        assert yaw[np.searchsorted(t, 5.4)] - yaw[np.searchsorted(t, 2.9)] > 45.0  # it turned left


def test_info_and_summary(small_run, capsys):
    """§2: `school info` shows species, counts, frames, duration, seed, event counts and clean closing."""
    out, _, summary = small_run
    assert "61 frames" in summary.text() and "turn_start 1" in summary.text()
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    for word in ("mackerel: 4", "frames 61", "duration 2 s", "seed 5", "turn_start 1", "rapid_start 1",
                 "closed cleanly: yes"):
        assert word in text, text


def test_default_output_and_progress(tmp_path, monkeypatch, write_toml, small_config, capsys):
    """§2: default output runs/<config name>.h5; the progress bar shows simulated time and fish·steps/s."""
    path = write_toml(small_config(duration=0.3, count=2), "tiny_scene.toml")
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(path), "--set", "simulation.seed=9"]) == 0
    cap = capsys.readouterr()
    assert (tmp_path / "runs" / "tiny_scene.h5").exists()
    assert "fish·steps/s" in cap.err and "/0.300 s" in cap.err
    assert "completed" in cap.out
    with open_run(tmp_path / "runs" / "tiny_scene.h5") as r:
        assert r.seed == 9


def _wait_frames(path, n, proc, timeout=120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        assert proc.poll() is None, proc.communicate()
        if path.exists():
            try:
                with open_run(path) as r:
                    if r.n_frames >= n:
                        return
            except SchoolError:
                pass  # the writer has not switched to SWMR yet
        time.sleep(0.1)
    raise AssertionError("no frames appeared")


def test_sigkill_keeps_flushed_frames(tmp_path, write_toml, small_config, school_cli, capsys):
    """§4 "Nothing lost", Acceptance "Crash safety": SIGKILL part-way leaves a file that `school info` and
    the reader open, with every flushed frame equal to an uninterrupted run's."""
    data = small_config(duration=60.0, count=3)
    path = write_toml(data)
    out = tmp_path / "killed.h5"
    proc = school_cli("run", path, "-o", out, "--no-progress", "--flush", "0.2")
    _wait_frames(out, 40, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert main(["info", str(out)]) == 0
    assert "closed cleanly: no" in capsys.readouterr().out
    with open_run(out) as r:
        n = r.n_frames
        assert n >= 40 and not r.status["closed_cleanly"]
        got = {el: r["mackerel"][el][:] for el in ELEMENTS}
        t_last = r.times[-1]
    ref = tmp_path / "ref.h5"
    run(str(path), ref, progress=False, stop_at=t_last)
    with open_run(ref) as r:
        assert r.n_frames == n
        for el in ELEMENTS:
            np.testing.assert_array_equal(got[el], r["mackerel"][el][:], err_msg=el)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_closes_cleanly(sig, tmp_path, write_toml, small_config, school_cli):
    """§4, Acceptance "Crash safety": SIGINT/SIGTERM stop cleanly; the file is closed and complete to its last frame."""
    path = write_toml(small_config(duration=60.0, count=3))
    out = tmp_path / "stopped.h5"
    proc = school_cli("run", path, "-o", out, "--no-progress")
    _wait_frames(out, 10, proc)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert f"interrupted by {sig.name}" in stdout and "Traceback" not in stderr
    with open_run(out) as r:
        assert r.status["closed_cleanly"] and r.status["stop_reason"] == f"interrupted by {sig.name}"
        assert r.status["last_frame"] == r.n_frames - 1
        assert np.isfinite(r["mackerel"].backbone[:]).all()
        n = r.n_frames
    with h5py.File(out, "r") as f:  # every element, clock and observable holds every frame
        lengths = {d.shape[0] for name in ELEMENTS for d in (f[f"particles/mackerel/{name}/value"],
                                                              f[f"particles/mackerel/{name}/step"])}
        lengths.add(f["observables/mackerel/speed/value"].shape[0])
    assert lengths == {n}
    check_h5md(out)


@pytest.mark.parametrize("what", ["position", "backbone"])
def test_non_finite_stops(what, tmp_path, monkeypatch, small_config, write_toml, capsys):
    """§4: a non-finite state stops the run with a message naming species, fish and time; the file keeps
    every frame before that point (CLI: exit 2, one line)."""
    from school import simulation

    orig = simulation.Group.step

    def poisoned(self, dt):
        orig(self, dt)
        if self.sim.step_index >= 250:  # t = 0.5 s after this step
            getattr(self, what)[2, ...] = np.nan

    monkeypatch.setattr(simulation.Group, "step", poisoned)
    path = write_toml(small_config(duration=1.0, count=3))
    out = tmp_path / "nan.h5"
    code = main(["run", str(path), "-o", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "'mackerel'" in err and "fish 2" in err and "t = 0.502 s" in err  # the step after t = 0.5
    with open_run(out) as r:
        assert r.status["closed_cleanly"] and "non-finite" in r.status["stop_reason"]
        assert r.n_frames == 16 and r.times[-1] == 0.5  # frames at 0, 1/30, ..., 15/30 = step 250
        assert np.isfinite(r["mackerel"].backbone[:]).all()
    with pytest.raises(NonFiniteStateError):
        run(str(path), tmp_path / "nan2.h5", progress=False)


def _broken_files(tmp_path, good):
    txt = tmp_path / "notes.h5"
    txt.write_text("not hdf5 at all\n")
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["data"] = np.arange(10)
    other = tmp_path / "other_h5md.h5"
    with h5py.File(other, "w") as f:
        f.create_group("h5md/creator").attrs["name"] = "lammps"
        f.create_group("particles/all")
    trunc = tmp_path / "truncated.h5"
    raw = good.read_bytes()
    trunc.write_bytes(raw[: len(raw) // 2])
    corrupt = tmp_path / "corrupt.h5"
    rng = np.random.default_rng(0)
    b = bytearray(raw)
    b[2048:] = rng.integers(0, 256, len(b) - 2048, dtype=np.uint8).tobytes()
    corrupt.write_bytes(bytes(b))
    return [txt, empty, foreign, other, trunc, corrupt, tmp_path / "missing.h5"]


def test_broken_files_one_error(small_run, tmp_path, capsys, monkeypatch):
    """§5: a truncated, corrupt or foreign HDF5 file (or none) gets one clear error from the reader and
    `school info` (exit 2, one line, no traceback); corrupt metadata that hangs HDF5 cannot hang us."""
    from school.io import reader

    monkeypatch.setattr(reader, "PROBE_TIMEOUT", 3.0)
    out, _, _ = small_run
    good = tmp_path / "good.h5"
    shutil.copy(out, good)
    for bad in _broken_files(tmp_path, good):
        with pytest.raises(SchoolError, match=str(bad.name)):
            with open_run(bad) as r:  # reading every element counts: the error may come late
                for name in r.species:
                    for el in ELEMENTS:
                        r[name][el][:]
                r.events, r.config
        code = main(["info", str(bad)])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1 and bad.name in err, (bad, err)
        code = main(["run", "--resume", str(bad), "--no-progress"])
        err = capsys.readouterr().err
        assert code == 2 and "Traceback" not in err, (bad, err)
    assert good.read_bytes() == out.read_bytes()  # reading never writes


def test_h5md_live_file_readable(tmp_path, write_toml, small_config, school_cli):
    """§4: while `school run` writes (SWMR), the reader opens the file and sees frames grow."""
    path = write_toml(small_config(duration=60.0, count=2))
    out = tmp_path / "live.h5"
    proc = school_cli("run", path, "-o", out, "--no-progress", "--flush", "0.2")
    try:
        _wait_frames(out, 5, proc)
        with open_run(out) as r:
            n0 = r.n_frames
            time.sleep(1.5)
            r.refresh()
            assert r.n_frames > n0
            assert np.isfinite(r["mackerel"].position[:]).all()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)


def test_probe_with_threads(small_run, tmp_path, monkeypatch):
    """§5: with other threads running (no fork), a sound file opens and a hanging one still gets one error."""
    import threading

    from school.io import reader

    monkeypatch.setattr(reader, "PROBE_TIMEOUT", 3.0)
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)
    t.start()
    try:
        out, _, _ = small_run
        with open_run(out) as r:
            assert r.n_frames == 61
        corrupt = _broken_files(tmp_path, out)[5]
        with pytest.raises(SchoolError, match=corrupt.name):
            with open_run(corrupt) as r:
                for el in ELEMENTS:
                    r["mackerel"][el][:]
    finally:
        stop.set()


def test_uncompressed_frames_hold_the_same_values(tmp_path, small_config, write_toml):
    """simulation.compression = 0 writes frames without filters (faster recording) that read
    back identical to the gzip default."""
    files = {}
    for level in (1, 0):
        cfg = small_config(duration=0.5, count=3)
        cfg["simulation"]["compression"] = level
        files[level] = tmp_path / f"c{level}.h5"
        assert main(["run", str(write_toml(cfg, f"c{level}.toml")), "-o", str(files[level]), "--no-progress"]) == 0
    with open_run(files[1]) as a, open_run(files[0]) as b:
        np.testing.assert_array_equal(a["mackerel"].backbone[:], b["mackerel"].backbone[:])
        np.testing.assert_array_equal(a["mackerel"].position[:], b["mackerel"].position[:])
    import h5py

    with h5py.File(files[0]) as f:
        assert f["particles/mackerel/backbone/value"].compression is None


@pytest.mark.parametrize("libver", [("earliest", "v110"), ("v110", "v110")], ids=["superblock-v0", "superblock-v3"])
@pytest.mark.parametrize("userblock", [0, 1024])
def test_superblock_extent(libver, userblock, tmp_path):
    """Issue 13 item 1: the stored end of file is read from superblocks v0 and v3, with or without a user
    block (the stored address counts from the file's start): a whole file is not short, a cut one is."""
    from school.io.integrity import extent

    path = tmp_path / "x.h5"
    with h5py.File(path, "w", libver=libver, userblock_size=userblock) as f:
        f["x"] = np.arange(5000)
    e = extent(path)
    assert e.version == (0 if libver[0] == "earliest" else 3) and e.base == userblock
    assert e.end == e.size == path.stat().st_size and not e.short
    cut = tmp_path / "cut.h5"
    cut.write_bytes(path.read_bytes()[: e.size - 100])
    assert extent(cut).short and extent(cut).end == e.size
    (tmp_path / "text.h5").write_text("not hdf5\n")
    assert extent(tmp_path / "text.h5") is None


def test_one_writer_per_file_in_one_process(tmp_path):
    """Issue 13 item 3: the writer's lock excludes a second writer even inside the same process
    (an open-file-description lock), and is free again once the first closes."""
    from school.io.lock import WriterLock

    path = tmp_path / "w.h5"
    first = WriterLock.create(path, overwrite=False)
    with pytest.raises(SchoolError, match="being written by another process"):
        WriterLock.create(path, overwrite=True)
    with pytest.raises(SchoolError, match="being written by another process"):
        WriterLock.existing(path)
    first.release()
    WriterLock.existing(path).release()
    with pytest.raises(SchoolError, match="exists"):
        WriterLock.create(path, overwrite=False)
