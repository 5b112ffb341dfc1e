"""Shared helpers of the behaviour tests: build a scene from a config dict and step it,
keeping the per-update history the tests measure. Not a test module."""

from __future__ import annotations

import numpy as np

from behaviours.observables import observe
from school.config import parse_config
from school.scenario import build


def scene_from(data: dict):
    """A built Stage from a raw config dict (validated as a TOML file would be)."""
    return build(parse_config(data, file="<test>"))


def run_scene(scene, duration: float, every: float = 0.1, watch=None):
    """Step ``scene`` for ``duration`` s as the run loop does; sample every ``every`` s.

    Returns a dict: ``time`` (T,), per species name a dict of observables arrays (T,),
    ``events`` list of (time, species index, fish, kind, value) arrays, ``min_gap`` (T,)
    smallest centre-of-mass distance between two live fish of a species (m) per sample,
    and whatever ``watch(scene)`` returns per sample under ``watched``.
    """
    sim = scene.sim
    n = int(round(duration / sim.dt))
    k = max(1, int(round(every / sim.dt)))
    out = {"time": [], "events": [], "watched": [], "min_gap": []}
    names = [g.name for g in scene.groups]
    obs = {nm: {} for nm in names}

    def sample():
        out["time"].append(sim.time)
        gaps = []
        for g in scene.groups:
            for key, v in observe(g).items():
                obs[g.name].setdefault(key, []).append(v)
            p = g.position[g.alive]
            if p.shape[0] > 1:
                from scipy.spatial import cKDTree

                d, _ = cKDTree(p).query(p, k=2)
                gaps.append(d[:, 1].min())
        out["min_gap"].append(min(gaps) if gaps else np.inf)
        if watch is not None:
            out["watched"].append(watch(scene))

    sample()
    for i in range(n):
        ev = scene.step()
        if len(ev):
            out["events"].append((ev.time, ev.species, ev.fish, ev.kind.astype(int), ev.value.copy()))
        if (i + 1) % k == 0:
            sample()
    out["time"] = np.array(out["time"])
    out["min_gap"] = np.array(out["min_gap"])
    for nm in names:
        out[nm] = {key: np.array(v) for key, v in obs[nm].items()}
    if out["events"]:
        cols = [np.concatenate([np.asarray(e[c]) for e in out["events"]]) for c in range(5)]
    else:
        cols = [np.zeros(0)] * 5
    out["events"] = dict(zip(("time", "species", "fish", "kind", "value"), cols))
    return out
