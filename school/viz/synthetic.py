"""A synthetic run file of swimming fish, for render tests and benchmarks.

It is written by the real recorder (:class:`school.io.writer.Recorder`)
with static data from the real config schema, so the renderer reads it
exactly as a run of ``school run``; only the motion is a prescribed
travelling wave instead of physics (rendering a 10k-fish benchmark must
not wait for a 10k-fish simulation).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _config(n_fish: int, predators: int, obstacles, duration: float, frame_rate: float, seed: int,
            segments: int, bounds) -> dict:
    sp = [{"name": "mackerel", "role": "prey", "body": "swimmer", "count": int(n_fish), "length": 0.3,
           "segments": int(segments), "propulsion": "carangiform"}]
    if predators:
        sp.append({"name": "tuna", "role": "predator", "body": "swimmer", "count": int(predators), "length": 1.0,
                   "segments": 24, "propulsion": "thunniform"})
    world = {"water_density": 1000.0,
             "obstacles": [{"kind": "sphere", "center": list(map(float, c)), "radius": float(r)} for c, r in obstacles]}
    if bounds is not None:
        world["bounds"] = {"min": list(map(float, bounds[0])), "max": list(map(float, bounds[1]))}
    return {"simulation": {"duration": float(duration), "dt": 0.0003, "frame_rate": float(frame_rate),
                           "seed": int(seed)},
            "world": world, "species": sp, "behaviour": {"model": "none"}}


class _Group:
    """The attributes the recorder reads from a group of fish."""

    def __init__(self, n, segments, length):
        self.n = n
        self.length = length
        self.backbone = np.zeros((n, segments + 1, 3))
        self.position = np.zeros((n, 3))
        self.velocity = np.zeros((n, 3))
        self.heading = np.zeros((n, 3))
        self.mode = np.zeros(n, np.int8)
        self.alive = np.ones(n, bool)


def _swim(g: _Group, centre0, yaw, t, speed, freq, phase):
    """Backbones of a carangiform travelling wave, whole-array numpy over fish and points."""
    n, P = g.backbone.shape[:2]
    s = np.linspace(0.0, 1.0, P)[None, :]
    L = g.length[:, None]
    amp = 0.075 * (0.1 + 0.9 * s ** 2)               # tail half-amplitude 0.075 L, carangiform envelope
    lat = amp * L * np.sin(2.0 * np.pi * (s - freq * t) + phase[:, None])
    fwd = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
    side = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)], axis=1)
    head = centre0 + fwd * (speed * t)[..., None] + 0.5 * fwd * g.length[:, None]
    g.backbone[:] = head[:, None, :] - (s * L)[..., None] * fwd[:, None, :] + lat[..., None] * side[:, None, :]
    g.position[:] = g.backbone.mean(axis=1)
    g.heading[:] = fwd
    g.velocity[:] = fwd * speed[:, None]


def write_synthetic_run(path, n_fish: int = 50, frames: int = 10, frame_rate: float = 30.0, predators: int = 0,
                        obstacles=(), seed: int = 3, segments: int = 20, radius: float | None = None,
                        bounds=None, dead=()) -> Path:
    """Write a run file of ``n_fish`` mackerel cruising along +x in a ball (and optional tuna behind them).

    Parameters
    ----------
    path : str or Path
    n_fish : int
    frames : int
        Frames written (frame 0 at t = 0).
    frame_rate : float
        Frames per second.
    predators : int
        Tuna (1 m) placed behind the school.
    obstacles : sequence of (centre (3,), radius)
        Spheres, written into the config like a scenario's ``[world]``.
    seed : int
    segments : int
        Backbone segments of the prey.
    radius : float, optional
        Radius of the school ball, m (default: the density of ``configs/school.toml``).
    bounds : (min (3,), max (3,)), optional
    dead : sequence of int
        Prey that are dead (``alive`` False) from frame 1 on.

    Returns
    -------
    Path
    """
    import tomli_w

    from ..config import parse_config
    from ..io.writer import Recorder
    from ..recording import species_meta

    rng = np.random.default_rng(seed)
    cfg = _config(n_fish, predators, obstacles, max(frames - 1, 1) / frame_rate, frame_rate, seed, segments, bounds)
    scenario = parse_config(cfg, file="<synthetic>")
    r = radius if radius is not None else 2.5 * (max(n_fish, 1) / 300.0) ** (1.0 / 3.0)
    groups, motion = [], []
    prey = _Group(n_fish, segments, 0.3 * (1.0 + 0.1 * rng.uniform(-1, 1, n_fish)))
    u = rng.normal(size=(n_fish, 3))
    u *= (r * rng.uniform(0, 1, n_fish) ** (1 / 3) / np.maximum(np.linalg.norm(u, axis=1), 1e-12))[:, None]
    motion.append((prey, u, rng.normal(0, 0.08, n_fish), np.full(n_fish, 0.6) * rng.uniform(0.95, 1.05, n_fish),
                   4.0, rng.uniform(0, 2 * np.pi, n_fish)))
    groups.append(prey)
    if predators:
        pred = _Group(predators, 24, np.full(predators, 1.0))
        c = np.zeros((predators, 3))
        c[:, 0] = -r - 2.0
        c[:, 1] = np.linspace(-1.0, 1.0, predators) if predators > 1 else 0.0
        motion.append((pred, c, np.zeros(predators), np.full(predators, 0.8), 2.5, np.zeros(predators)))
        groups.append(pred)
    meta = [species_meta(sp, g) for sp, g in zip(scenario.species, groups)]
    rec = Recorder(path, tomli_w.dumps(cfg), seed, scenario.simulation.dt, meta, {"t": np.zeros(1)})
    rec.start()
    steps_per_frame = 1.0 / (frame_rate * scenario.simulation.dt)
    for k in range(frames):
        t = k / frame_rate
        for g, c0, yaw, speed, freq, phase in motion:
            _swim(g, c0, yaw, t, speed, freq, phase)
        if k >= 1 and len(dead):
            prey.alive[np.asarray(dead, int)] = False
        rec.record(int(round(k * steps_per_frame)), t, groups)
    rec.close("completed")
    return Path(path)


__all__ = ["write_synthetic_run"]
