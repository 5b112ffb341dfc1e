"""Issue 19 §2: `school serve` (playback, --model, --drive) in a real headless Chromium.

Each test starts the installed `school serve ... --port 0` with no display (the server draws off
screen), reads the address it prints, and drives the page with Playwright over the system chromium:
mouse clicks on the page's controls and on the 3D view, and screenshots of the view. Servers are
bounded in time and stopped at the end of each test; only 127.0.0.1 is used. Screenshots are kept
under pytest's tmp directory (``web/``).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

SCHOOL = shutil.which("school", path=str(Path(sys.executable).parent)) or shutil.which("school")
CHROMIUM = next((shutil.which(b) for b in ("chromium", "chromium-browser") if shutil.which(b)), None)
SIZE = (480, 270)
START = 90.0     # s: longest wait for a server to print its address
WAIT = 30.0      # s: longest wait for the page to show what an input did


def _missing() -> str | None:
    if SCHOOL is None:
        return "the `school` console script is not installed (pip install -e .)"
    if CHROMIUM is None:
        return "the web-page tests need chromium (apt-get install chromium; .ci/run installs it)"
    for module, extra in (("playwright", "dev"), ("trame", "web"), ("trame_vtk", "web")):
        try:
            __import__(module)
        except ImportError:
            return f"the web-page tests need {module} (pip install -e \".[{extra}]\")"
    return None


pytestmark = pytest.mark.skipif(_missing() is not None, reason=_missing() or "")


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    pw = sync_playwright().start()
    b = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-dev-shm-usage"])
    try:
        yield b
    finally:
        b.close()
        pw.stop()


class Server:
    """`school serve ARGS --port 0` in a subprocess; ``url`` once it listens."""

    def __init__(self, args, cwd: Path):
        env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
        env.pop("DISPLAY", None)          # a server with no display: off-screen drawing only
        self.log = open(cwd / "serve.log", "w+")
        size = "x".join(map(str, SIZE))
        self.proc = subprocess.Popen([SCHOOL, "serve", *map(str, args), "--port", "0", "--size", size], cwd=cwd,
                                     env=env, stdout=subprocess.PIPE, stderr=self.log, text=True)
        self.out: list[str] = []
        found = threading.Event()

        def read():
            for line in self.proc.stdout:
                self.out.append(line)
                if " at http://127.0.0.1:" in line:
                    found.set()

        threading.Thread(target=read, daemon=True).start()
        if not found.wait(START):
            self.log.seek(0)
            err = self.log.read()[-2000:]  # read before stop() closes the log
            self.stop()
            raise AssertionError(f"school serve did not start within {START:g} s: {''.join(self.out)}{err}")
        self.url = re.search(r"http://127\.0\.0\.1:\d+/", "".join(self.out)).group(0)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()
        return self.proc.returncode


@pytest.fixture
def serve(tmp_path):
    servers = []

    def start(*args) -> Server:
        servers.append(Server(args, tmp_path))
        return servers[-1]

    yield start
    for s in servers:
        s.stop()


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    return tmp_path_factory.mktemp("web")


def open_page(browser, url: str):
    page = browser.new_page(viewport={"width": 1000, "height": 1100}, device_scale_factor=1)
    page.goto(url)
    page.wait_for_selector("#view canvas", timeout=WAIT * 1000)
    return page


def view(page, shots: Path, label: str) -> np.ndarray:
    """Screenshot of the 3D view, (H, W, 3) uint8, saved as PNG."""
    import io

    from PIL import Image

    png = page.locator("#view canvas").screenshot()
    (shots / f"{label}.png").write_bytes(png)
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    return img


def settle(page, shots, label, before=None, until=lambda img: True, share: float = 0.002) -> np.ndarray:
    """The view once it is drawn, differs from ``before`` (when given) and satisfies ``until``."""
    end = time.monotonic() + WAIT
    while True:
        img = view(page, shots, label)
        drawn = img.reshape(-1, 3).std(axis=0).max() > 2.0    # not one flat colour (the page before an image)
        new = before is None or diff(img, before) > share
        if drawn and new and until(img):
            return img
        assert time.monotonic() < end, f"{label}: the view never showed it (drawn {drawn}, new {new}, " \
                                       f"changed {0.0 if before is None else diff(img, before):.4f})"
        time.sleep(0.3)


def diff(a: np.ndarray, b: np.ndarray, box=(slice(24, None), slice(None))) -> float:
    """Share of view pixels (below the status line drawn in the image) that differ between two shots."""
    if a.shape != b.shape:
        return 1.0
    return float((np.abs(a[box].astype(int) - b[box].astype(int)).max(axis=2) > 12).mean())


def status(page) -> str:
    return page.inner_text("#status")


def wait_status(page, pattern: str) -> re.Match:
    end = time.monotonic() + WAIT
    while True:
        m = re.search(pattern, status(page))
        if m:
            return m
        assert time.monotonic() < end, f"status {status(page)!r} never matched {pattern!r}"
        time.sleep(0.2)


def click_range(page, selector: str, share: float) -> None:
    """A person's click on a range input at ``share`` of its width."""
    box = page.locator(selector).bounding_box()
    page.mouse.click(box["x"] + share * box["width"], box["y"] + box["height"] / 2)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """A short recorded drive of configs/drive.toml: a real run file with observables."""
    from school.interactive import Driver
    from tests.conftest import REPO

    path = tmp_path_factory.mktemp("webrun") / "lead.h5"
    with Driver(REPO / "configs" / "drive.toml", off_screen=True, size=(64, 36), record=path) as d:
        d.turn_left()
        d.advance(1.5)
    return path


def test_serve_playback_shows_fish_slider_play_speed_cameras(recorded, browser, serve, shots):
    """Requirement (issue 19 §2): `school serve RUN.h5` serves playback on 127.0.0.1: the page shows the fish
    (a screenshot not blank, fish-coloured pixels where the run's fish project), moving the time slider changes
    the image, play / pause, speed and cameras answer, and the observables are plotted with a time marker."""
    from school.viz import Player

    # where the run's fish project at frame 0: the same scene drawn here, with and without the fish
    with Player(recorded, size=SIZE, off_screen=True) as p:
        fish = p.image().astype(int)
        p.scene.fish_actor.SetVisibility(False)
        bare = p.scene.render().astype(int)
    mask = np.abs(fish - bare).max(axis=2) > 40
    mask[:24] = False                       # the status line drawn in the image
    water = ~mask
    water[:24] = False
    assert mask.mean() > 0.002

    def fish_where_they_project(img):
        got = img.astype(int)
        closer = np.abs(got - fish).sum(axis=2)[mask] < np.abs(got - bare).sum(axis=2)[mask]
        return closer.mean() > 0.8 and np.median(np.abs(got - bare).sum(axis=2)[water]) < 30

    srv = serve(recorded)
    page = open_page(browser, srv.url)
    first = settle(page, shots, "play_start", until=fish_where_they_project)
    # the observables and the marker at the current time
    assert page.locator("#plot img").count() == 1
    left0 = page.locator("#marker").bounding_box()["x"]
    # the time slider
    click_range(page, "#time", 0.75)
    m = wait_status(page, r"frame ([1-9]\d*)/(\d+)")
    k, last = int(m.group(1)), int(m.group(2))
    assert abs(k - 0.75 * last) <= 0.1 * last + 1, status(page)
    scrubbed = settle(page, shots, "play_slider", before=first)
    assert page.locator("#marker").bounding_box()["x"] > left0 + 0.5 * page.locator("#plot").bounding_box()["width"]
    # speed, play / pause
    page.click("#faster")
    wait_status(page, r"2x paused")
    page.click("#play")
    wait_status(page, r"playing|frame \d+/\d+ +2x paused")
    page.click("#slower")
    page.click("#slower")
    wait_status(page, r"0\.5x")
    # each camera
    prev = settle(page, shots, "play_camera_before")
    for mode in ("top", "fixed", "orbit", "follow"):
        page.click(f"#camera-{mode}")
        wait_status(page, f"camera {mode}")
        prev = settle(page, shots, f"play_camera_{mode}", before=prev)
    assert diff(scrubbed, prev) > 0.0
    page.close()
    assert srv.stop() in (0, -15)


def test_serve_model_slider_changes_the_fish(browser, serve, tmp_path, shots):
    """Requirement (issue 19 §2): in `school serve --model`, a slider changes the fish; the previews, pause and
    save buttons work as in the window."""
    out = tmp_path / "edited.toml"
    srv = serve("--model", "-o", out)
    page = open_page(browser, srv.url)
    settle(page, shots, "model_start")
    page.click("#pause")
    wait_status(page, "PAUSED")
    still = settle(page, shots, "model_paused")
    time.sleep(0.5)
    assert diff(view(page, shots, "model_paused_again"), still) < 0.001, "a paused fish still moves"
    before = page.inner_text("#label-width_scale")
    click_range(page, "#slider-width_scale", 0.9)
    wait_status(page, r"width x(2\.[2-9]|3)")      # 90 % of the 0.3..3 range
    assert page.inner_text("#label-width_scale") != before
    settle(page, shots, "model_wider", before=still)
    page.click("#pause")
    page.click("#turn")
    wait_status(page, r"turn to the (left|right): heading change")
    page.click("#save")
    wait_status(page, f"saved {re.escape(str(out))}")
    check = subprocess.run([SCHOOL, "validate", out], capture_output=True, text=True, timeout=WAIT)
    assert check.returncode == 0, check.stderr
    page.close()


HEADING = r"heading +([\d.]+) deg \(target +([\d.]+)\)"


def angle(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def test_serve_drive_click_steers_and_records(browser, serve, tmp_path, shots):
    """Requirement (issue 19 §2): in `school serve --drive`, a click on the view steers the fish toward it;
    the session is recorded with -o, and stopping the server closes the recording cleanly."""
    rec = tmp_path / "drive.h5"
    srv = serve("--drive", "--camera", "top", "-o", rec)
    page = open_page(browser, srv.url)
    start = settle(page, shots, "drive_start")
    m = wait_status(page, HEADING)
    target0 = float(m.group(2))
    # a click on the water far to the left of the fish (the top camera looks down, screen up = +y)
    box = page.locator("#view").bounding_box()
    page.mouse.click(box["x"] + 0.08 * box["width"], box["y"] + 0.5 * box["height"])
    m = wait_status(page, HEADING)
    end = time.monotonic() + WAIT
    while angle(float(m.group(2)), target0) < 60.0:
        assert time.monotonic() < end, f"the click did not set a new target: {status(page)!r}"
        time.sleep(0.2)
        m = wait_status(page, HEADING)
    target = float(m.group(2))
    while angle(float(m.group(1)), target) > 15.0:
        assert time.monotonic() < end, f"the fish did not turn toward the click: {status(page)!r}"
        time.sleep(0.3)
        m = wait_status(page, HEADING)
    settle(page, shots, "drive_steered", before=start)
    page.click("#rapid")
    page.close()
    assert srv.stop() in (0, -15)
    info = subprocess.run([SCHOOL, "info", rec], capture_output=True, text=True, timeout=WAIT)
    assert info.returncode == 0 and "closed cleanly: yes" in info.stdout, info.stdout + info.stderr
