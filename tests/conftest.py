"""Shared fixtures: small, generic helpers for tests that write configs or run the `school` command."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import tomli_w

REPO = Path(__file__).resolve().parents[1]
CONFIGS = sorted((REPO / "configs").glob("*.toml"))

# numba caches compiled kernels here, so subprocesses load instead of compiling
os.environ.setdefault("NUMBA_CACHE_DIR", str(REPO / ".numba_cache"))


@pytest.fixture
def write_toml(tmp_path):
    """``write_toml(data, name="cfg.toml") -> Path``: a dict written as a TOML file under tmp_path."""

    def write(data: dict, name: str = "cfg.toml") -> Path:
        path = tmp_path / name
        path.write_text(tomli_w.dumps(data), encoding="utf-8")
        return path

    return write


@pytest.fixture
def school_cli():
    """``school_cli(*args, **popen_kw)``: the `school` command as a subprocess (Popen), stdout/stderr piped."""

    def start(*args, **kw) -> subprocess.Popen:
        code = "import sys; from school.cli import main; sys.exit(main())"
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.PIPE)
        kw.setdefault("text", True)
        return subprocess.Popen([sys.executable, "-c", code, *map(str, args)], **kw)

    return start
