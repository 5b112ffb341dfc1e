"""Issue 6: the modelling mode (`school model`) and the animation mode (`school drive`), off screen.

Every interaction is a plain method; each test takes a screenshot after each interaction and checks
that it is not blank (the fish is drawn: hiding it changes the image). Screenshots are kept under
pytest's tmp directory (``shots/``), so ``pytest --basetemp=DIR`` leaves them to look at.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from school.cli import main
from school.config import load_config
from school.errors import SchoolError
from school.interactive import Driver, Modeller
from school.interactive.model import SLIDERS, load_species

REPO = Path(__file__).resolve().parents[1]  # not "from tests.conftest": sleap-io (via movement) installs a top-level "tests"

SIZE = (320, 200)
STEPS_BEFORE = 300   # 0.6 s of swimming before an edit
STEPS_AFTER = 40     # 0.08 s after it: long enough for the wave to show the edit
SAMPLES = (1, 5, 20, 40)   # steps after the edit at which the two drawn fish are compared


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    return tmp_path_factory.mktemp("shots")


def snap(obj, shots, label: str) -> np.ndarray:
    """Screenshot after an interaction: saved as PNG, and neither blank nor missing the fish."""
    from PIL import Image

    img = obj.image()
    Image.fromarray(img).save(shots / f"{label}.png")
    assert img.std() > 2.0, f"{label}: blank image"
    actor = obj.scene.fish_actor
    actor.SetVisibility(False)
    bare = obj.scene.render()
    actor.SetVisibility(True)
    changed = np.abs(img.astype(int) - bare.astype(int)).max(axis=2) > 12
    assert changed.mean() > 0.002, f"{label}: the fish is not visible ({changed.mean():.4%} of pixels)"
    return img


def joint_angles(m: Modeller) -> np.ndarray:
    """|Δθ| (deg) between adjacent segments of the displayed backbone."""
    bb = m.view.species[0].backbone[0, 0, :, :2]
    seg = np.diff(bb, axis=0)
    ang = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    return np.degrees(np.abs(np.diff(ang)))


def assert_flexible(m: Modeller, label: str) -> None:
    worst = joint_angles(m).max()
    assert worst <= m.species.flexibility + 1e-6, f"{label}: joint bend {worst:.3f}° > limit {m.species.flexibility}°"


def fresh(**kw) -> Modeller:
    return Modeller(off_screen=True, size=SIZE, **kw)


# A new value for every slider, away from the default.
NEW = {"propulsion": "anguilliform", "amplitude": 0.14, "wavelength": 0.6, "frequency": 6.0, "flexibility": 4.0,
       "length": 0.5, "width_scale": 1.8, "depth_scale": 0.6, "turn_bend": 220.0, "rapid_bend": 330.0}
PREVIEW = {"turn_bend": "preview_turn", "rapid_bend": "preview_rapid_start"}


def test_every_slider_has_a_case():
    """Requirement: sliders cover propulsion mode, amplitude, wavelength, frequency, flexibility, length,
    width and depth scale, and the turn and rapid-start maximum bends (each checked below)."""
    assert set(NEW) == {s.name for s in SLIDERS}


@pytest.mark.parametrize("name", list(NEW))
def test_slider_changes_parameter_and_shape(name, shots):
    """Requirement: setting each slider changes the species parameter and the displayed shape, and the
    flexibility limit still holds after the change. The reference is an identical fish that was not edited
    (same steps, same previews), so an edit without effect on the drawn fish fails."""
    ref, m = fresh(), fresh()
    with ref, m:
        for x in (ref, m):
            x.step(STEPS_BEFORE)
            if name in PREVIEW:   # the bend shows during its manoeuvre: start one in both fish
                getattr(x, PREVIEW[name])(side=1)
                x.step(25)
        before = m.value(name)
        m.set(name, NEW[name])
        assert_flexible(m, f"{name} right after the edit")
        snap(m, shots, f"model_{name}")
        after = m.value(name)
        assert after != before
        if name == "propulsion":
            assert m.species.propulsion == NEW[name]
        else:
            assert after == pytest.approx(NEW[name])
        moved = []   # largest distance between the two drawn fish, at a few instants after the edit
        for k in range(1, STEPS_AFTER + 1):
            m.step(1)
            ref.step(1)
            assert_flexible(m, f"{name} while swimming after the edit")
            if k in SAMPLES:
                m.image()
                ref.image()
                moved.append(np.abs(np.asarray(m.scene.mesh.points) - np.asarray(ref.scene.mesh.points)).max())
        L = ref.species.length
        assert max(moved) > 0.01 * L, f"{name}: the drawn fish moved only {max(moved):.2e} m"


def test_flexibility_limit_binds_and_holds(shots):
    """Requirement: the flexibility limit holds after any slider change — a tight limit with a large
    amplitude and a full rapid start clamps the joints to the limit (it binds, and is never exceeded)."""
    with fresh() as m:
        m.set("amplitude", 0.25)
        m.set("wavelength", 0.5)
        m.set("flexibility", 5.0)
        m.step(200)
        snap(m, shots, "model_tight_flexibility")
        worst = []
        m.preview_rapid_start(side=-1)
        for _ in range(150):
            m.step(1)
            assert_flexible(m, "rapid start under a 5° limit")
            worst.append(joint_angles(m).max())
        snap(m, shots, "model_tight_rapid_start")
        assert max(worst) > 0.95 * 5.0   # the limit is what shapes the bend
        for name in ("flexibility", "amplitude", "length", "rapid_bend"):
            m.set(name, {"flexibility": 3.0, "amplitude": 0.3, "length": 1.2, "rapid_bend": 400.0}[name])
            assert_flexible(m, f"after {name}")
            m.step(20)
            assert_flexible(m, f"20 steps after {name}")


def test_previews_bend_and_turn_the_fish(shots):
    """Requirement: the turn and rapid-start keys preview their manoeuvres (the body bends by far more than
    in steady swimming, and the fish's heading really changes), each with a screenshot."""
    with fresh() as m:
        m.step(STEPS_BEFORE)
        steady = joint_angles(m).sum()
        assert m.on_key("t")
        m.step(60)
        snap(m, shots, "model_turn_preview")
        assert joint_angles(m).sum() > 2 * steady
        m.step(1500)
        assert m.last_preview["kind"] == "turn" and m.last_preview["heading_change"] > 30.0
        assert m.on_key("r")
        m.step(40)
        snap(m, shots, "model_rapid_start_preview")
        assert m.last_preview["kind"] == "rapid_start" and m.group.mode[0] != 0
        m.on_key("space")
        assert m.paused
        m.tick(1.0)
        m.on_key("v")
        assert m.scene.camera_mode == "top"
        snap(m, shots, "model_top_view")


def test_save_reload_validate_and_run(tmp_path, shots):
    """Requirement: save, then reload, gives the same parameters, and `school validate` accepts the saved
    file — both into the config it came from (other tables kept) and into a new file; `school run` runs it."""
    cfg = tmp_path / "single_fish.toml"
    shutil.copy(REPO / "configs" / "single_fish.toml", cfg)
    with Modeller.from_config(cfg, species="mackerel", off_screen=True, size=SIZE) as m:
        for name, value in (("propulsion", "subcarangiform"), ("amplitude", 0.09), ("frequency", 4.5),
                            ("width_scale", 1.3), ("turn_bend", 150.0), ("rapid_bend", 100.0)):
            m.set(name, value)
        snap(m, shots, "model_before_save")
        assert m.on_key("s")
        snap(m, shots, "model_after_save")
        edited = m.species.model_dump()
        new = m.save(tmp_path / "new" / "mackerel.toml")
    assert cfg.with_name(cfg.name + ".bak").exists()
    for path in (cfg, new):
        back, _, _ = load_species(path, "mackerel")
        assert back.model_dump() == edited, path
        assert main(["validate", str(path)]) == 0
    assert len(load_config(cfg).script) == 3   # the config's script survived the save
    assert "[[species]]" in new.read_text()
    from school.runner import run

    summary = run(new, tmp_path / "saved.h5", progress=False, stop_at=0.1)
    assert summary.frames > 1


def test_model_errors_name_key_and_allowed(tmp_path):
    """Requirement: bad input is one clear SchoolError naming the file, the key and the allowed values."""
    cfg = REPO / "configs" / "single_fish.toml"
    with pytest.raises(SchoolError, match=r"single_fish.toml: --species: no species 'tuna' \(allowed: mackerel\)"):
        load_species(cfg, "tuna")
    with Modeller.from_config(cfg, off_screen=True, size=SIZE) as m:
        with pytest.raises(SchoolError, match=r"single_fish.toml: gait.amplitude: 0.9 is out of range \(allowed: "):
            m.set("amplitude", 0.9)
        with pytest.raises(SchoolError, match=r"propulsion: 'swimmy' is not a mode \(allowed: anguilliform"):
            m.set("propulsion", "swimmy")
        with pytest.raises(SchoolError, match=r"no slider 'fins' \(allowed: propulsion, "):
            m.set("fins", 1.0)


def test_click_left_turns_heading_within_3s(shots):
    """Requirement: a click to the left of the fish turns its heading to within ±10° of the clicked
    direction within 3 s of simulated time (the click is a display pixel, picked on the water plane)."""
    with Driver(off_screen=True, size=SIZE) as d:
        d.advance(1.0)
        snap(d, shots, "drive_cruising")
        left = d.yaw + math.pi / 2
        point = d.position + 1.5 * np.array([math.cos(left), math.sin(left), 0.0])
        want = math.atan2(point[1] - d.position[1], point[0] - d.position[0])
        got = d.click(*d.to_pixel(point))
        assert got is not None and abs(math.remainder(got - want, 2 * math.pi)) < math.radians(1.0)
        snap(d, shots, "drive_click_left")
        t0, errors = d.time, []
        while d.time < t0 + 3.0 - 1e-9:
            d.advance(0.1)
            errors.append(abs(math.degrees(math.remainder(d.yaw - want, 2 * math.pi))))
        snap(d, shots, "drive_after_3s")
        assert errors[-1] <= 10.0, f"heading error after 3 s: {errors[-1]:.1f}° (path: {np.round(errors, 1)})"
        assert errors[0] > 30.0   # it did have to turn


def test_keys_speed_turn_camera(shots):
    """Requirement: keys speed up and down, turn left and right, and switch the camera; the camera follows."""
    with Driver(off_screen=True, size=SIZE) as d:
        v0, y0 = d.target_speed, d.target_yaw
        assert d.on_key("Up") and d.target_speed == pytest.approx(v0 + 0.25)
        snap(d, shots, "drive_key_up")
        assert d.on_key("Down") and d.on_key("Down") and d.target_speed == pytest.approx(v0 - 0.25)
        snap(d, shots, "drive_key_down")
        assert d.on_key("Left") and d.target_yaw == pytest.approx(y0 + math.pi / 4)
        snap(d, shots, "drive_key_left")
        assert d.on_key("Right") and d.on_key("Right") and d.target_yaw == pytest.approx(y0 - math.pi / 4)
        snap(d, shots, "drive_key_right")
        d.advance(2.0)
        focal = np.asarray(d.scene.plotter.camera.focal_point)
        assert np.linalg.norm(focal[:2] - d.position[:2]) < 0.5 * d.length   # the camera is on the fish
        mode = d.scene.camera_mode
        assert d.on_key("c") and d.scene.camera_mode != mode
        snap(d, shots, "drive_key_camera")
        assert not d.on_key("F12")


def test_rapid_start_key_recording_info_render(tmp_path, shots, capsys):
    """Requirement: the rapid-start key produces a rapid-start event; a session recorded with -o opens with
    `school info` and renders with `school render`."""
    run = tmp_path / "drive.h5"
    with Driver(off_screen=True, size=SIZE, record=run) as d:
        d.advance(0.5)
        d.click_world(d.position + np.array([-0.5, 1.0, 0.0]))
        d.advance(0.5)
        assert d.on_key("space")
        d.advance(0.3)
        snap(d, shots, "drive_rapid_start")
        assert [k for _, k in d.events].count("rapid_start") == 1
        t_end = d.time
    capsys.readouterr()
    assert main(["info", str(run)]) == 0
    out = capsys.readouterr().out
    assert "closed cleanly: yes" in out and "rapid_start 1" in out and f"last frame t = {t_end:g} s" in out
    still = tmp_path / "last.png"
    assert main(["render", str(run), "-o", str(still), "--frame", "-1", "--size", "160x90", "--no-progress"]) == 0
    from PIL import Image

    img = np.asarray(Image.open(still))
    assert img.shape[:2] == (90, 160) and img.std() > 2.0


def test_drive_school_from_config(shots):
    """Requirement: the config's school swims with the driven fish (configs/drive.toml): every fish moves,
    the driven one goes where it is steered."""
    with Driver(REPO / "configs" / "drive.toml", off_screen=True, size=SIZE) as d:
        start = np.concatenate([g.position for g in d.world.groups])
        d.turn_left()
        d.advance(1.5)
        snap(d, shots, "drive_school")
        moved = np.linalg.norm(np.concatenate([g.position for g in d.world.groups]) - start, axis=1)
        assert moved.min() > 0.1 and d.group.n > 1


def test_cli_needs_display_and_rejects_bad_input(monkeypatch, capsys):
    """Requirement: both commands are registered; without a display, and for bad options, each stops with
    one clear message (exit 2) instead of a traceback."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    for cmd in (["model"], ["drive"], ["model", str(REPO / "configs" / "single_fish.toml")]):
        assert main(cmd) == 2
        assert "needs a display" in capsys.readouterr().err
    with pytest.raises(SchoolError, match=r"--fish: species 'fish' has no fish 3 \(allowed: 0..0\)"):
        Driver(off_screen=True, size=SIZE, fish=3)


def test_serve_cli_rejects_bad_input(capsys):
    """Requirement (issue 19 §2): `school serve` is registered; a missing RUN.h5, a mode-only option without
    its mode, and a bad port each stop with one clear message (exit 2) before anything is served."""
    pytest.importorskip("trame")
    for argv, msg in ((["serve"], "RUN.h5 is missing (allowed: school serve RUN.h5"),
                      (["serve", "x.h5", "--species", "fish"], "--species: only with --model or --drive"),
                      (["serve", "x.h5", "--port", "70000"], "--port 70000 is out of range (allowed: 0..65535)"),
                      (["serve", "--model", "--size", "3x3"], "--size 3x3 is out of range")):
        assert main(argv) == 2
        assert msg in capsys.readouterr().err
    with pytest.raises(SystemExit):   # the two modes exclude each other
        main(["serve", "--model", "--drive"])
