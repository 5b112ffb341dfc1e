"""Run files under faults (issue 13, items 1, 2, 3, 8, 10), injected through the installed `school`
command in a subprocess: truncated copies, flipped checkpoint bytes, two writers, an output equal to
the config, a full disk, a file-size limit, a read-only folder, a resume with another config.

Every refusal is exit status 2, one line on stderr naming the file, no traceback, and no process alive
after 30 s; where frames were flushed they read back bit for bit. See docs/reliability.md.
"""

from __future__ import annotations

import hashlib
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
import tomllib
import uuid
from pathlib import Path

import h5py
import numpy as np
import pytest
import tomli_w

from school.io import checkpoint as ckpt
from school.io import open_run
from school.runner import run

from conftest import small_scenario

ELEMENTS = ("position", "velocity", "heading", "backbone", "mode", "alive")
TIMEOUT = 30  # s: no command may still be running after this


def _school_command() -> list[str]:
    exe = Path(sys.executable).with_name("school")
    found = str(exe) if exe.exists() else shutil.which("school")
    if found is None:
        pytest.skip("the `school` console script is not installed (pip install -e .)")
    return [found]


def _env() -> dict:
    return {**os.environ, "NUMBA_NUM_THREADS": "1", "PYVISTA_OFF_SCREEN": "true", "DISPLAY": ""}


def school(*args, preexec_fn=None, cwd=None) -> subprocess.CompletedProcess:
    """The installed `school` command; killed (and the test failed) if still running after 30 s."""
    return subprocess.run(_school_command() + [str(a) for a in args], capture_output=True, text=True,
                          timeout=TIMEOUT, env=_env(), preexec_fn=preexec_fn, cwd=cwd)


def school_many(*commands) -> list[subprocess.CompletedProcess]:
    """Several `school` commands at once (they spend most of their time starting up)."""
    procs = [subprocess.Popen(_school_command() + [str(a) for a in args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=_env()) for args in commands]
    out = []
    t0 = time.monotonic()
    for args, p in zip(commands, procs):
        try:
            so, se = p.communicate(timeout=max(1.0, TIMEOUT - (time.monotonic() - t0)))
        except subprocess.TimeoutExpired:
            for q in procs:
                q.kill()
            raise AssertionError(f"school {' '.join(map(str, args))} still running after {TIMEOUT} s")
        out.append(subprocess.CompletedProcess(p.args, p.returncode, so, se))
    return out


def refused(r: subprocess.CompletedProcess, path, *words) -> str:
    """Exit 2, one line naming ``path`` (and ``words``), no traceback; returns the line."""
    err = r.stderr.strip()
    assert r.returncode == 2, (r.args, r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and len(err.splitlines()) == 1, r.stderr
    assert str(path) in err, err
    for w in words:
        assert w in err, err
    return err


def digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def frames(path, n=None) -> dict:
    """Every element, the clock and the events of a run file (the first ``n`` frames)."""
    with open_run(path) as r:
        n = r.n_frames if n is None else n
        out = {f"{s}/{el}": r[s][el][:n] for s in r.species for el in ELEMENTS}
        out["times"] = r.times[:n]
        return out


def same_frames(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def scenario(duration=4.0, count=4, **sim) -> dict:
    """A small scenario (see conftest.small_scenario) with ``simulation`` keys replaced."""
    d = small_scenario(duration=duration, count=count)
    d["simulation"].update(sim)
    return d


def write_cfg(folder: Path, data: dict, name="cfg.toml") -> Path:
    p = folder / name
    p.write_text(tomli_w.dumps(data), encoding="utf-8")
    return p


pytestmark = pytest.mark.usefixtures("one_numba_thread")  # small runs: one numba thread


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """A run stopped at t = 1.3 s (checkpoints every 0.25 s), its config, and the uninterrupted run."""
    d = tmp_path_factory.mktemp("stopped")
    data = scenario(duration=2.0)
    cfg = write_cfg(d, data)
    ref = d / "ref.h5"
    run(str(cfg), ref, progress=False)
    part = d / "part.h5"
    run(str(cfg), part, progress=False, stop_at=1.3)
    return cfg, part, ref


def copy_of(src: Path, folder: Path, name: str) -> Path:
    dst = folder / name
    shutil.copyfile(src, dst)
    return dst


# -- item 1: truncated copies ------------------------------------------------------------------

@pytest.fixture(scope="module")
def complete(tmp_path_factory):
    """A complete 20 s run (601 frames, raw chunks) with checkpoints every 5 s, and its config."""
    d = tmp_path_factory.mktemp("complete")
    cfg = write_cfg(d, scenario(duration=20.0, checkpoint_interval=5.0, compression=0))
    path = d / "whole.h5"
    run(str(cfg), path, progress=False)
    return cfg, path


def _end_of(path: Path, slot_index: int) -> int:
    """The first byte past every chunk a resume from the ``slot_index``-newest checkpoint reads."""
    end = 0
    with h5py.File(path, "r") as f:
        g, meta = ckpt.valid_slots(f)[slot_index]
        for name, rows in ckpt.needs(f, g, meta).items():
            ds = f[name]
            if ds.chunks is None:
                off = ds.id.get_offset()
                end = max(end, (off or 0) + ds.id.get_storage_size())
                continue
            for i in range(ds.id.get_num_chunks()):
                info = ds.id.get_chunk_info(i)
                if info.chunk_offset[0] < rows:
                    end = max(end, info.byte_offset + info.size)
    return end


def test_truncated_copies_are_named_and_resume_from_an_intact_checkpoint(complete, tmp_path):
    """Item 1: copies cut at several offsets. `info`, `export`, `render` and `play` say the file is
    truncated (one line, exit 2, at once); `--resume` either refuses in one line and leaves the copy as
    it was, or recomputes from the newest checkpoint inside the copy and ends bit-identical to the whole
    run. A cut just past what the older checkpoint needs resumes from it (one line on stderr)."""
    cfg, whole = complete
    size = whole.stat().st_size
    keep_older = _end_of(whole, 1)
    assert keep_older < _end_of(whole, 0) <= size
    cuts = {"5k": 5_000, "150k": 150_000, "tail": size - 20_000, "older": keep_older + 1}
    copies = {}
    for name, cut in cuts.items():
        copies[name] = tmp_path / f"cut_{name}.h5"
        copies[name].write_bytes(whole.read_bytes()[:cut])
    readers = []
    for name, p in copies.items():
        readers.append(("info", p))
        if name == "tail":  # the last 2 % missing: the case that read as zeros
            readers += [("export", p, "-o", tmp_path / f"{name}.csv", "--no-progress"),
                        ("render", p, "-o", tmp_path / f"{name}.mp4", "--no-progress"), ("play", p)]
    for args, r in zip(readers, school_many(*readers)):
        refused(r, args[1], "truncated")
    assert not list(tmp_path.glob("*.csv")) and not list(tmp_path.glob("*.mp4"))
    reference = frames(whole)
    before = {name: digest(p) for name, p in copies.items()}
    results = school_many(*[("run", "--resume", p, "--no-progress") for p in copies.values()])
    for (name, p), r in zip(copies.items(), results):
        assert not p.with_name(p.name + ".resume").exists()
        if r.returncode == 2:
            refused(r, p)
            assert digest(p) == before[name], name  # a refused resume leaves the copy as it was
            continue
        assert r.returncode == 0 and "completed" in r.stdout, (name, r.stderr)
        same_frames(reference, frames(p))
    older = results[list(copies).index("older")]
    assert older.returncode == 0, older.stderr
    note = older.stderr.strip()
    assert len(note.splitlines()) == 1 and "past the end" in note and "resuming from checkpoint" in note, note
    assert results[list(copies).index("5k")].returncode == 2


# -- item 2: damaged checkpoints ----------------------------------------------------------------

def _flip(path: Path, slot_index: int) -> None:
    """Flip bytes in the middle of the archive of the ``slot_index``-newest checkpoint, in place."""
    with h5py.File(path, "r") as f:
        g, meta = ckpt.valid_slots(f)[slot_index]
        info = g[ckpt.STATE].id.get_chunk_info(0)
        at = info.byte_offset + int(meta[4]) // 2
    with open(path, "r+b") as fh:
        fh.seek(at)
        b = fh.read(16)
        fh.seek(at)
        fh.write(bytes(x ^ 0xFF for x in b))


def test_damaged_checkpoint_falls_back_to_the_other_slot(stopped, tmp_path):
    """Item 2: bytes flipped in the newest checkpoint: the resume says so in one line and continues from
    the other slot, ending bit-identical to the uninterrupted run (CONFIG --resume -o RUN.h5, the same
    config). With both slots damaged: one line, exit 2, the file untouched and nothing left beside it."""
    cfg, part, ref = stopped
    one = copy_of(part, tmp_path, "one.h5")
    _flip(one, 0)
    both = copy_of(part, tmp_path, "both.h5")
    _flip(both, 0)
    _flip(both, 1)
    before = digest(both)
    r1, r2 = school_many(("run", cfg, "--resume", "-o", one, "--no-progress"),
                         ("run", "--resume", both, "--no-progress"))
    assert r1.returncode == 0, r1.stderr
    note = r1.stderr.strip()
    assert len(note.splitlines()) == 1 and "damaged" in note and "resuming from checkpoint" in note, note
    assert str(one) in note and "Traceback" not in r1.stderr
    same_frames(frames(ref), frames(one))
    refused(r2, both, "no intact checkpoint", "damaged")
    assert digest(both) == before and sorted(p.name for p in tmp_path.iterdir()) == ["both.h5", "one.h5"]


# -- item 3: outputs -----------------------------------------------------------------------------

def _wait_frames(path: Path, n: int, proc) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < TIMEOUT:
        assert proc.poll() is None, proc.communicate()
        try:
            with open_run(path) as r:
                if r.n_frames >= n:
                    return
        except Exception:  # noqa: BLE001 - not written yet
            pass
        time.sleep(0.05)
    raise AssertionError("no frames appeared")


def test_second_writer_is_refused_and_readers_see_a_live_file(tmp_path):
    """Item 3: while `school run` writes, a second writer of the same file is refused at once (with and
    without --overwrite, and --resume); `info` says it is being written (not crashed); `export` and
    `render --frame` read it. The first run then finishes cleanly."""
    cfg = write_cfg(tmp_path, scenario(duration=3600.0, count=3))  # stopped by SIGINT long before its end
    out = tmp_path / "live.h5"
    proc = subprocess.Popen(_school_command() + ["run", str(cfg), "-o", str(out), "--no-progress", "--flush", "0.2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    try:
        _wait_frames(out, 10, proc)
        rs = school_many(("run", cfg, "-o", out, "--overwrite", "--no-progress"),
                         ("run", cfg, "-o", out, "--no-progress"),
                         ("run", "--resume", out, "--no-progress"),
                         ("info", out),
                         ("export", out, "-o", tmp_path / "tracks.csv", "--no-progress"),
                         ("render", out, "--frame", "-1", "-o", tmp_path / "still.png", "--size", "64x36",
                          "--no-progress"))
        for r in rs[:3]:
            refused(r, out, "being written by another process")
        info, exp, still = rs[3:]
        assert info.returncode == 0 and "being written" in info.stdout and "crashed" not in info.stdout, info
        assert exp.returncode == 0 and (tmp_path / "tracks.csv").exists(), exp.stderr
        assert still.returncode == 0 and (tmp_path / "still.png").exists(), still.stderr
        assert proc.poll() is None
    finally:
        proc.send_signal(signal.SIGINT)
        so, se = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 130 and "interrupted by SIGINT" in so, se
    with open_run(out) as r:
        assert r.status["closed_cleanly"] and not r.live and np.isfinite(r["mackerel"].backbone[:]).all()


def test_outputs_are_never_replaced_without_overwrite(stopped, tmp_path):
    """Item 3: `-o` equal to the config is refused even with --overwrite (run and drive); an existing output
    is refused without --overwrite (run, render, export, drive), a directory always; --overwrite reruns."""
    cfg0, part, _ = stopped
    cfg = copy_of(cfg0, tmp_path, "cfg.toml")
    cfg_bytes = cfg.read_bytes()
    old = copy_of(part, tmp_path, "old.h5")
    old_digest = digest(old)
    (tmp_path / "shot.mp4").write_bytes(b"an earlier shot")
    (tmp_path / "t.csv").write_text("an earlier table\n")
    (tmp_path / "a_dir").mkdir()
    rs = school_many(("run", cfg, "-o", cfg, "--overwrite", "--no-progress"),
                     ("drive", cfg, "-o", cfg, "--overwrite"),
                     ("run", cfg, "-o", old, "--no-progress"),
                     ("drive", cfg, "-o", old),
                     ("render", old, "-o", tmp_path / "shot.mp4", "--no-progress"),
                     ("export", old, "-o", tmp_path / "t.csv", "--no-progress"),
                     ("run", cfg, "-o", tmp_path / "a_dir", "--no-progress"))
    for r in rs[:2]:
        refused(r, cfg, "input")
    refused(rs[2], old, "exists", "--overwrite")
    refused(rs[3], old, "exists")
    refused(rs[4], tmp_path / "shot.mp4", "exists")
    refused(rs[5], tmp_path / "t.csv", "exists")
    refused(rs[6], tmp_path / "a_dir", "directory")
    assert cfg.read_bytes() == cfg_bytes
    assert (tmp_path / "shot.mp4").read_bytes() == b"an earlier shot"
    assert (tmp_path / "t.csv").read_text() == "an earlier table\n"
    assert digest(old) == old_digest
    rerun = school("run", cfg, "-o", old, "--overwrite", "--no-progress", "--stop-at", "0.1")
    assert rerun.returncode == 0 and digest(old) != old_digest, rerun.stderr
    with open_run(old) as r:
        assert r.status["stop_reason"] == "stopped at t = 0.1 s"


# -- item 8: OS errors ---------------------------------------------------------------------------

def _refused_keeping_frames(out: Path, r, words) -> tuple[int, float]:
    """A write the OS refused: one line naming ``out``; the file holds frames. (frames, last time s)."""
    refused(r, out, *words)
    assert "flushed frames" in r.stderr
    with open_run(out) as f:
        n, t = f.n_frames, float(f.times[-1])
        assert n > 1 and not f.status["closed_cleanly"]
    return n, t


def _reference(cfg: Path, tmp_path: Path, stop_at: float | None = None) -> Path:
    ref = tmp_path / f"ref-{uuid.uuid4().hex[:6]}.h5"
    run(str(cfg), ref, progress=False, stop_at=stop_at)
    return ref


@pytest.fixture
def tmpfs(tmp_path):
    """A 2 MB tmpfs (needs root and mount rights), unmounted afterwards."""
    if shutil.which("mount") is None:
        pytest.skip("no mount command here to make a small tmpfs")
    mnt = tmp_path / "small_disk"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({r.stderr.strip() or 'mount failed'})")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


BIG = dict(duration=6.0, count=60, compression=0, checkpoint_interval=0.5)  # ~18 kB a frame, raw


def test_full_disk(tmpfs, tmp_path):
    """Item 8, ENOSPC: `school run` onto a full disk ends in one line (exit 2) naming the file; every
    flushed frame reads back bit for bit; a resume on the still-full disk fails in one line and leaves
    the file as it was, and nothing beside it."""
    cfg = write_cfg(tmp_path, scenario(**BIG))
    out = tmpfs / "run.h5"
    r = school("run", cfg, "-o", out, "--no-progress")
    n, t = _refused_keeping_frames(out, r, ["No space left on device", "ENOSPC"])
    same_frames(frames(_reference(cfg, tmp_path, stop_at=t)), frames(out, n))
    before = digest(out)
    r = school("run", "--resume", out, "--no-progress")
    refused(r, out, "ENOSPC", "left the file as it was")
    assert digest(out) == before and [p.name for p in tmpfs.iterdir()] == ["run.h5"]


def _file_limit(limit: int):
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # so the write fails with EFBIG instead of killing us
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_file_too_large(tmp_path):
    """Item 8, EFBIG (`ulimit -f`): one line, exit 2; the flushed frames read back bit for bit, `info`
    reads the file, and a resume without the limit completes it, bit-identical to an uninterrupted run."""
    cfg = write_cfg(tmp_path, scenario(**BIG))
    out = tmp_path / "run.h5"
    r = school("run", cfg, "-o", out, "--no-progress", preexec_fn=_file_limit(700_000))
    n, t = _refused_keeping_frames(out, r, ["File too large", "EFBIG"])
    ref = _reference(cfg, tmp_path)
    same_frames(frames(ref, n), frames(out, n))
    info, resumed = school("info", out), school("run", "--resume", out, "--no-progress")
    assert info.returncode == 0 and f"frames {n}" in info.stdout, info.stderr
    assert resumed.returncode == 0, resumed.stderr
    same_frames(frames(ref), frames(out))


def _read_only_folder(tmp_path: Path, files) -> tuple[Path, str, object]:
    """A folder holding copies of ``files`` that the test's children cannot write, though they may run as
    root: a read-only bind mount, else an immutable folder (chattr +i); skipped when neither works.

    Returns the folder, the words its refusals give, and a callable that makes it writable again.
    """
    src, ro = tmp_path / "src", tmp_path / "ro"
    src.mkdir()
    ro.mkdir()
    for f in files:
        shutil.copyfile(f, src / Path(f).name)
    bound = shutil.which("mount") and subprocess.run(["mount", "--bind", str(src), str(ro)],
                                                     capture_output=True).returncode == 0
    if bound:
        if subprocess.run(["mount", "-o", "remount,ro,bind", str(ro)], capture_output=True).returncode == 0:
            return ro, "Read-only file system", lambda: subprocess.run(["umount", str(ro)], capture_output=True)
        subprocess.run(["umount", str(ro)], capture_output=True)
    if shutil.which("chattr") and subprocess.run(["chattr", "+i", str(src)], capture_output=True).returncode == 0:
        return src, "Operation not permitted", lambda: subprocess.run(["chattr", "-i", str(src)], capture_output=True)
    pytest.skip("no read-only folder can be made here (no bind mount, no chattr +i)")


def test_read_only_folder_and_a_directory(stopped, tmp_path):
    """Item 8: a read-only folder is one line before any work (run, export); a resume there fails in one
    line and leaves the run file as it was, and nothing else; an output that is a directory, one line."""
    cfg, part, _ = stopped
    folder, words, undo = _read_only_folder(tmp_path, [part])
    try:
        run_file = folder / part.name
        before = digest(run_file)
        rs = school_many(("run", cfg, "-o", folder / "new.h5", "--no-progress"),
                         ("export", run_file, "-o", folder / "t.csv", "--no-progress"),
                         ("run", "--resume", run_file, "--no-progress"),
                         ("run", cfg, "-o", tmp_path, "--no-progress"))
        refused(rs[0], folder / "new.h5", words)
        refused(rs[1], folder / "t.csv", words)
        refused(rs[2], run_file, words)
        refused(rs[3], tmp_path, "is a directory")
        assert digest(run_file) == before and [p.name for p in folder.iterdir()] == [part.name]
    finally:
        undo()


# -- item 10: a resume checks its config ---------------------------------------------------------

def test_resume_refuses_another_dt_count_or_species(stopped, tmp_path):
    """Item 10: `school run CONFIG --resume -o RUN.h5` with another dt, count or species is refused, naming
    the key; and a checkpoint that does not fit the file's own config (tampered) is refused too."""
    cfg0, part, _ = stopped
    variants = {"simulation.dt": ("dt", 0.001), "species.0.count": ("count", 5), "species": ("name", "tuna")}
    cmds, files = [], {}
    for key, (what, value) in variants.items():
        d = scenario(duration=2.0)
        if what == "dt":
            d["simulation"]["dt"] = value
        else:
            d["species"][0][what] = value
            if what == "name":
                for e in d["script"]:
                    e["species"] = value
        files[key] = copy_of(part, tmp_path, f"{what}.h5")
        cmds.append(("run", write_cfg(tmp_path, d, f"{what}.toml"), "--resume", "-o", files[key], "--no-progress"))
    tampered = copy_of(part, tmp_path, "tampered.h5")
    with h5py.File(tampered, "r+") as f:  # the file's own config now says another dt than its checkpoints
        stored = tomllib.loads(f["parameters"].attrs["config"])  # variable-length UTF-8: a str
        stored["simulation"]["dt"] = 0.001
        f["parameters"].attrs["config"] = tomli_w.dumps(stored)
    cmds.append(("run", "--resume", tampered, "--no-progress"))
    before = {p: digest(p) for p in list(files.values()) + [tampered]}
    rs = school_many(*cmds)
    for (key, path), r in zip(files.items(), rs):
        refused(r, path, key + " =")
    refused(rs[-1], tampered, "checkpoint does not match", "simulation.dt")
    assert all(digest(p) == h for p, h in before.items())
    assert not list(tmp_path.glob("*.resume"))

