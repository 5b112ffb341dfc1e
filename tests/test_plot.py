"""Issue 16 §1: `school plot` on a run, on imported tracks and on a sweep summary.

The inputs are synthetic (prescribed motion written by the real recorder, a summary written by
the sweep's writer), so the figures depend on the plotting code alone. Each figure is checked
for its size, for data in every panel (its axes, and non-background pixels inside each), and
against a reference image in tests/data/ (a quarter-size grey copy) within a tolerance.
Regenerate the references with ``SCHOOL_REGENERATE_PLOTS=1 python -m pytest tests/test_plot.py``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from analysis_helpers import PX, image_xy, school_command
from PIL import Image

from school.analysis.frame import recorders
from school.distributed.summary import columns, write_summary
from school.errors import SchoolError
from school.plots import plot, style
from school.plots.phase import summary_figure
from school.plots.timeline import passes, run_figure

DATA = Path(__file__).parent / "data"
REGENERATE = os.environ.get("SCHOOL_REGENERATE_PLOTS") == "1"
SHRINK = 4            # references are stored at a quarter of the size, in grey
TOLERANCE = 6.0       # mean absolute grey difference allowed, of 255 (fonts and antialiasing)
FPS, T, N = 10.0, 60, 10


def _frames():
    """Prey milling for 3 s, then swimming off in parallel; a predator crossing the group at 2–3 s."""
    t = np.arange(T) / FPS
    ang = np.linspace(0, 2 * np.pi, N, endpoint=False)
    pos = np.zeros((T, N, 3))
    head = np.zeros((T, N, 3))
    blend = np.clip((t - 3.0) / 1.5, 0.0, 1.0)[:, None]
    phi = ang[None, :] + 0.8 * t[:, None]
    pos[..., 0] = (1 - blend) * 1.5 * np.cos(phi) + blend * (1.5 * np.cos(ang) + 1.2 * (t[:, None] - 3.0))
    pos[..., 1] = 1.5 * np.sin(np.where(blend > 0, ang, phi))
    tx, ty = -np.sin(phi), np.cos(phi)
    head[..., 0] = (1 - blend) * tx + blend
    head[..., 1] = (1 - blend) * ty
    head /= np.linalg.norm(head, axis=2, keepdims=True)
    shark = np.zeros((T, 1, 3))
    shark[:, 0, 0] = -6.0 + 2.4 * t
    return t, pos, head, shark


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """A synthetic run of 10 prey and a predator with turns, rapid starts and a capture."""
    from school.config import parse_config
    from school.io.writer import Recorder
    from school.recording import species_meta
    from school.vocabulary import EVENT_CAPTURE, EVENT_RAPID, EVENT_TURN

    path = tmp_path_factory.mktemp("plot") / "synthetic.h5"
    cfg = parse_config({"simulation": {"duration": (T - 1) / FPS, "dt": 0.1, "frame_rate": FPS, "seed": 1},
                        "species": [{"name": "herring", "body": "point", "count": N, "length": 0.5},
                                    {"name": "shark", "role": "predator", "body": "point", "count": 1,
                                     "length": 1.0}]})
    t, pos, head, shark = _frames()
    groups = []
    for sp, p, h in ((cfg.species[0], pos, head), (cfg.species[1], shark, np.tile([[1.0, 0, 0]], (T, 1, 1)))):
        n = p.shape[1]
        L = np.full(n, sp.length)
        groups.append((SimpleNamespace(n=n, backbone=np.zeros((n, 5, 3)), length=L), p, h, L))
    metas = [species_meta(sp, g) for sp, (g, *_) in zip(cfg.species, groups)]
    rec = Recorder(path, cfg.to_toml(), 1, 0.1, metas, {}, observables=recorders(), compression=0)
    rec.start()
    alive = np.ones((T, N), bool)
    alive[21:, 4] = False                                   # eaten at t = 2.0 s
    for k in range(T):
        gs = []
        for i, (g, p, h, L) in enumerate(groups):
            v = np.gradient(p, 1 / FPS, axis=0)[k]
            bb = p[k][:, None, :] + (0.5 - np.arange(5) / 4)[None, :, None] * L[:, None, None] * h[k][:, None, :]
            gs.append(SimpleNamespace(position=p[k], velocity=v, heading=h[k], backbone=bb,
                                      mode=np.zeros(p.shape[1], np.int8),
                                      alive=alive[k] if i == 0 else np.ones(1, bool), length=L))
        if k == 5:
            rec.add_events(t[k], 0, np.arange(3), EVENT_TURN, 0.5)
        if k == 18:
            rec.add_events(t[k], 0, np.array([2, 3, 5]), EVENT_RAPID, 1.0)
        if k == 21:
            rec.add_events(t[k], 1, 0, EVENT_CAPTURE, 0.0)
        rec.record(k, float(t[k]), gs)
    rec.close("completed")
    return path


@pytest.fixture(scope="module")
def tracks_file(run_file, tmp_path_factory):
    """The synthetic prey seen by a camera (idtracker.ai trajectories with gaps), imported."""
    from school.tracks import import_tracks

    d = tmp_path_factory.mktemp("plot_tracks")
    _, pos, _, _ = _frames()
    xy = image_xy(pos / 0.5)
    xy[np.random.default_rng(2).random((T, N)) < 0.08] = np.nan
    np.save(d / "trajectories.npy", {"trajectories": xy, "frames_per_second": FPS, "body_length": PX},
            allow_pickle=True)
    return import_tracks(d / "trajectories.npy", d / "tracks.h5").path


def _summary(path: Path, two_keys: bool = False) -> Path:
    """A Couzin-like sweep summary: swarm at Δr_o = 0, torus at 1–2, parallel from 4, three seeds."""
    keys = ["behaviour.couzin.orientation_width"] + (["behaviour.couzin.attraction_width"] if two_keys else [])
    rows, i = [], 0
    widths = [0.0, 1.0, 2.0, 4.0, 8.0, 12.0]
    for w in widths:
        for a in ([6.0, 10.0, 14.0] if two_keys else [None]):
            for seed in (1, 2, 3):
                jitter = 0.03 * math.sin(7 * i)
                i += 1
                pol = (0.1 if w == 0 else 0.2 if w <= 2 else 0.95) + jitter
                rot = (0.15 if w == 0 else 0.8 if w <= 2 else 0.05) + jitter
                if a is not None:
                    pol = min(1.0, pol * (0.6 + a / 35))
                row = {"variant": f"v{i}", "status": "complete", "action": "ran", "message": "", "seed": seed,
                       keys[0]: w, "frames": 401, "sim_time": 200.0, "wall_time": 1.0, "file": "",
                       "polarization_mean": pol, "rotation_mean": rot, "polarization_final": pol,
                       "rotation_final": rot, "nnd_mean": 1.2 + 0.1 * w / 12 + jitter, "nnd_final": 1.3,
                       "speed_mean": 3.0 + jitter, "speed_final": 3.0, "alive_mean": 100.0, "alive_final": 100.0}
                if a is not None:
                    row[keys[1]] = a
                rows.append(row)
    assert set(rows[0]) <= set(columns(keys))
    return write_summary(path, rows, keys)


def _grey(png: Path) -> np.ndarray:
    with Image.open(png) as im:
        small = im.convert("L").resize((im.width // SHRINK, im.height // SHRINK), Image.Resampling.BOX)
        return np.asarray(small, np.float64)


def _check_image(fig, png: Path, reference: str, height_in: float, empty=()) -> None:
    """Size, non-blank panels (but those labelled in ``empty``) and closeness to the reference."""
    with Image.open(png) as im:
        assert im.size == (round(style.WIDTH * style.DPI), round(height_in * style.DPI))
        rgb = np.asarray(im.convert("RGB"), np.float64)
    fig.draw_without_rendering()
    H = rgb.shape[0]
    for ax in fig.axes:
        if not ax.get_visible() or ax.get_label() == "<colorbar>" or ax.get_ylabel() in empty:
            continue
        b = ax.get_window_extent()
        box = rgb[int(H - b.y1) + 2:int(H - b.y0) - 2, int(b.x0) + 2:int(b.x1) - 2]
        coloured = (np.ptp(box, axis=2) > 40).mean()      # data are drawn in colour; frames and text in grey
        assert coloured > 3e-4, f"panel {ax.get_ylabel()!r} looks blank"
    ref = DATA / reference
    got = _grey(png)
    if REGENERATE:
        Image.fromarray(got.round().astype(np.uint8)).save(ref, optimize=True)
    want = np.asarray(Image.open(ref), np.float64)
    assert want.shape == got.shape
    assert np.abs(got - want).mean() < TOLERANCE


def _finite_lines(ax) -> bool:
    return any(np.isfinite(np.asarray(ln.get_ydata(), float)).any() for ln in ax.lines)


def test_run_plot_has_a_panel_per_observable_events_and_the_predator_pass(run_file, tmp_path):
    """Requirement: a run's plot has one panel per observable (polarization, rotation, nnd in BL,
    speed in BL/s, alive) with data, a raster of turns, rapid starts and captures below, the
    predator's pass shaded, a legend per species; the figure matches its reference."""
    fig = run_figure(run_file)
    axes = fig.axes
    labels = [ax.get_ylabel() for ax in axes]
    assert labels == ["polarization $O_p$", "rotation $O_r$", "nearest-neighbour\ndistance (BL)", "speed (BL/s)",
                      "fish alive", "events"]
    for ax in axes[:-1]:
        assert _finite_lines(ax)
    assert [t.get_text() for t in axes[-1].get_yticklabels()] == ["rapid starts", "turns", "captures"]
    assert [t.get_text() for t in axes[0].get_legend().get_texts()] == ["herring", "shark (predator)",
                                                                        "predator pass"]
    (a, b), = passes_of(run_file)
    # the shark (x = −6 + 2.4 t m) comes within 3 prey BL (1.5 m) of the ring (radius 1.5 m) at t = 1.25 s
    assert a == pytest.approx(1.3) and b > a + 1.0
    speed = next(ln for ln in axes[3].lines if ln.get_label() == "herring").get_ydata()
    assert np.nanmedian(speed) == pytest.approx(1.2 / 0.5 * 1.0, rel=0.5)   # BL/s, not m/s
    png = plot(run_file, tmp_path / "run.png")
    _check_image(fig, png, "plot_run.png", 5 * 1.25 + 1.1)


def passes_of(path):
    from school.io import open_run

    with open_run(path) as r:
        return passes(r, ["herring"])


def test_plot_selects_species_and_observables_and_says_what_is_allowed(run_file, tmp_path):
    """Requirement: --species and --observables pick what is drawn; a wrong name is one line naming
    the allowed ones; -o takes .png, .pdf and .svg."""
    fig = run_figure(run_file, species=["herring"], observables=["rotation", "alive"])
    assert [ax.get_ylabel() for ax in fig.axes] == ["rotation $O_r$", "fish alive", "events"]
    with pytest.raises(SchoolError, match="allowed: polarization, rotation, nnd, speed, alive"):
        run_figure(run_file, observables=["vorticity"])
    with pytest.raises(SchoolError, match="allowed: herring, shark"):
        run_figure(run_file, species=["cod"])
    with pytest.raises(SchoolError, match=r"allowed: \.png, \.pdf, \.svg"):
        plot(run_file, tmp_path / "x.jpg")
    for ext in (".pdf", ".svg"):
        out = plot(run_file, tmp_path / f"run{ext}")
        assert out.stat().st_size > 5000
        a = out.read_bytes()
        plot(run_file, out)
        assert out.read_bytes() == a                                    # no timestamps: same figure, same file


def test_tracks_plot_reads_like_a_run(tracks_file, tmp_path):
    """Requirement: `school plot TRACKS.h5` draws imported tracks the same way: panels with data,
    'fish tracked' counting the animals present, no events."""
    fig = run_figure(tracks_file)
    assert [ax.get_ylabel() for ax in fig.axes][-2:] == ["fish tracked", "events"]
    for ax in fig.axes[:-1]:
        assert _finite_lines(ax)
    assert "tracked data (idtracker)" in fig.axes[0].get_title(loc="left")
    png = plot(tracks_file, tmp_path / "tracks.png")
    assert fig.axes[-1].texts[0].get_text() == "no events recorded"
    _check_image(fig, png, "plot_tracks.png", 5 * 1.25 + 1.1, empty=("events",))


def test_sweep_summary_phase_diagram_shows_the_couzin_transition(tmp_path):
    """Requirement: a one-key summary draws O_p and O_r against the key (seeds as points, their
    mean as a line) with the state of each value: swarm → torus → parallel at a glance."""
    s = _summary(tmp_path / "summary.csv")
    fig = summary_figure(s)
    top = fig.axes[0]
    states = [t.get_text() for t in top.texts]
    assert states == ["swarm", "torus", "torus", "parallel", "parallel", "parallel"]
    means = [ln for ln in top.lines if ln.get_linestyle() == "-"]
    assert len(means) == 2 and len(means[0].get_xdata()) == 6
    points = [ln for ln in top.lines if ln.get_marker() == "o"]
    assert len(points[0].get_xdata()) == 18                             # 6 values × 3 seeds
    for ax in fig.axes:
        assert _finite_lines(ax)
    png = plot(s, tmp_path / "phase.png")
    _check_image(fig, png, "plot_phase.png", 1.9 * 3 + 0.4)


def test_two_key_summary_draws_heat_maps(tmp_path):
    """Requirement: two swept keys give a heat map per observable of the mean over seeds."""
    s = _summary(tmp_path / "summary.csv", two_keys=True)
    fig = summary_figure(s, observables=["polarization", "rotation"])
    maps = [ax for ax in fig.axes if ax.images]
    assert len(maps) == 2
    grid = maps[0].images[0].get_array()
    assert grid.shape == (3, 6) and np.isfinite(grid).all()
    assert grid[:, -1].mean() > grid[:, 0].mean() + 0.5                 # parallel at large Δr_o
    png = plot(s, tmp_path / "heat.png", observables=["polarization", "rotation"])
    _check_image(fig, png, "plot_heat.png", 2.6 + 0.3)


def test_plot_command_on_a_run_and_a_summary(run_file, tmp_path):
    """Requirement: the installed `school plot` draws a run and a summary (tracks are run files);
    errors are one line."""
    s = _summary(tmp_path / "summary.csv")
    for src, out in ((run_file, "run.png"), (s, "phase.svg")):
        r = school_command("plot", src, "-o", tmp_path / out)
        assert r.returncode == 0, r.stderr
        assert (tmp_path / out).stat().st_size > 5000
    r = school_command("plot", run_file, "-o", tmp_path / "a.png", "--observables", "nope")
    assert r.returncode == 2 and "not recorded" in r.stderr and "Traceback" not in r.stderr
