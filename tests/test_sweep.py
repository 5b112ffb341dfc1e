"""Issue 9: many shots and sweeps on Dask — sweep files, a local cluster, a real deployment on
loopback with a killed worker, reruns, and parallel rendering identical to serial rendering."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import tomli_w
from conftest import numba_threads

from school.cli import main
from school.distributed.summary import columns, read_summary, run_stats
from school.distributed.sweep import run_sweep
from school.distributed.sweep_config import load_sweep
from school.errors import SchoolError
from school.io.reader import open_run
from school.runner import run

FREQS = [3.0, 4.0, 5.0]
SEEDS = [1, 2]


def _sweep_file(tmp_path, base: dict, sweep: dict, name="sweep.toml", **top) -> Path:
    (tmp_path / "base.toml").write_text(tomli_w.dumps(base), encoding="utf-8")
    path = tmp_path / name
    path.write_text(tomli_w.dumps({"base": "base.toml", **top, "sweep": sweep}), encoding="utf-8")
    return path


def _check_rows_against_files(rows, sw, keys):
    """Every row of summary.csv is what its run file holds: overrides in /parameters, the swept
    values in the resolved config, frames, time, final and mean observables, captures."""
    assert [r["variant"] for r in rows] == [v.name for v in sw.variants]
    for r, v in zip(rows, sw.variants):
        path = Path(r["file"])
        assert path.name == f"{v.name}.h5"
        with h5py.File(path, "r", locking=False) as f:
            p = f["parameters"].attrs
            assert json.loads(p["sweep_overrides"]) == v.overrides
            assert p["sweep_variant"] == v.name
            assert float(p["sweep_wall_time"]) == float(r["wall_time"])
        with open_run(path) as runf:
            assert runf.status["stop_reason"] == "completed"
            assert runf.seed == v.seed == int(r["seed"])
            cfg = runf.config.model_dump()
            for k in keys:
                node = cfg
                for part in k.split("."):
                    node = node[int(part)] if isinstance(node, list) else node[part]
                assert node == v.overrides[k] and float(r[k]) == v.overrides[k]
            obs = runf.observables[sw.species]
            assert int(r["frames"]) == runf.n_frames == obs["polarization"].shape[0]
            assert float(r["sim_time"]) == runf.duration
            assert int(r["captures"]) == runf.event_counts()["capture"]
            for name in ("polarization", "rotation", "nnd", "alive"):
                a = obs[name].astype(np.float64)
                assert float(r[f"{name}_final"]) == float(a[-1])
                assert math.isclose(float(r[f"{name}_mean"]), float(np.nanmean(a)), rel_tol=1e-12)


def _positions(path):
    with open_run(path) as r:
        return {sp: r[sp].position[:] for sp in r.species}, r.events


def test_sweep_on_local_cluster_of_two_workers(tmp_path, small_config):
    """Requirements: a 6-variant sweep (grid × seeds) on a local cluster of 2 worker processes
    writes OUT_DIR/<variant>.h5 with its overrides in /parameters and a summary.csv row per variant
    that matches each run file; a partial run file is resumed to the same run as an uninterrupted
    one; a failing variant is recorded with its message while the others complete; a rerun skips
    the complete variants (files untouched) and runs the one that failed."""
    base = small_config(duration=1.0, count=3)
    path = _sweep_file(tmp_path, base, {"seeds": SEEDS, "grid": {"script": {"0": {"frequency": FREQS}}}})
    sw = load_sweep(path)
    assert len(sw.variants) == 6 and sw.keys == ("script.0.frequency",)
    out = tmp_path / "out"
    out.mkdir()
    partial, clash = sw.variants[1], sw.variants[4]
    with numba_threads(1):
        run(partial.config, out / f"{partial.name}.h5", progress=False, stop_at=0.5)  # a killed sweep's leftover
        run(partial.config, tmp_path / "reference.h5", progress=False)
        run(partial.config, out / f"{clash.name}.h5", progress=False, stop_at=0.1)    # another variant's config

    res = run_sweep(path, out, workers=2, progress=False)
    rows = read_summary(out / "summary.csv")
    assert list(rows[0]) == columns(sw.keys)
    by = {r["variant"]: r for r in rows}
    assert by[clash.name]["status"] == "failed" and "another config" in by[clash.name]["message"]
    assert "script.0.frequency" in by[clash.name]["message"]
    assert by[partial.name]["action"] == "resumed"
    assert res.failed == 1 and sum(r["status"] == "complete" for r in rows) == 5
    (ref_pos, ref_ev), (pos, ev) = _positions(tmp_path / "reference.h5"), _positions(out / f"{partial.name}.h5")
    for sp in ref_pos:
        np.testing.assert_array_equal(pos[sp], ref_pos[sp])
    np.testing.assert_array_equal(ev["time"], ref_ev["time"])

    (out / f"{clash.name}.h5").unlink()
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")}
    run_sweep(path, out, workers=2, progress=False)
    rows2 = read_summary(out / "summary.csv")
    assert [r["action"] for r in rows2] == ["ran" if r["variant"] == clash.name else "skipped" for r in rows2]
    assert all(r["status"] == "complete" for r in rows2)
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5") if p.name in before} == before
    for r1, r2 in zip(rows, rows2):
        if r1["variant"] != clash.name:  # a skipped variant reports the run that completed it
            assert r2["action"] == "skipped" and {**r1, "action": "skipped"} == r2
    _check_rows_against_files(rows2, sw, sw.keys)


# ----------------------------------------------------------------- numba threads in the workers (issue 13 item 5)


SCHOOL = Path(sys.executable).with_name("school")  # the installed console script

# Run as a script, so that every spawned worker re-imports it as its main module (as it does the
# `school` console script) and starts numba before Dask's nanny has set the worker's environment.
WORKER_PROBE = """
import json, os, sys

import numba

import school  # noqa: F401

POOL_AT_IMPORT = numba.config.NUMBA_NUM_THREADS


def task(hosts):
    from school.distributed.workers import set_numba_threads

    n = set_numba_threads(hosts)
    numba.njit(lambda x: x + 1)(1)  # a compilation: numba re-reads its configuration first
    return {"threads": n, "pool": numba.config.NUMBA_NUM_THREADS, "env": os.environ.get("NUMBA_NUM_THREADS"),
            "pool_at_import": sys.modules["__mp_main__"].POOL_AT_IMPORT}


if __name__ == "__main__":
    from school.distributed.cluster import connect, host_procs

    with connect(None, 2) as client:
        hosts = host_procs(client)
        print(json.dumps([client.submit(task, hosts, pure=False).result() for _ in range(2)]))
"""


def _user_env(**extra) -> dict:
    """The environment of a user's shell: no NUMBA_NUM_THREADS unless given."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    return {**env, **extra}


def _console_sweep(tmp_path, small_config, out: str, env: dict) -> subprocess.Popen:
    """`school sweep SWEEP -o OUT --workers 2` as a user types it, from tmp_path."""
    path = tmp_path / "sweep.toml"
    if not path.exists():
        _sweep_file(tmp_path, small_config(duration=0.5, count=3), {"seeds": [1, 2]})
    assert SCHOOL.is_file(), f"no console script {SCHOOL}"
    return subprocess.Popen([str(SCHOOL), "sweep", str(path), "-o", out, "--workers", "2", "--no-progress"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _sweep_succeeded(proc: subprocess.Popen, out: Path) -> None:
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout + stderr
    assert stdout.startswith("2/2 variants complete (2 ran)"), stdout
    rows = read_summary(out / "summary.csv")
    assert [r["status"] for r in rows] == ["complete", "complete"] and all(not r["message"] for r in rows)


def test_school_sweep_console_script_with_a_numba_config_in_the_cwd(tmp_path, small_config):
    """Requirement (issue 13 item 5): `school sweep SWEEP --workers 2`, the installed console script
    run from a directory whose .numba_config.yaml asks numba for another thread count than the
    workers' share of the cores, completes every variant."""
    (tmp_path / ".numba_config.yaml").write_text("num_threads: 3\n")
    _sweep_succeeded(_console_sweep(tmp_path, small_config, "out", _user_env()), tmp_path / "out")


def test_two_console_sweeps_side_by_side(tmp_path, small_config):
    """Requirement (issue 13 item 5): two `school sweep --workers 2` started at once into two
    OUT_DIRs both complete every variant (own clusters, ports, run files)."""
    procs = [_console_sweep(tmp_path, small_config, out, _user_env()) for out in ("a", "b")]
    for proc, out in zip(procs, ("a", "b")):
        _sweep_succeeded(proc, tmp_path / out)


@pytest.mark.parametrize("how", ["numba_config_yaml", "user_env", "nanny_environ"])
def test_worker_threads_survive_a_numba_config_reread(tmp_path, how):
    """Regression (issue 13 item 5): a worker process imports numba (its pool size fixed) before
    Dask's nanny sets its environment; numba re-reads NUMBA_NUM_THREADS, from the environment or a
    .numba_config.yaml in the working directory, at every compilation, and raised RuntimeError
    "Cannot set NUMBA_NUM_THREADS ... once the threads have been launched" when the worker's thread
    count had been passed through that environment. Now a compilation after the task's threads are
    set finds the pool size numba started with, and the task runs on the local share of the cores."""
    import numba

    from school.threads import share

    pool = 2 * share(1) + 1  # never a worker's share of the cores: the old code always disagreed with it
    extra = {}
    if how == "numba_config_yaml":
        (tmp_path / ".numba_config.yaml").write_text(f"num_threads: {pool}\n")
    elif how == "user_env":
        extra["NUMBA_NUM_THREADS"] = str(pool)
    else:  # a Dask config that gives the workers their own NUMBA_NUM_THREADS
        extra["DASK_DISTRIBUTED__NANNY__ENVIRON"] = json.dumps({"NUMBA_NUM_THREADS": str(pool)})
        pool = numba.config.NUMBA_DEFAULT_NUM_THREADS  # the workers inherit the client's pool: numba's default
    (tmp_path / "probe.py").write_text(WORKER_PROBE)
    out = subprocess.run([sys.executable, "probe.py"], cwd=tmp_path, env=_user_env(**extra), capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    for r in json.loads(out.stdout.strip().splitlines()[-1]):
        assert r == {"threads": share(2), "pool": pool, "env": str(pool), "pool_at_import": pool}


# ----------------------------------------------------------------- bad input


BAD = [
    ({"grid": {"behaviour": {"couzin": {"orientaton_width": [0, 2]}}}},
     r"sweep\.toml: sweep\.grid\.behaviour\.couzin\.orientaton_width: unknown key, did you mean "
     r"'orientation_width'\? \(allowed: repulsion, orientation_width"),
    ({"grid": {"simulation.duraton": [1.0]}},
     r"sweep\.toml: sweep\.grid\.simulation\.duraton: unknown key, did you mean 'duration'\? \(allowed: "),
    ({"grid": {"species.3.count": [1]}}, r"sweep\.toml: sweep\.grid\.species\.3: no item 3 \(allowed: 0\.\.0\)"),
    ({"grid": {"simulation.dt": [0.002, -1.0]}}, r"sweep\.toml: sweep\.grid\.simulation\.dt: -1\.0 is out of range"),
    ({"grid": {"simulation.dt": []}}, r"sweep\.grid\.simulation\.dt: expected a non-empty array .*\(allowed: "),
    ({"grid": {"simulation.dt": [0.001, 0.001]}}, r"sweep\.grid\.simulation\.dt: 0\.001 is listed twice"),
    ({"samples": 4}, r"sweep\.toml: sweep\.ranges: missing required table \(allowed: "),
    ({"samples": 0, "ranges": {"simulation.dt": [0.001, 0.002]}}, r"sweep\.samples: 0 \(allowed: an integer 1\.\."),
    ({"samples": 2, "ranges": {"simulation.dt": [0.003, 0.001]}}, r"sweep\.ranges\.simulation\.dt: 0\.003 is above"),
    ({"samples": 2, "grid": {"simulation.dt": [0.001]}}, r"sweep: grid and samples/ranges exclude each other"),
    ({"seeds": [1, 1]}, r"sweep\.seeds: 1 is listed twice \(allowed: distinct seeds\)"),
    ({"seeds": "many"}, r"sweep\.seeds: 'many' is not a list of seeds \(allowed: "),
    ({"seeds": [1], "grid": {"simulation.seed": [3]}}, r"sweep\.grid\.simulation\.seed: seeds come from sweep\.seeds"),
    ({"grids": {}}, r"sweep\.toml: sweep\.grids: unknown key, did you mean 'grid'\? \(allowed: grid, samples"),
    ({}, r"sweep: nothing to vary \(allowed: "),
]


@pytest.mark.parametrize("sweep, message", BAD, ids=[m[:40] for _, m in BAD])
def test_bad_sweep_is_refused_before_anything_runs(tmp_path, small_config, capsys, sweep, message):
    """Requirement: a sweep key that does not exist in the config schema (and every other malformed
    sweep) is refused before anything runs, with the usual one-line error naming the file, the key
    and the allowed values; exit status 2; no OUT_DIR is created."""
    path = _sweep_file(tmp_path, small_config(duration=1.0, count=3), sweep)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "-o", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("school: ") and "Traceback" not in err
    import re

    assert re.search(message, err), err
    assert not out.exists()


def test_variant_problems_name_the_variant_and_base_problems_the_base(tmp_path, small_config):
    """Requirement (validation, clear errors): a value valid alone but not in its variant names the
    variant; [set] and summary keys are checked too; a missing base file names the base key."""
    path = _sweep_file(tmp_path, small_config(duration=1.0, count=3), {"grid": {"species.0.count": [3, 2]}})
    with pytest.raises(SchoolError, match=r"sweep\.toml: variant count=2: script\.2\.fish: species 'mackerel' "
                                          r"has no fish 2 \(allowed: 0\.\.1\)"):
        load_sweep(path)
    path = _sweep_file(tmp_path, small_config(duration=1.0, count=3), {"seeds": [1]},
                       set={"simulation.frame_rat": 10.0}, summary={"mean_from": 5.0, "specie": "x"})
    with pytest.raises(SchoolError) as e:
        load_sweep(path)
    assert "summary.specie: unknown key, did you mean 'species'?" in str(e.value)
    (tmp_path / "s2.toml").write_text('base = "nope.toml"\n[sweep]\nseeds = [1]\n')
    with pytest.raises(SchoolError, match=r"s2\.toml: base: 'nope\.toml': no such file"):
        load_sweep(tmp_path / "s2.toml")
    path = _sweep_file(tmp_path, small_config(duration=1.0, count=3), {"seeds": [1]},
                       set={"simulation.frame_rat": 10.0})
    with pytest.raises(SchoolError, match=r"sweep\.toml: set\.simulation\.frame_rat: unknown key, did you mean "
                                          r"'frame_rate'\?"):
        load_sweep(path)
    path = _sweep_file(tmp_path, small_config(duration=1.0, count=3), {"seeds": [1]}, summary={"mean_from": 5.0})
    with pytest.raises(SchoolError, match=r"variant seed=1: summary\.mean_from: 5 s is not before the end"):
        load_sweep(path)


def test_samples_are_drawn_in_their_ranges_and_reproducibly(tmp_path, small_config):
    """Requirement: ``samples = K`` with ranges samples K variants at random (uniform, log-uniform,
    integers), the same ones on every load (so a rerun finds its files), times the seeds."""
    sweep = {"samples": 5, "sample_seed": 3, "seeds": [7, 8],
             "ranges": {"script.0.frequency": [2.0, 6.0], "species.0.count": [3, 6],
                        "species.0.length_jitter": {"min": 0.001, "max": 0.1, "log": True}}}
    path = _sweep_file(tmp_path, small_config(duration=1.0, count=3), sweep)
    a, b = load_sweep(path), load_sweep(path)
    assert len(a.variants) == 10 and [v.overrides for v in a.variants] == [v.overrides for v in b.variants]
    assert a.variants[0].name == "sample=0_seed=7" and a.variants[1].name == "sample=0_seed=8"
    vals = [v.overrides for v in a.variants]
    assert all(2.0 <= o["script.0.frequency"] <= 6.0 for o in vals)
    assert all(isinstance(o["species.0.count"], int) and 3 <= o["species.0.count"] <= 6 for o in vals)
    assert all(0.001 <= o["species.0.length_jitter"] <= 0.1 for o in vals)
    assert len({o["script.0.frequency"] for o in vals}) == 5 and {o["simulation.seed"] for o in vals} == {7, 8}
    assert a.variants[0].config.species[0].count == vals[0]["species.0.count"]


def test_unreachable_scheduler_is_a_clear_error_and_writes_nothing(tmp_path, small_config, monkeypatch, capsys):
    """Requirement (--scheduler, bad input): a scheduler address nobody answers is one clear error
    (exit 2) and no OUT_DIR is made; --dry-run lists the variants and runs nothing."""
    import school.distributed.cluster as cluster

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1.0)
    path = _sweep_file(tmp_path, small_config(duration=1.0, count=3), {"seeds": [1, 2]})
    addr = f"tcp://127.0.0.1:{_free_port()}"
    assert main(["sweep", str(path), "-o", str(tmp_path / "out"), "--scheduler", addr, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"--scheduler {addr}: cannot connect" in err and "(allowed: the address of a running scheduler" in err
    assert not (tmp_path / "out").exists()
    assert main(["sweep", str(path), "-o", str(tmp_path / "out"), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines[:2]] == ["seed=1", "seed=2"] and "2 variants" in lines[2]
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------- real deployment on loopback


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args, log) -> subprocess.Popen:
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-m", "dask", *args], env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)


def _stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(10)


def test_loopback_deployment_survives_a_killed_worker(tmp_path, school_cli):
    """Requirements (real deployment on loopback): `dask scheduler` and two `dask worker` processes
    on 127.0.0.1 (random free ports); `school sweep --scheduler` runs the sweep on them; one worker
    is killed (SIGKILL) in the middle of a run; every variant still completes, the killed one through
    Dask's rescheduling and the resume of its partial run file (identical to an uninterrupted run),
    and the summary is right against every run file."""
    base = {"simulation": {"duration": 60.0, "dt": 0.1, "frame_rate": 5.0, "seed": 1, "checkpoint_interval": 2.0},
            "species": [{"name": "agents", "body": "point", "count": 80, "length": 1.0, "speed": 3.0,
                         "climb": {"max_pitch": 89.0},
                         "initial": {"layout": "sphere", "radius": 5.0, "heading": "random"}}],
            "behaviour": {"model": "couzin", "rate": 10.0, "arbiter": {"max_climb": 89.0, "speed_jitter": 0.0},
                          "point": {"turn_rate": 720.0}}}
    path = _sweep_file(tmp_path, base, {"seeds": [1, 2], "grid": {"behaviour.couzin.orientation_width": [0, 8]}})
    sw = load_sweep(path)
    out = tmp_path / "out"
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "w")
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard", log=log)]
    sweep = None
    try:
        for name in ("w0", "w1"):
            procs.append(_dask("worker", addr, "--name", name, "--nworkers", "1", "--nthreads", "1", "--host",
                               "127.0.0.1", "--no-dashboard", "--local-directory", str(tmp_path / name), log=log))
        from distributed import Client

        with Client(addr, timeout=60) as client:
            client.wait_for_workers(2, timeout=90)
            names = {a: w["name"] for a, w in client.scheduler_info(n_workers=-1)["workers"].items()}
            sweep = school_cli("sweep", path, "-o", out, "--scheduler", addr, "--workers", "2", "--no-progress")
            killed, t_end = None, time.monotonic() + 90
            while killed is None and time.monotonic() < t_end and sweep.poll() is None:
                for a, keys in client.processing().items():
                    for key in keys:
                        v = next((v for v in sw.variants if f"sweep-{v.name}-" in str(key)), None)
                        f = out / f"{v.name}.h5" if v else None
                        if f is None or not f.exists():
                            continue
                        try:  # h5py, not open_run: polling must be quick
                            with h5py.File(f, "r", swmr=True, locking=False) as h:
                                n = h["particles/agents/position/step"].shape[0]
                        except (OSError, KeyError):
                            continue
                        if 5 * 4.0 < n < 5 * 50.0:  # past the checkpoint at 2 s, well before 60 s: kill its worker
                            _stop(procs[1 + ["w0", "w1"].index(names[a])])
                            killed = v
                            break
                    if killed:
                        break
                time.sleep(0.05)
        assert killed is not None, f"no run was caught in the middle: {sweep.poll()} {sweep.communicate(timeout=120)}"
        stdout, stderr = sweep.communicate(timeout=180)
        assert sweep.returncode == 0, stderr
        assert "4/4 variants complete" in stdout
    finally:
        if sweep is not None and sweep.poll() is None:
            sweep.kill()
        for p in procs[::-1]:
            _stop(p)
        log.close()
    rows = read_summary(out / "summary.csv")
    by = {r["variant"]: r for r in rows}
    assert all(r["status"] == "complete" for r in rows)
    assert by[killed.name]["action"] == "resumed", by[killed.name]
    _check_rows_against_files(rows, sw, sw.keys)
    with numba_threads(1):
        run(killed.config, tmp_path / "reference.h5", progress=False)
    (ref, ref_ev), (got, ev) = _positions(tmp_path / "reference.h5"), _positions(out / f"{killed.name}.h5")
    for sp in ref:
        np.testing.assert_array_equal(got[sp], ref[sp])
    np.testing.assert_array_equal(ev["kind"], ref_ev["kind"])
    for r in rows:
        assert r["state"] == run_stats(r["file"], sw.species)["state"]


# ----------------------------------------------------------------- rendering


def test_parallel_render_is_frame_for_frame_the_serial_render(tmp_path):
    """Requirements: `school render --workers` splits a shot into frame chunks rendered by workers
    with their own off-screen plotters, and the movie (and PNG sequence) is frame-for-frame
    identical to a serial render; `school render A.h5 B.h5 -o DIR/` renders many runs as many
    tasks, each output the same as its serial render."""
    import imageio.v2 as iio

    from school.distributed.cluster import connect
    from school.distributed.render import render_many, render_parallel
    from school.viz.render import render
    from school.viz.synthetic import write_synthetic_run

    runs = [write_synthetic_run(tmp_path / f"{n}.h5", n_fish=6, frames=20, seed=s) for n, s in (("a", 1), ("b", 2))]
    kw = dict(camera="follow", size=(64, 36), progress=False)
    render(runs[0], tmp_path / "serial.mp4", **kw)
    render(runs[0], tmp_path / "serial" / "", camera="fixed", size=(64, 36), frames="2:19:2", progress=False)
    render(runs[1], tmp_path / "serial_b.mp4", **kw)
    with connect(None, 2) as client:
        res = render_parallel(runs[0], tmp_path / "par.mp4", client, chunks=3, **kw)
        render_parallel(runs[0], tmp_path / "par" / "", client, camera="fixed", size=(64, 36), frames="2:19:2",
                        chunks=4, progress=False)
        many = render_many(runs, tmp_path / "shots", client, **kw)
    assert res.frames == list(range(20))

    def frames(p):
        with iio.get_reader(p, format="FFMPEG") as r:
            return [np.asarray(f) for f in r]

    serial, par = frames(tmp_path / "serial.mp4"), frames(tmp_path / "par.mp4")
    assert len(serial) == len(par) == 20
    assert all(np.array_equal(a, b) for a, b in zip(serial, par))
    assert not np.array_equal(serial[0], serial[-1])  # the fish move: an order mix-up would show
    s = sorted((tmp_path / "serial").glob("*.png"))
    p = sorted((tmp_path / "par").glob("*.png"))
    assert [f.name for f in s] == [f.name for f in p] == [f"frame_{i:04d}.png" for i in range(2, 19, 2)]
    assert all(np.array_equal(iio.imread(a), iio.imread(b)) for a, b in zip(s, p))
    assert [m.get("error") for m in many] == [None, None]
    assert [Path(m["path"]).name for m in many] == ["a.mp4", "b.mp4"]
    assert all(np.array_equal(a, b) for a, b in zip(frames(tmp_path / "shots" / "a.mp4"), serial))
    assert all(np.array_equal(a, b) for a, b in
               zip(frames(tmp_path / "shots" / "b.mp4"), frames(tmp_path / "serial_b.mp4")))


def test_render_cli_many_runs_needs_a_directory(tmp_path, capsys):
    """Requirement (bad input): several runs with a single-file -o are refused with a clear error
    before any cluster starts; the Dask options appear in `school render`."""
    from school.viz.synthetic import write_synthetic_run

    a = write_synthetic_run(tmp_path / "a.h5", n_fish=2, frames=3)
    b = write_synthetic_run(tmp_path / "b.h5", n_fish=2, frames=3)
    assert main(["render", str(a), str(b), "-o", str(tmp_path / "x.mp4"), "--no-progress"]) == 2
    assert "-o " in capsys.readouterr().err
    (tmp_path / "c").mkdir()
    c = write_synthetic_run(tmp_path / "c" / "a.h5", n_fish=2, frames=3)
    assert main(["render", str(a), str(c), "-o", str(tmp_path / "shots") + "/", "--no-progress"]) == 2
    assert "two runs of this name" in capsys.readouterr().err
    assert main(["render", str(a), "-o", str(tmp_path / "y.mp4"), "--workers", "0"]) == 2
    assert "--workers 0" in capsys.readouterr().err
