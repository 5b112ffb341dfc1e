"""Repeatability (issue 3 §4, Acceptance "Repeatability"): determinism, and resumed runs equal uninterrupted ones."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from school.cli import main
from school.config import parse_config
from school.io import open_run
from school.runner import run

from conftest import small_scenario

ELEMENTS = ("position", "velocity", "heading", "backbone", "mode", "alive")


pytestmark = pytest.mark.usefixtures("one_numba_thread")  # small runs: one numba thread


def scenario(model: str, duration: float = 3.0) -> dict:
    """Eight fish in a box facing random ways, with a behaviour model: exercises the RNG, the script
    (a turn and a rapid start) and the behaviour engine's state across a checkpoint."""
    d = small_scenario(duration=duration, count=8)
    d["species"][0]["initial"] = {"layout": "box", "size": [3.0, 3.0, 1.0], "heading": "random", "speed": 0.3}
    d["behaviour"] = {"model": model}
    return d


def frames(path) -> dict:
    with open_run(path) as r:
        out = {f"{s}/{el}": r[s][el][:] for s in r.species for el in ELEMENTS}
        out["times"] = r.times
        ev = r.events
        out.update({f"events/{k}": ev[k] for k in ("time", "species", "fish", "kind", "value")})
        out.update({f"obs/{s}/{k}": v for s, d in r.observables.items() for k, v in d.items()})
        assert r.status["closed_cleanly"] and r.status["stop_reason"] == "completed"
    return out


def assert_same(a: dict, b: dict, atol: float = 0.0) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape, k
        if atol == 0.0:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        else:
            np.testing.assert_allclose(a[k], b[k], rtol=0, atol=atol, err_msg=k)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """Uninterrupted reference runs, one per behaviour model."""
    out = {}
    for model in ("none", "reynolds"):
        path = tmp_path_factory.mktemp("ref") / f"{model}.h5"
        run(parse_config(scenario(model), model), path, progress=False)
        out[model] = path
    return out


@pytest.mark.parametrize("model", ["none", "reynolds"])
def test_determinism(model, uninterrupted, tmp_path):
    """§4: the same config and seed give bit-identical frames, events and observables on the same machine."""
    again = tmp_path / "again.h5"
    run(parse_config(scenario(model), model), again, progress=False)
    assert_same(frames(uninterrupted[model]), frames(again))
    other = tmp_path / "seed.h5"
    run(parse_config(scenario(model), model), other, progress=False, seed=99)
    assert not np.array_equal(frames(other)["mackerel/position"], frames(again)["mackerel/position"])


@pytest.mark.parametrize("model", ["none", "reynolds"])
@pytest.mark.parametrize("stop", [0.45, 1.3, 2.0])  # between checkpoints, across the turn, after the rapid start
def test_resume_equals_uninterrupted(model, stop, uninterrupted, tmp_path):
    """§4: a run stopped part-way and resumed from its checkpoint has the frames of an uninterrupted run
    (to 1e-6; in fact bit-identical), and its events once each."""
    path = tmp_path / "part.h5"
    s1 = run(parse_config(scenario(model), model), path, progress=False, stop_at=stop)
    assert not s1.completed and s1.sim_time == pytest.approx(stop, abs=0.002)
    s2 = run(None, path, resume=True, progress=False)
    assert s2.completed
    a, b = frames(uninterrupted[model]), frames(path)
    assert_same(a, b, atol=1e-6)
    assert_same(a, b)


def test_resume_after_sigkill_via_cli(tmp_path, write_toml, school_cli, capsys):
    """§2 `school run --resume`, §4: a run killed by SIGKILL resumes from its last checkpoint and ends
    equal to an uninterrupted run."""
    data = scenario("reynolds", duration=30.0)
    path = write_toml(data)
    ref = tmp_path / "ref.h5"
    assert main(["run", str(path), "-o", str(ref), "--no-progress"]) == 0
    out = tmp_path / "killed.h5"
    proc = school_cli("run", path, "-o", out, "--no-progress", "--flush", "0.2")
    t0 = time.monotonic()
    while time.monotonic() - t0 < 120:
        assert proc.poll() is None, "the run ended before it could be killed"
        try:
            with open_run(out) as r:
                if r.n_frames >= 90:
                    break
        except Exception:
            pass
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    with open_run(out) as r:
        assert not r.status["closed_cleanly"] and r.n_frames < 901
    capsys.readouterr()
    assert main(["run", "--resume", str(out), "--no-progress"]) == 0
    assert "completed" in capsys.readouterr().out
    assert_same(frames(ref), frames(out))


def test_resume_refusals(uninterrupted, tmp_path, write_toml, capsys):
    """§2: --resume keeps the run's own config; a complete run has nothing to resume (exit 2, one line)."""
    done = uninterrupted["none"]
    assert main(["run", "--resume", str(done), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "already complete" in err and len(err.strip().splitlines()) == 1
    assert main(["run", "--resume", str(done), "--set", "simulation.duration=9"]) == 2
    assert "keeps its own config" in capsys.readouterr().err


def test_api_refuses_an_existing_output(uninterrupted, tmp_path):
    """Issue 13 item 3: runner.run refuses an existing output unless overwrite=True, and never replaces
    its own config; a refused run leaves the file as it was."""
    from school.errors import SchoolError

    path = tmp_path / "again.h5"
    path.write_bytes(uninterrupted["none"].read_bytes())
    with pytest.raises(SchoolError, match="exists"):
        run(parse_config(scenario("none", duration=0.2), "none"), path, progress=False)
    assert path.read_bytes() == uninterrupted["none"].read_bytes()
    s = run(parse_config(scenario("none", duration=0.2), "none"), path, progress=False, overwrite=True)
    assert s.completed and s.frames == 7
    cfg = tmp_path / "c.toml"
    cfg.write_text(parse_config(scenario("none", duration=0.2), "none").to_toml())
    with pytest.raises(SchoolError, match="input"):
        run(str(cfg), cfg, progress=False, overwrite=True)
