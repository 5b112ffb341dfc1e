"""Off-screen rendering (issue 5): stills, image regression, movies, player, bad input.

The run file is synthetic (school.viz.synthetic): written by the real recorder
with real species tables, with a prescribed swimming wave instead of physics,
so these tests take seconds. Set SCHOOL_UPDATE_REFERENCE=1 to rewrite the
reference image after an intended change of the look.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import imageio.v2 as iio
import numpy as np
import pytest

from school.cli import main
from school.errors import SchoolError
from school.viz import Player, Scene, render, render_frame
from school.viz.synthetic import write_synthetic_run

DATA = Path(__file__).parent / "data"
REFERENCE = DATA / "render_reference.png"
REF_SIZE = (192, 108)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    """12 mackerel, 1 tuna behind them and a rock ahead, 6 frames at 30 fps."""
    path = tmp_path_factory.mktemp("render") / "small.h5"
    return write_synthetic_run(path, n_fish=12, frames=6, predators=1, obstacles=[((2.0, 0.0, 0.6), 0.4)], seed=11)


def _project(scene: Scene, pts: np.ndarray) -> np.ndarray:
    """World points (K, 3) → image (row, col) pixel coordinates (K, 2)."""
    ren = scene.plotter.renderer
    h = scene.size[1]
    out = []
    for p in pts:
        ren.SetWorldPoint(float(p[0]), float(p[1]), float(p[2]), 1.0)
        ren.WorldToDisplay()
        x, y, _ = ren.GetDisplayPoint()
        out.append((h - 1 - y, x))
    return np.asarray(out)


def test_still_has_fish_pixels_where_fish_project_and_background_elsewhere(run_file):
    """Requirement: a still of a known run has fish-coloured pixels where the fish project onto the image,
    and background elsewhere (prey and the predator)."""
    with Scene(run_file, size=(320, 180), camera="follow") as scene:
        img = scene.render(3).astype(int)
        scene.fish_actor.visibility = False
        bg = scene.render(3).astype(int)
        scene.fish_actor.visibility = True
        changed = np.abs(img - bg).sum(axis=2) > 24
        assert changed.any()
        rows, cols = np.nonzero(changed)
        near = np.zeros(changed.shape, bool)
        for sp in scene.view.species:
            bb = sp.backbone[3]
            for f in range(sp.count):
                mid = _project(scene, bb[f, [len(bb[f]) // 3]])[0]
                r, c = int(round(mid[0])), int(round(mid[1]))
                # fish pixels at the thick part of every fish (in frame)
                if 2 <= r < 178 and 2 <= c < 318:
                    assert changed[r - 2:r + 3, c - 2:c + 3].any(), f"{sp.name} {f} not drawn at {(r, c)}"
                # everything drawn lies near some fish's projected backbone
                px = _project(scene, bb[f])
                reach = np.linalg.norm(px[0] - px[-1]) * 0.6 + 3.0
                for q in px:
                    near |= (np.hypot(np.arange(180)[:, None] - q[0], np.arange(320)[None, :] - q[1]) < reach)
        assert near[rows, cols].all(), "pixels changed far from every fish"
        # the rest of the image is exactly the background
        assert (img[~near] == bg[~near]).all()


def test_fish_are_countershaded_and_predator_is_darker(run_file):
    """Requirement: per-fish colour with a darker back and a lighter belly; the predator drawn at its colour."""
    with Scene(run_file, size=(64, 36)) as scene:
        rgb = np.asarray(scene.mesh.point_data["rgb"], float)
        sp, tpl, offset, _ = scene._groups[0]
        V = tpl.n_vertices
        shade = np.tile(tpl.shade, sp.count)
        prey = rgb[offset:offset + sp.count * V]
        assert prey[shade > 0.9].mean() < prey[shade < -0.9].mean() - 60
        per_fish = prey.reshape(sp.count, V, 3)[:, tpl.shade == 0.0].mean(axis=1)
        assert np.ptp(per_fish.sum(axis=1)) > 10        # fish differ in colour
        psp, ptpl, poff, _ = scene._groups[1]
        assert psp.role == "predator"
        assert rgb[poff:poff + ptpl.n_vertices].mean() < prey.mean()


def test_obstacles_visible(run_file):
    """Requirement: obstacles are visible (an obstacle sphere in view covers its projected centre)."""
    with Scene(run_file, size=(320, 180), camera="fixed") as scene:
        img = scene.render(0).astype(int)
        scene.plotter.actors["obstacle0"].visibility = False
        bg = scene.render(0).astype(int)
        r, c = np.round(_project(scene, np.array([[2.0, 0.0, 0.6]]))[0]).astype(int)
        assert 0 <= r < 180 and 0 <= c < 320
        assert np.abs(img[r, c] - bg[r, c]).sum() > 24


def test_image_regression_against_reference(run_file):
    """Requirement: an image-regression test with a tolerance (mean |Δ| ≤ 4 levels, ≤ 2 % of pixels off by > 48)."""
    img = render_frame(run_file, frame=3, camera="follow", size=REF_SIZE)
    if os.environ.get("SCHOOL_UPDATE_REFERENCE") or not REFERENCE.exists():
        DATA.mkdir(exist_ok=True)
        iio.imwrite(REFERENCE, img)
        if not os.environ.get("SCHOOL_UPDATE_REFERENCE"):
            pytest.fail(f"wrote a missing reference image {REFERENCE}; commit it")
    ref = iio.imread(REFERENCE)[..., :3].astype(int)
    assert ref.shape == img.shape
    diff = np.abs(img.astype(int) - ref)
    assert diff.mean() <= 4.0
    assert (diff.max(axis=2) > 48).mean() <= 0.02


def test_movie_has_the_right_frame_count(run_file, tmp_path):
    """Requirement: a movie has the right frame count, read back with imageio (mp4 and GIF)."""
    res = render(run_file, tmp_path / "m.mp4", frames="0:5", size=(160, 96), progress=False)
    assert res.kind == "mp4" and res.frames == [0, 1, 2, 3, 4]
    reader = iio.get_reader(tmp_path / "m.mp4", format="FFMPEG")
    assert reader.count_frames() == 5
    assert reader.get_data(0).shape == (96, 160, 3)
    reader.close()
    render(run_file, tmp_path / "m.gif", frames="1:6:2", size=(64, 36), progress=False)
    assert len(iio.mimread(tmp_path / "m.gif")) == 3


def test_png_sequence_and_still(run_file, tmp_path):
    """Requirement: a PNG sequence (directory → frame_%04d.png, numbered by run frame) and one still (--frame K)."""
    assert main(["render", str(run_file), "-o", str(tmp_path / "seq") + "/", "--frames", "2:5", "--size", "64x36",
                 "--no-progress"]) == 0
    assert sorted(p.name for p in (tmp_path / "seq").iterdir()) == ["frame_0002.png", "frame_0003.png",
                                                                    "frame_0004.png"]
    assert main(["render", str(run_file), "-o", str(tmp_path / "s" / "f_%03d.png"), "--frames", ":2",
                 "--size", "64x36", "--no-progress"]) == 0
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == ["f_000.png", "f_001.png"]
    assert main(["render", str(run_file), "-o", str(tmp_path / "still.png"), "--frame", "-1", "--size", "80x48",
                 "--camera", "top", "--no-progress"]) == 0
    assert iio.imread(tmp_path / "still.png").shape[:2] == (48, 80)


def test_python_api_renders_one_frame_to_an_array(run_file):
    """Requirement: school.viz renders one frame to an array for notebooks, with every camera mode."""
    with Scene(run_file, size=(64, 36)) as scene:
        for mode in ("fixed", "follow", "orbit", "top"):
            scene.set_camera(mode)
            img = scene.render(1)
            assert img.shape == (36, 64, 3) and img.dtype == np.uint8


def test_player_interactions_off_screen(run_file):
    """Requirement: school play — space plays/pauses, + and − change speed, keys switch camera, the slider
    scrubs time; each interaction a plain method, checked off screen."""
    with Player(run_file, size=(64, 36), off_screen=True) as pl:
        assert pl.frame == 0 and not pl.playing
        assert pl.on_key("space") and pl.playing
        pl.tick(2.0 / 30.0 + 1e-6)
        assert pl.frame == 2
        pl.on_key("space")
        pl.tick(1.0)
        assert pl.frame == 2 and not pl.playing
        pl.on_key("plus")
        assert pl.speed == 2.0
        pl.on_key("minus")
        pl.on_key("minus")
        assert pl.speed == 0.5
        assert pl.scene.camera_mode == "follow"
        pl.on_key("c")
        assert pl.scene.camera_mode == "orbit"
        pl.on_key("4")
        assert pl.scene.camera_mode == "top"
        pl.on_slider(4.2)
        assert pl.frame == 4 and pl.scene.frame == 4
        pl.on_key("Left")
        assert pl.frame == 3
        pl.on_key("space")
        pl.tick(100.0)                                # runs to the end and stops there
        assert pl.frame == pl.n_frames - 1 and not pl.playing
        assert not pl.on_key("F12")
        assert pl.image().shape == (36, 64, 3)


def _cli_error(capsys, *args) -> str:
    rc = main(["render", *map(str, args), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and err.count("\n") == 1 and err.startswith("school: ")
    return err


def test_bad_input_gets_one_clear_error(run_file, tmp_path, capsys):
    """Requirement: a corrupt, truncated or foreign file, or an empty frame range, gets one clear error
    (exit 2) naming the file and the allowed values."""
    corrupt = tmp_path / "corrupt.h5"
    corrupt.write_bytes(os.urandom(4096))
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(run_file.read_bytes()[: run_file.stat().st_size // 3])
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["data"] = np.arange(10)
    out = tmp_path / "o.mp4"
    for bad in (corrupt, truncated, foreign, tmp_path / "missing.h5"):
        err = _cli_error(capsys, bad, "-o", out)
        assert str(bad) in err and "allowed" in err
    err = _cli_error(capsys, run_file, "-o", out, "--frames", "4:4")
    assert str(run_file) in err and "allowed: A:B with 0 <= A < B <= 6" in err
    assert "allowed: 0..5" in _cli_error(capsys, run_file, "-o", tmp_path / "x.png", "--frame", "6")
    assert "allowed" in _cli_error(capsys, run_file, "-o", out, "--frames", "a:b")
    assert "allowed" in _cli_error(capsys, run_file, "-o", out, "--size", "big")
    assert "allowed" in _cli_error(capsys, run_file, "-o", tmp_path / "x.avi")
    assert "--frame K" in _cli_error(capsys, run_file, "-o", tmp_path / "x.png")
    assert not out.exists()
    with pytest.raises(SchoolError):
        render_frame(foreign)


def test_play_without_a_display_is_one_clear_error(run_file, monkeypatch, capsys):
    """Requirement: `school play` fails cleanly (exit 2, one line pointing to `school render`) with no display."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    assert main(["play", str(run_file)]) == 2
    err = capsys.readouterr().err
    assert "needs a display" in err and "school render" in err and err.count("\n") == 1
