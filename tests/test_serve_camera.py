"""Issue 17 §3: `school serve RUN.h5 --camera NAME` plays the run from one of its named cameras, as
`school render --camera NAME` draws it; an unknown name is refused in the one line render gives."""

from __future__ import annotations

import importlib.util
import os
import subprocess

import numpy as np
import pytest
from test_web import SCHOOL, Server

ENV = {**{k: v for k, v in os.environ.items() if k != "DISPLAY"}, "NUMBA_NUM_THREADS": "1"}

CONFIG = """
[simulation]
duration = 0.5
dt = 0.01
frame_rate = 10.0
seed = 1

[[species]]
name = "fish"
body = "point"
count = 4
length = 0.3
[species.initial]
layout = "line"
center = [0, 0, 0]
spacing = 0.5
heading = [1, 0, 0]
speed = 0.5

[[camera]]
name = "side"
kind = "fixed"
position = [0, -6, 1]
target = [0, 0, 0]
"""


pytestmark = pytest.mark.skipif(SCHOOL is None or importlib.util.find_spec("trame_vtk") is None,
                                reason="needs the `school` console script and trame (pip install -e \".[web]\")")


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("serve_camera")
    (d / "c.toml").write_text(CONFIG, encoding="utf-8")
    subprocess.run([SCHOOL, "run", "c.toml", "-o", "r.h5", "--no-progress"], cwd=d, env=ENV, check=True,
                   capture_output=True, timeout=120)
    return d / "r.h5"


def test_serve_takes_a_named_camera_and_refuses_an_unknown_one_as_render_does(run_file):
    """`--camera side` (a [[camera]] of the run) serves playback from it; `--camera nope` exits 2 before
    serving, with render's own single line naming the modes and the run's cameras; the page's view
    stands where the named camera does."""
    srv = Server([run_file, "--camera", "side"], run_file.parent)   # test_web's: waits until it listens
    try:
        line = srv.out[0]
    finally:
        srv.stop()
    assert line.startswith(f"school serve: playback of {run_file} (camera side) at http://127.0.0.1:"), line

    def refused(*cmd):
        r = subprocess.run([SCHOOL, *cmd], cwd=run_file.parent, env=ENV, capture_output=True, text=True, timeout=120)
        return r.returncode, r.stderr

    code, err = refused("serve", str(run_file), "--camera", "nope", "--port", "0")
    code_r, err_r = refused("render", str(run_file), "-o", str(run_file.parent / "x.png"), "--frame", "0",
                            "--camera", "nope")
    assert code == code_r == 2 and err == err_r and len(err.splitlines()) == 1, (err, err_r)
    assert "camera 'nope' is unknown" in err and "side" in err

    from school import web
    from school.viz.camera import make_shot

    page = web.run_page(run_file, size=(320, 180), camera=make_shot("side"))
    with page.session:
        cam = page.session.scene.plotter.camera
        assert np.allclose(cam.position, [0, -6, 1]) and np.allclose(cam.focal_point, [0, 0, 0])
