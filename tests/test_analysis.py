"""Issue 16 §2: the same measures on simulated and tracked fish (school.analysis), `school compare`
and `school fit`."""

from __future__ import annotations

import csv
import math
import tomllib
from types import SimpleNamespace

import numpy as np
import pytest
import tomli_w
from analysis_helpers import PX, couzin, gaps, image_xy, school_command, simulate

import behaviours.observables as bobs
from school.analysis import MEASURES, compare_runs, measure_arrays, measure_run, total
from school.analysis import frame as fr
from school.analysis.fit import parse_set, parse_values
from school.errors import SchoolError
from school.io import open_run
from school.tracks import import_tracks


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Couzin runs of 12 agents: a parallel group (Δr_o = 10) and a swarm (Δr_o = 0)."""
    d = tmp_path_factory.mktemp("analysis")
    return {"parallel": simulate(d / "parallel.h5", width=10.0), "swarm": simulate(d / "swarm.h5", width=0.0)}


def test_behaviour_layer_records_through_school_analysis():
    """Requirement: one implementation: the behaviour layer's observables are school.analysis's
    functions, and the recorders give the recorded names."""
    for name in ("polarization", "rotation", "nnd", "mean_speed", "classify", "recorders", "observe"):
        assert getattr(bobs, name) is getattr(fr, name)
    assert tuple(bobs.recorders()) == fr.NAMES == ("polarization", "rotation", "nnd", "speed", "alive")


def test_frame_measures_on_hand_built_groups():
    """Requirement: O_p, O_r, nnd, speed, alive and spread of hand-solvable groups; dead fish skipped."""
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    pos = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(8)]) * 2.0
    tangent = np.column_stack([-np.sin(ang), np.cos(ang), np.zeros(8)])
    g = SimpleNamespace(position=pos, velocity=tangent * 0.5, heading=tangent, length=np.full(8, 0.5),
                        alive=np.ones(8, bool))
    o = fr.observe(g)
    assert o["polarization"] == pytest.approx(0.0, abs=1e-12) and o["rotation"] == pytest.approx(1.0)
    assert o["nnd"] == pytest.approx(2 * 2.0 * np.sin(np.pi / 8) / 0.5)
    assert o["speed"] == pytest.approx(0.5) and o["alive"] == 8.0
    assert fr.spread(pos, g.length) == pytest.approx(4.0)             # radius 2 m / 0.5 m
    g.alive[1::2] = False
    assert fr.observe(g)["alive"] == 4.0
    assert fr.observe(g)["nnd"] == pytest.approx(2 * 2.0 * np.sin(np.pi / 4) / 0.5)


def test_neighbour_bearing_distance_and_turning_rate_on_known_motion():
    """Requirement: the neighbour map's frame (x ahead, y left) and the turning rate (deg/s):
    two fish abreast heading +x see each other at ±90°, 1 BL apart; a fish whose heading turns
    30°/s has a turning rate of 30 deg/s."""
    T = 11
    t = np.arange(T) * 0.2
    yaw = np.radians(30.0) * t
    head = np.zeros((T, 2, 3))
    head[:, 0, 0], head[:, 0, 1] = np.cos(yaw), np.sin(yaw)
    head[:, 1, 0] = 1.0
    pos = np.zeros((T, 2, 3))
    pos[:, 1, 1] = 0.3
    m = measure_arrays(t, pos, head * 0.6, head, np.ones((T, 2), bool), np.array([0.3, 0.3]), k=1)
    assert m.frames == T
    np.testing.assert_allclose(m.samples["neighbour_distance"], 1.0)
    b = m.samples["neighbour_bearing"].reshape(T, 2)
    np.testing.assert_allclose(b[:, 1], -90.0)                          # fish 0 is to the right of fish 1
    np.testing.assert_allclose(b[0, 0], 90.0)                           # at t = 0 fish 1 is to fish 0's left
    rate = m.samples["turning_rate"]
    assert rate.size == 2 * (T - 1)
    np.testing.assert_allclose(np.sort(rate)[-(T - 1):], 30.0, rtol=1e-9)
    np.testing.assert_allclose(np.sort(rate)[:T - 1], 0.0, atol=1e-9)
    np.testing.assert_allclose(m.samples["speed"], 2.0)                 # 0.6 m/s / 0.3 m
    assert math.isnan(m.scalars["speed_polarization"])                  # speed does not vary


def test_measures_of_a_run_use_its_recorded_observables(runs):
    """Requirement: the per-frame samples are the recorder's numbers (float32 frames in, float32 out)."""
    m = measure_run(runs["parallel"])
    with open_run(runs["parallel"]) as r:
        obs = r.observables["agents"]
        assert m.frames == r.n_frames
    np.testing.assert_allclose(m.samples["polarization"], obs["polarization"], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(m.samples["rotation"], obs["rotation"], rtol=1e-4, atol=1e-5)
    assert m.samples["nnd"].size == 12 * m.frames
    assert set(m.samples) == set(MEASURES)


def test_compare_a_run_with_itself_is_zero_and_with_another_state_far(runs):
    """Requirement: the distance of a run to itself is 0; a swarm against a parallel group is far."""
    a, b, same = compare_runs(runs["parallel"], runs["parallel"])
    assert all(d.distance == 0.0 for d in same if math.isfinite(d.distance))
    assert all(d.wasserstein == 0.0 for d in same if math.isfinite(d.wasserstein))
    assert total(same) == 0.0
    _, _, far = compare_runs(runs["swarm"], runs["parallel"], t_from=4.0, t_from_b=4.0)
    by = {d.name: d for d in far}
    assert by["polarization"].distance > 0.8                            # O_p near 1 against a swarm's
    assert total(far) > 3.0
    assert all(0.0 <= d.distance <= 1.0 for d in far if math.isfinite(d.distance))


def test_compare_command_writes_html_and_png_reports(runs, tmp_path):
    """Requirement: `school compare RUN.h5 TRACKS.h5 -o report.html|.png` (installed command)
    prints a distance per measure and writes the report."""
    r = school_command("compare", runs["swarm"], runs["parallel"], "-o", tmp_path / "report.html")
    assert r.returncode == 0, r.stderr
    for name in list(MEASURES) + ["neighbour_map", "speed_polarization", "summed distance"]:
        assert name in r.stdout
    page = (tmp_path / "report.html").read_text()
    assert "<table>" in page and "data:image/png;base64," in page
    from school.plots.compare import write_report

    a, b, ds = compare_runs(runs["swarm"], runs["parallel"])
    png = write_report(a, b, ds, tmp_path / "report.png")
    from PIL import Image

    with Image.open(png) as im:
        assert im.size == (1050, 1650)                                  # 7 × 11 in at 150 dpi
    bad = school_command("compare", runs["swarm"], runs["parallel"], "-o", tmp_path / "r.txt")
    assert bad.returncode == 2 and "unknown report type" in bad.stderr


def test_fit_values_and_set_parsing():
    """Requirement: --values are comma-separated TOML values, --set KEY=VALUE as TOML."""
    assert parse_values("0, 2.5,true,\"a\",word", "k") == [0, 2.5, True, "a", "word"]
    with pytest.raises(SchoolError, match="no values"):
        parse_values(" , ", "k")
    assert parse_set(["simulation.duration=30", "species.0.name=fish"]) == {"simulation.duration": 30,
                                                                            "species.0.name": "fish"}
    with pytest.raises(SchoolError, match="KEY=VALUE"):
        parse_set(["nothing"])


@pytest.mark.slow
def test_fit_finds_the_orientation_width_of_tracked_couzin_agents(tmp_path):
    """Requirement: `school fit` on tracks made from a Couzin run with a known orientation width
    (Δr_o = 12, a camera's 2D view with gaps, its steady part) ranks the grid with the variants
    of another seed and finds the width within one grid step; summary.csv has the distance per
    variant, best.toml the best config."""
    truth = simulate(tmp_path / "truth.h5", width=12.0, seed=7)
    with open_run(truth) as r:
        keep = r.times >= 4.0
        p = r["agents"].position[:][keep].astype(np.float64)
    xy = image_xy(p)
    xy[gaps(xy.shape[:2])] = np.nan
    np.save(tmp_path / "trajectories.npy", {"trajectories": xy, "frames_per_second": 5.0, "body_length": PX},
            allow_pickle=True)
    import_tracks(tmp_path / "trajectories.npy", tmp_path / "tracks.h5")
    base = tmp_path / "base.toml"
    base.write_text(tomli_w.dumps(couzin(width=1.0, seed=8)), encoding="utf-8")
    grid = [0.0, 6.0, 12.0]
    r = school_command("fit", tmp_path / "tracks.h5", "--config", base, "--keys", "behaviour.couzin.orientation_width",
                       "--values", ",".join(map(str, grid)), "--from", "4", "-o", tmp_path / "fit", "--workers", "1",
                       "--no-progress", timeout=600)
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "fit" / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(grid) and all(row["status"] == "complete" for row in rows)
    assert {"distance", "rank", "distance_polarization", "distance_neighbour_map"} <= set(rows[0])
    best = min(rows, key=lambda row: float(row["distance"]))
    assert best["rank"] == "1"
    found = float(best["behaviour.couzin.orientation_width"])
    assert abs(grid.index(found) - grid.index(12.0)) <= 1
    cfg = tomllib.loads((tmp_path / "fit" / "best.toml").read_text())
    assert cfg["behaviour"]["couzin"]["orientation_width"] == found
    assert f"best: behaviour.couzin.orientation_width = {found!r}" in r.stdout
