"""Issue 19 §1: `school play`, `school model` and `school drive` in real windows under Xvfb.

Each command runs as the installed `school` program in a subprocess with DISPLAY set, and is driven
the way a person would: xdotool focuses the window and sends real key presses, clicks and drags
(XTEST), and the window's pixels are read back from the X server after each interaction. With
``SCHOOL_WINDOW_STATE=1`` the window prints one JSON state line after each input (docs/interactive.md),
so each test knows what the input did beyond its pixels. Every process is bounded in time and killed
at the end of its test. Screenshots are kept under pytest's tmp directory (``windows/``).
"""

from __future__ import annotations

import json
import math
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from school.interactive.model import SLIDER_GAP, SLIDER_TOP, SLIDER_X, SLIDERS
from school.viz.synthetic import write_synthetic_run

SCHOOL = shutil.which("school", path=str(Path(sys.executable).parent)) or shutil.which("school")
WAIT = 30.0       # s: longest wait for one answer of a window (start-up included)
pytestmark = pytest.mark.skipif(SCHOOL is None, reason="the `school` console script is not installed "
                                                       "(pip install -e .)")


class App:
    """One `school` window in a subprocess: its state lines, its X window, real input and screenshots."""

    def __init__(self, display: str, args, title: str, cwd: Path, shots: Path):
        env = {**os.environ, "DISPLAY": display, "SCHOOL_WINDOW_STATE": "1", "NUMBA_NUM_THREADS": "1"}
        # this process's VTK, imported without a display, set an off-screen (EGL) default window for children
        for off in ("PYVISTA_OFF_SCREEN", "VTK_DEFAULT_OPENGL_WINDOW"):
            env.pop(off, None)
        self.display, self.title, self.shots = display, title, shots
        self.err = open(cwd / f"{title.replace(' ', '_')}.err", "w+")
        self.proc = subprocess.Popen([SCHOOL, *map(str, args)], cwd=cwd, env=env, stdout=subprocess.PIPE,
                                     stderr=self.err, text=True)
        self.lines: queue.Queue = queue.Queue()
        self.other: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.last = self.wait("shown")
        try:
            self.wid = int(self._xdotool("search", "--sync", "--name", f"^{title}").split()[0])
        except subprocess.TimeoutExpired:
            tree = subprocess.run(["xwininfo", "-root", "-tree"], env={**os.environ, "DISPLAY": display},
                                  capture_output=True, text=True)
            tree = tree.stdout + tree.stderr
            raise AssertionError(f"no window {title!r} on {display}: {tree}") from None
        from Xlib import display as xdisplay

        self.x = xdisplay.Display(display)
        self.win = self.x.create_resource_object("window", self.wid)

    def _read(self):
        for line in self.proc.stdout:
            if line.startswith("state "):
                self.lines.put(json.loads(line[6:]))
            else:
                self.other.append(line)
        self.lines.put(None)

    def _xdotool(self, *args) -> str:
        out = subprocess.run(["xdotool", *map(str, args)], env={**os.environ, "DISPLAY": self.display},
                             capture_output=True, text=True, timeout=WAIT, check=True)
        return out.stdout

    def wait(self, event: str | None = None, until=lambda s: True, timeout: float = WAIT) -> dict:
        """The next state line of ``event`` (any when None) for which ``until(state)`` holds."""
        end = time.monotonic() + timeout
        while True:
            try:
                s = self.lines.get(timeout=max(end - time.monotonic(), 0.01))
            except queue.Empty:
                s = "timeout"
            if s is None or s == "timeout":
                self.err.seek(0)
                raise AssertionError(f"{self.title}: no state {event!r} ({s or 'the window exited'}); last "
                                     f"{self.last}\n{self.err.read()[-2000:]}")
            self.last = s
            if (event is None or s["event"] == event) and until(s):
                return s

    def size(self) -> tuple[int, int]:
        g = self.win.get_geometry()
        return g.width, g.height

    def shot(self, label: str) -> np.ndarray:
        """The window's pixels as the X server holds them, (H, W, 3) uint8; saved as PNG."""
        from PIL import Image
        from Xlib import X

        w, h = self.size()
        raw = self.win.get_image(0, 0, w, h, X.ZPixmap, 0xFFFFFFFF)
        img = np.frombuffer(raw.data, np.uint8).reshape(h, w, 4)[..., 2::-1].copy()   # BGRX -> RGB
        Image.fromarray(img).save(self.shots / f"{label}.png", compress_level=1)
        assert img.reshape(-1, 3).std(axis=0).max() > 2.0, f"{label}: blank window (one flat colour)"
        return img

    def key(self, key: str) -> dict:
        """Press ``key`` (an X key name) in the window: its state line once the window has drawn it."""
        self._xdotool("windowfocus", "--sync", self.wid)
        self._xdotool("key", key)
        return self.wait(f"key {key}")

    def drag(self, points, button: int = 1) -> None:
        """Press at the first window pixel (x right, y down), move through the others, release."""
        (x, y), *rest = [(int(round(a)), int(round(b))) for a, b in points]
        args = ["mousemove", "--window", self.wid, x, y, "mousedown", button]
        for a, b in rest:
            args += ["mousemove", "--window", self.wid, a, b]
        self._xdotool(*args, "mouseup", button)

    def resize(self, w: int, h: int) -> dict:
        self._xdotool("windowsize", self.wid, w, h)
        return self.wait("resize", lambda s: s.get("size") == [w, h])

    def quit_key(self) -> int:
        """Press ``q``; returns the exit code."""
        self._xdotool("windowfocus", "--sync", self.wid)
        self._xdotool("key", "q")
        return self.proc.wait(WAIT)

    def close_window(self) -> int:
        """The window manager's close button: WM_DELETE_WINDOW; returns the exit code."""
        from Xlib import X, protocol

        proto, delete = self.x.intern_atom("WM_PROTOCOLS"), self.x.intern_atom("WM_DELETE_WINDOW")
        ev = protocol.event.ClientMessage(window=self.win, client_type=proto,
                                          data=(32, [delete, X.CurrentTime, 0, 0, 0]))
        self.win.send_event(ev, event_mask=X.NoEventMask)
        self.x.flush()
        return self.proc.wait(WAIT)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.err.close()
        if hasattr(self, "x"):
            self.x.close()


@pytest.fixture
def window(xvfb, tmp_path, tmp_path_factory):
    """``window(title, *args) -> App``: `school ARGS` in a real window; every window is killed after the test."""
    shots = tmp_path_factory.getbasetemp() / "windows"
    shots.mkdir(exist_ok=True)
    apps = []

    def start(title: str, *args) -> App:
        apps.append(None)
        app = apps[-1] = App(xvfb, args, title, tmp_path, shots)
        # side by side, not on top of one another: with no window manager every window opens at (0, 0),
        # and the pixels of a covered window are the cover's
        x = sum(a.size()[0] for a in apps[:-1])
        if x:
            app._xdotool("windowmove", "--sync", app.wid, x, 0)
        return app

    yield start
    for app in apps:
        if app is not None:
            app.stop()


def changed(a: np.ndarray, b: np.ndarray, box=None) -> float:
    """Share of pixels (inside ``box`` = rows, cols slices) that differ between two screenshots."""
    if box is not None:
        a, b = a[box], b[box]
    return float((np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 12).mean())


def has_text(img: np.ndarray, box) -> bool:
    """White text is drawn in ``box``: near-white pixels the underwater colours never reach."""
    return int((img[box].min(axis=2) > 200).sum()) > 30


HUD = (slice(0, 40), slice(0, 560))           # the status line, top left
HELP = (slice(-32, None), slice(0, 420))      # the help line, bottom left


def along(a: float, b: float, t: float, width: int) -> float:
    """Knob centre at share ``t`` of a slider drawn from pixel ``a`` to ``b`` in a window ``width`` wide.

    PyVista's modern style: end caps of 0.01 and a knob of 0.02 window widths, so the knob's centre
    runs from 0.02 widths after ``a`` to 0.02 before ``b``.
    """
    return a + 0.02 * width + t * (b - a - 0.04 * width)


def vtk_to_x(app: App, x: float, y: float) -> tuple[float, float]:
    """VTK display pixel (origin bottom left) → window pixel (origin top left)."""
    return x, app.size()[1] - 1 - y


def test_play_window_slider_keys_cameras_resize(window, tmp_path):
    """Requirement (issue 19 §1, play): the time slider moves the frame; space plays; + and - change the
    speed; each camera key changes the view; a resized window still draws; the close button quits."""
    run = write_synthetic_run(tmp_path / "run.h5", n_fish=12, frames=90, seed=4)
    app = window("school play run.h5", "play", run, "--size", "800x450")
    w, h = app.size()
    assert (w, h) == (800, 450)
    first = app.shot("play_start")
    assert has_text(first, HUD), "the status line is not drawn"
    # the slider: drag the knob from the start to the middle (slider at 10 % height, 10 %..90 % width)
    y = h * 0.9
    app.drag([(along(0.1 * w, 0.9 * w, t, w), y) for t in (0.0, 0.25, 0.5)])
    s = app.wait("slider", lambda s: s["frame"] > 20)
    assert abs(s["frame"] - 45) <= 12, s
    scrubbed = app.shot("play_slider")
    assert changed(first, scrubbed, (slice(40, int(0.8 * h)), slice(None))) > 0.01, "the frame did not change"
    # space plays: the frame advances by itself; space again pauses
    assert app.key("space")["playing"]
    frame = s["frame"]
    app.wait("tick", lambda s: s["frame"] >= frame + 5)
    assert not app.key("space")["playing"]
    played = app.shot("play_played")
    assert changed(scrubbed, played, (slice(40, int(0.8 * h)), slice(None))) > 0.01
    # + and - change the speed, and the status line says so
    assert app.key("plus")["speed"] == 2.0
    faster = app.shot("play_faster")
    assert changed(played, faster, HUD) > 0.0005   # "1x" became "2x"
    assert app.key("minus")["speed"] == 1.0 and app.key("minus")["speed"] == 0.5
    # each camera key changes the view
    prev = app.shot("play_camera_before")
    for key, mode in (("1", "fixed"), ("3", "orbit"), ("4", "top"), ("2", "follow"), ("c", "orbit")):
        assert app.key(key)["camera"] == mode
        img = app.shot(f"play_camera_{key}_{mode}")
        assert changed(prev, img, (slice(40, int(0.8 * h)), slice(None))) > 0.01, f"camera {mode}: same view"
        assert img[..., 0].mean() < img[..., 2].mean(), f"camera {mode}: not the underwater look (stereo?)"
        prev = img
    # a resized window draws at its new size, and still answers
    app.resize(640, 360)
    small = app.shot("play_resized")
    assert small.shape == (360, 640, 3) and has_text(small, HUD)
    assert app.key("End")["frame"] == 89
    assert app.close_window() == 0


def slider_row(app: App, i: int) -> float:
    return app.size()[1] * (1.0 - (SLIDER_TOP - i * SLIDER_GAP))


def slider_x(app: App, share: float) -> float:
    w = app.size()[0]
    return along(w * SLIDER_X[0], w * SLIDER_X[1], share, w)


def test_model_window_sliders_previews_save(window, tmp_path):
    """Requirement (issue 19 §1, model): at 1280x720 moving each slider changes the fish (its species value,
    the slider's title and the drawn fish); t and r preview a turn and a rapid start; s saves a species
    block that `school validate` accepts; the help line is visible."""
    out = tmp_path / "edited.toml"
    app = window("school model fish", "model", "-o", out, "--size", "1280x720")
    before = app.shot("model_start")
    assert has_text(before, HELP) and has_text(before, HUD)
    fish = (slice(60, 620), slice(0, 900))   # left of the slider column, between the text lines
    for i, sl in enumerate(SLIDERS):
        lo, hi = app.last["ranges"][sl.name]
        old = app.last["values"][sl.name]
        far = 0.0 if sl.name == "propulsion" else 0.1    # the propulsion slider snaps to a mode
        target = far if (old - lo) / (hi - lo) > 0.5 else 1.0 - far
        y = slider_row(app, i)
        app.drag([(slider_x(app, (old - lo) / (hi - lo)), y), (slider_x(app, 0.5), y), (slider_x(app, target), y)])
        # the drag's last state line: the value where the mouse let go (the drag moves it on the way)
        s = app.wait(f"slider {sl.name}", lambda s: abs((s["values"][sl.name] - lo) / (hi - lo) - target) < 0.12)
        assert s["values"][sl.name] != old
        after = app.shot(f"model_slider_{sl.name}")
        title = (slice(int(y + 8), int(y + 32)), slice(int(slider_x(app, 0.0)), int(slider_x(app, 1.0))))
        assert changed(before, after, title) > 0.01, f"{sl.name}: the slider's title did not change"
        assert changed(before, after, fish) > 0.002, f"{sl.name}: the fish did not change"
        before = after
    # the turn and rapid-start previews
    assert app.key("t")["preview"]["kind"] == "turn"
    s = app.wait("tick", lambda s: abs(s["preview"]["heading_change"]) > 20.0)
    turned = app.shot("model_turn_preview")
    assert has_text(turned, (slice(30, 48), slice(0, 560))), "the preview's line is not drawn"
    assert app.key("r")["preview"]["kind"] == "rapid_start"
    app.wait("tick", lambda s: s["mode"] != 0 or s["preview"]["done"])
    rapid = app.shot("model_rapid_start_preview")
    assert changed(turned, rapid, fish) > 0.002
    # save: the file is one `school validate` accepts, and the window says where it went
    s = app.key("s")
    assert s["saved"] == str(out) and out.exists()
    saved = app.shot("model_saved")
    assert changed(rapid, saved, (slice(0, 80), slice(0, 560))) > 0.002
    check = subprocess.run([SCHOOL, "validate", out], capture_output=True, text=True, timeout=WAIT)
    assert check.returncode == 0 and ": ok:" in check.stdout, check.stderr
    assert app.quit_key() == 0


def test_drive_window_click_keys_rapid_start_recording(window, tmp_path):
    """Requirement (issue 19 §1, drive): a click on the water turns the fish toward it; the arrow keys change
    speed and heading; space makes a rapid start; `school play` opened on the recording while it is still
    being written follows it; the window closed mid-run leaves a recording `school info` opens."""
    rec = tmp_path / "drive.h5"
    app = window("school drive", "drive", "--camera", "top", "--size", "800x450", "-o", rec)
    start = app.shot("drive_start")
    assert has_text(start, HELP) and has_text(start, HUD)
    # a click on the water, 150 px to the upper left of the fish on screen: the fish turns that way
    s = app.last
    fx, fy = s["pixel"]
    want = math.degrees(math.atan2(120.0, -150.0))          # screen direction of the click (VTK: y up)
    app.drag([vtk_to_x(app, fx - 150.0, fy + 120.0)])
    s = app.wait("click")
    assert abs(math.remainder(math.radians(s["screen_heading"] - want), 2 * math.pi)) > math.radians(60)
    s = app.wait("tick", lambda s: abs(math.degrees(math.remainder(math.radians(s["screen_heading"] - want),
                                                                      2 * math.pi))) < 12.0)
    turned = app.shot("drive_after_click")
    assert changed(start, turned, (slice(40, 400), slice(None))) > 0.002
    # the play window opened on the recording while it is written sees it grow
    player = window("school play drive.h5", "play", rec, "--size", "320x180")
    n0 = player.last["n_frames"]
    # the arrow keys: speed and heading targets
    v0 = s["target_speed"]
    assert app.key("Up")["target_speed"] == pytest.approx(v0 + 0.25)
    assert app.key("Down")["target_speed"] == pytest.approx(v0)
    y0 = s["target_yaw"]
    s = app.key("Left")
    assert math.remainder(s["target_yaw"] - y0 - math.pi / 4, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    h0 = s["screen_heading"]
    s = app.wait("tick", lambda s: math.degrees(math.remainder(math.radians(s["screen_heading"] - h0),
                                                                2 * math.pi)) > 35.0)
    left = app.shot("drive_after_left")
    s = app.key("Right")
    assert math.remainder(s["target_yaw"] - y0, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    # space: a rapid start
    app.key("space")
    app.wait("tick", lambda s: "rapid_start" in s["events"])
    rapid = app.shot("drive_rapid_start")
    assert changed(left, rapid, (slice(40, 400), slice(None))) > 0.002
    grown = player.wait("tick", lambda s: s["n_frames"] > n0 + 10)
    assert grown["n_frames"] > n0
    # the window's close button mid-run: the recording is closed cleanly and reads with `school info`
    assert app.close_window() == 0
    info = subprocess.run([SCHOOL, "info", rec], capture_output=True, text=True, timeout=WAIT)
    assert info.returncode == 0, info.stderr
    assert "closed cleanly: yes" in info.stdout and "rapid_start 1" in info.stdout, info.stdout
    assert player.close_window() == 0
