"""Shared by the analysis, tracks and plot tests: small Couzin runs of point agents, the tracks a
camera would see of them, and the observables the importer's documented rules give."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from school.analysis import frame as fr

PX = 20.0                     # pixels per body length of the synthetic camera
ORIGIN = np.array([500.0, 400.0])


def couzin(width: float = 10.0, count: int = 12, duration: float = 12.0, seed: int = 3, frame_rate: float = 5.0) -> dict:
    """Couzin et al. 2002 point agents (configs/couzin_phases.toml), small and short."""
    return {
        "simulation": {"duration": duration, "dt": 0.1, "frame_rate": frame_rate, "seed": seed},
        "species": [{"name": "agents", "body": "point", "count": count, "length": 1.0, "speed": 3.0,
                     "climb": {"max_pitch": 89.0},
                     "initial": {"layout": "sphere", "radius": 3.0, "heading": "random"}}],
        "behaviour": {"model": "couzin", "rate": 10.0,
                      "couzin": {"repulsion": 1.0, "orientation_width": float(width), "attraction_width": 14.0,
                                 "field_of_view": 270.0, "turn_rate": 40.0, "noise": 0.05},
                      "arbiter": {"max_climb": 89.0, "speed_jitter": 0.0}, "point": {"turn_rate": 720.0}},
    }


def simulate(path: Path, **kw) -> Path:
    """Run :func:`couzin` into ``path`` (one numba thread: a dozen agents)."""
    import numba

    from school.config import parse_config
    from school.runner import run

    old = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        run(parse_config(couzin(**kw)), path, progress=False)
    finally:
        numba.set_num_threads(old)
    return path


def gaps(shape, seed: int = 1, share: float = 0.06) -> np.ndarray:
    """(T, N) True where the synthetic tracker lost an animal."""
    return np.random.default_rng(seed).random(shape) < share


def image_xy(p: np.ndarray) -> np.ndarray:
    """World positions (..., 3) in BL → image pixels (..., 2), y down (a camera above the tank)."""
    return np.stack([p[..., 0] * PX + ORIGIN[0], -p[..., 1] * PX + ORIGIN[1]], -1)


def reference_velocity(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The importer's velocity rule, written out fish by fish and frame by frame: central
    difference where both neighbours are tracked, else the one-sided one, else NaN."""
    T, N, _ = p.shape
    v = np.full(p.shape, np.nan)
    ok = np.isfinite(p).all(axis=2)
    for n in range(N):
        for i in range(T):
            if not ok[i, n]:
                continue
            prev = i > 0 and ok[i - 1, n]
            nxt = i < T - 1 and ok[i + 1, n]
            if prev and nxt:
                v[i, n] = (p[i + 1, n] - p[i - 1, n]) / (t[i + 1] - t[i - 1])
            elif nxt:
                v[i, n] = (p[i + 1, n] - p[i, n]) / (t[i + 1] - t[i])
            elif prev:
                v[i, n] = (p[i, n] - p[i - 1, n]) / (t[i] - t[i - 1])
    return v


def reference_observables(t, p, heading=None) -> dict[str, np.ndarray]:
    """Per-frame observables (school.analysis.frame) of positions (T, N, 3) in BL with NaN gaps;
    headings (T, N, 3) from keypoints, or along the reference velocity."""
    v = reference_velocity(t, p)
    h = heading if heading is not None else v / np.linalg.norm(v, axis=2, keepdims=True)
    h = np.where(np.isfinite(p).all(axis=2)[..., None], h, np.nan)
    alive = np.isfinite(p).all(axis=2) & np.isfinite(v).all(axis=2) & np.isfinite(h).all(axis=2)
    out = {k: [] for k in fr.NAMES}
    for i in range(p.shape[0]):
        m = alive[i]
        out["polarization"].append(fr.polarization(h[i][m]))
        out["rotation"].append(fr.rotation(p[i][m], h[i][m]))
        out["nnd"].append(fr.nnd(p[i][m], np.ones(m.sum())))
        out["speed"].append(fr.mean_speed(v[i][m]))
        out["alive"].append(float(m.sum()))
    return {k: np.asarray(x) for k, x in out.items()}


def school_command(*args, cwd=None, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """The installed ``school`` console script (beside this Python), as a subprocess."""
    exe = Path(sys.executable).with_name("school")
    cmd = [str(exe)] if exe.exists() else [shutil.which("school") or "school"]
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, timeout=timeout,
                          env=env)
