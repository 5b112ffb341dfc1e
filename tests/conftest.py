"""Shared fixtures: small, generic helpers for tests that write configs or run the `school` command."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
import tomli_w

REPO = Path(__file__).resolve().parents[1]


def _is_scenario(path: Path) -> bool:
    """Scenario files have [[species]]; configs/ also holds other kinds (sweep files)."""
    import tomllib

    return "species" in tomllib.loads(path.read_text(encoding="utf-8"))


CONFIGS = sorted(p for p in (REPO / "configs").glob("*.toml") if _is_scenario(p))


def _thread_policy():
    """school/threads.py on its own: importing the package starts numba, and fixes its pool size."""
    spec = importlib.util.spec_from_file_location("_school_thread_policy", REPO / "school" / "threads.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# numba caches compiled kernels here, so subprocesses load instead of compiling
os.environ.setdefault("NUMBA_CACHE_DIR", str(REPO / ".numba_cache"))
# under pytest-xdist, share the cores between the workers: two workers of two numba threads each
# on two cores oversubscribe them, and numba's parallel kernels then wait on one another
if "PYTEST_XDIST_WORKER_COUNT" in os.environ:
    os.environ.setdefault("NUMBA_NUM_THREADS", str(_thread_policy().share(int(os.environ["PYTEST_XDIST_WORKER_COUNT"]))))

from school.threads import using  # noqa: E402 - numba starts here, after its pool size is set

# tests that import `tests.conftest` get this module: pytest-xdist's workers cannot import the
# `tests` directory as a package, and a second copy would run this file again
sys.modules.setdefault("tests.conftest", sys.modules[__name__])


@pytest.fixture
def write_toml(tmp_path):
    """``write_toml(data, name="cfg.toml") -> Path``: a dict written as a TOML file under tmp_path."""

    def write(data: dict, name: str = "cfg.toml") -> Path:
        path = tmp_path / name
        path.write_text(tomli_w.dumps(data), encoding="utf-8")
        return path

    return write


def numba_threads(n: int = 1):
    """Run numba's parallel kernels on ``n`` threads inside the block (:func:`school.threads.using`).

    For runs of a few fish: thread start-up then dominates each kernel call,
    and on a busy machine one thread is many times faster.
    """
    return using(n)


@pytest.fixture(scope="module")
def one_numba_thread():
    """Small runs of a whole module on one numba thread (:func:`numba_threads`): request it with
    ``pytestmark = pytest.mark.usefixtures("one_numba_thread")``."""
    with numba_threads(1):
        yield


@pytest.fixture
def school_cli():
    """``school_cli(*args, threads=1, **popen_kw)``: the `school` command as a subprocess (Popen),
    stdout/stderr piped, numba on ``threads`` threads."""

    def start(*args, threads: int = 1, **kw) -> subprocess.Popen:
        code = "import sys; from school.cli import main; sys.exit(main())"
        kw.setdefault("env", {**os.environ, "NUMBA_NUM_THREADS": str(threads)})
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.PIPE)
        kw.setdefault("text", True)
        return subprocess.Popen([sys.executable, "-c", code, *map(str, args)], **kw)

    return start


def small_scenario(duration: float = 2.0, count: int = 4) -> dict:
    """A small valid scenario dict: ``count`` mackerel abreast, cruising, then a turn and a rapid start."""
    return {
        "simulation": {"duration": duration, "dt": 0.002, "frame_rate": 30.0, "seed": 5,
                       "checkpoint_interval": 0.25},
        "species": [{"name": "mackerel", "count": count, "length": 0.3, "length_jitter": 0.05,
                     "initial": {"layout": "line", "spacing": 0.5, "heading": [1, 0, 0], "speed": 0.3}}],
        "script": [
            {"time": 0.0, "species": "mackerel", "command": "steady", "frequency": 4.0},
            {"time": 0.4 * duration, "species": "mackerel", "fish": [0], "command": "turn", "angle": 60.0},
            {"time": 0.6 * duration, "species": "mackerel", "fish": [count - 1], "command": "rapid_start",
             "angle": -120.0},
        ],
    }


@pytest.fixture
def small_config():
    """``small_config(duration=2.0, count=4) -> dict``: see :func:`small_scenario`."""
    return small_scenario


@pytest.fixture(scope="session")
def xvfb():
    """A virtual X server for real windows: yields its DISPLAY (``:N``) and stops it after the session.

    Skips, saying which is missing, without the Xvfb and xdotool binaries or python-xlib (screenshots).
    """
    import shutil

    missing = [b for b in ("Xvfb", "xdotool") if shutil.which(b) is None]
    try:
        import Xlib  # noqa: F401
    except ImportError:
        missing.append("python-xlib")
    if missing:
        pytest.skip(f"real-window tests need {', '.join(missing)} (apt-get install xvfb xdotool; "
                    "pip install python-xlib; .ci/run installs them)")
    read, write = os.pipe()
    # -displayfd: the server picks a free display number and writes it to the pipe once it is ready;
    # -noreset: a server reset when its last client leaves would drop the socket of a -displayfd server
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1600x1000x24", "-nolisten", "tcp",
                             "-noreset"],
                            pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    try:
        import select

        ready, _, _ = select.select([read], [], [], 30.0)    # bounded: a server that never answers
        number = os.read(read, 64).decode().strip() if ready else ""
        if not number:
            pytest.skip(f"Xvfb did not start (exit {proc.poll()})")
        yield f":{number}"
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        os.close(read)   # only now: Xvfb writes to it again, and a closed pipe is fatal to it
