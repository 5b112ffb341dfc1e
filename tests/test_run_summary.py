"""What a run file tells other tools: its strings, its resolved config, `school info --json` and DataFrames."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import numba_threads, small_scenario
from school.config import parse_config
from school.io import open_run
from school.runner import run


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A 1 s run of three fish with one turn and one rapid start, written once for the module."""
    d = tmp_path_factory.mktemp("summary")
    with numba_threads(1):
        run(parse_config(small_scenario(duration=1.0, count=3), file="<test>"), d / "run.h5", progress=False)
    return d / "run.h5"


def test_every_string_attribute_reads_back_as_str(small_run):
    """H5MD strings (units, names, author, creator, config, status) are variable-length UTF-8,
    which h5py returns as ``str``; no attribute anywhere is fixed-length bytes."""
    found = []

    def visit(name, obj):
        for key, v in obj.attrs.items():
            if (name, key) == ("status", "stop_reason"):
                continue  # fixed-length on purpose: rewritten in place at close (docs/run-file.md)
            if isinstance(v, (bytes, np.bytes_)) or (isinstance(v, np.ndarray) and v.dtype.kind in "SO"):
                found.append((name, key, v))

    with h5py.File(small_run, "r") as f:
        f.visititems(visit)
        assert f["h5md/creator"].attrs["name"] == "school"
        assert f["particles/mackerel/position/value"].attrs["unit"] == "m"
        assert list(f["events/kind"].attrs["names"])[:3] == ["turn_start", "rapid_start", "capture"]
    assert [x for x in found if not (isinstance(x[2], np.ndarray) and all(isinstance(s, str) for s in x[2]))] == []


def test_parameters_hold_the_resolved_config(small_run):
    """/parameters names every value the run used: the mode's tail amplitude and wavelength, the role's
    colour and the bend weights, though the config left them unset; it reads back to the same run."""
    with open_run(small_run) as r:
        data = tomllib.loads(r.config_text)
        cfg = r.config
    sp = data["species"][0]
    assert sp["gait"]["wavelength"] == cfg.species[0].wavelength == 1.0   # carangiform's default
    assert sp["gait"]["amplitude"] == cfg.species[0].amplitude
    assert len(sp["turn"]["weights"]) == len(sp["rapid_start"]["weights"]) == sp["segments"] - 1
    assert sp["color"] == list(cfg.species[0].base_color())
    assert parse_config(data).to_toml() == r.config_text


def test_info_json_through_the_installed_command(small_run):
    """`school info RUN.h5 --json` prints the summary with each observable's final and mean value."""
    school = Path(sys.executable).with_name("school")  # the console script installed beside this Python
    p = subprocess.run([str(school), "info", str(small_run), "--json"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["frames"] == 31 and s["closed_cleanly"] and s["state"] == "closed cleanly" and not s["tracked"]
    assert s["events"]["turn_start"] >= 1 and s["events"]["rapid_start"] >= 1
    with open_run(small_run) as r:
        speed = np.asarray(r.observables["mackerel"]["speed"], np.float64)
    got = s["species"]["mackerel"]["observables"]["speed"]
    assert got["final"] == pytest.approx(speed[-1]) and got["mean"] == pytest.approx(speed.mean())


def test_dataframes_of_tracks_observables_and_events(small_run):
    """`open_run(p).to_dataframe(kind)`: one row per fish per frame with the body length; one row per
    frame and species of observables; events with angle values also in degrees."""
    with open_run(small_run) as r:
        tracks, obs, ev = (r.to_dataframe(k) for k in ("tracks", "observables", "events"))
        length = np.asarray(r["mackerel"].length, np.float32)
        n_frames = r.n_frames
        with pytest.raises(Exception, match="allowed: tracks, observables, events"):
            r.to_dataframe("frames")
    assert len(tracks) == 3 * n_frames
    assert np.array_equal(tracks["length"].to_numpy()[:3], length)
    assert len(obs) == n_frames and {"polarization", "speed", "nnd"} <= set(obs.columns)
    angle = ev["kind"].isin(["turn_start", "rapid_start"])
    assert angle.any() and (ev.loc[angle, "value_unit"] == "rad").all()
    assert np.allclose(ev.loc[angle, "value_deg"], np.degrees(ev.loc[angle, "value"]))
    turn = ev[ev["kind"] == "turn_start"].iloc[0]
    assert turn["value_deg"] == pytest.approx(60.0, abs=1e-6)  # the script's 60° turn, in the script's unit
