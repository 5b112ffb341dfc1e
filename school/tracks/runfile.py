"""Tracked frames → a run file with the layout of a simulation's (``docs/run-file.md``).

The file is written by the simulation's own :class:`~school.io.writer.Recorder`, with the
observables of :func:`school.analysis.frame.recorders`, so ``school info``, ``plot``, ``render``,
``export`` and ``compare`` read it like any run. One species of point bodies 1 BL long holds the
animals; lengths are in body lengths, so the file's "m" is BL. When the recorder has closed, the
file is marked as tracked data in ``/parameters``: ``tracked`` (true), ``tracks_format``,
``tracks_source``, ``source_unit``, ``source_body_length`` (one BL in that unit),
``space_dimensions`` (2 or 3), ``heading_source`` (``keypoints`` or ``velocity``), and the unit
attributes name BL.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np

from ..analysis.frame import recorders
from ..errors import SchoolError
from .convert import Frames
from .source import Tracks

SPECIES = "fish"
BL_UNITS = {"position": "BL", "velocity": "BL s-1", "backbone": "BL"}


def scenario(fr: Frames, fps: float, name: str = SPECIES):
    """The config of a tracks file: its frame rate and duration, one species of N point bodies."""
    from ..config import parse_config

    T, N, P = fr.backbone.shape[:3]
    data = {"simulation": {"duration": max(float(fr.times[-1]), 1.0 / fps), "dt": min(1.0 / fps, 0.1),
                           "frame_rate": float(fps), "seed": 0},
            "species": [{"name": name, "body": "point", "count": int(N), "length": 1.0, "segments": max(4, P - 1)}]}
    return parse_config(data, file="tracks")


def write_run(tr: Tracks, fr: Frames, out: str | Path, species: str = SPECIES) -> Path:
    """Write ``fr`` (from ``tr``) to the run file ``out`` and mark it as tracked data.

    Parameters
    ----------
    tr : Tracks
        What was read (format, source file, units, dimensions).
    fr : Frames
        The frames in BL and s.
    out : str or Path
    species : str

    Returns
    -------
    Path
    """
    from ..io.writer import Recorder
    from ..recording import species_meta

    out = Path(out)
    if out.is_dir():
        raise SchoolError(f"-o {out}: is a folder (allowed: a run file name, TRACKS.h5)")
    cfg = scenario(fr, tr.fps, species)
    T, N, P = fr.backbone.shape[:3]
    lengths = np.ones(N)
    meta = species_meta(cfg.species[0], SimpleNamespace(n=N, backbone=np.zeros((N, P, 3)), length=lengths))
    meta.segments = P - 1
    rec = Recorder(out, cfg.resolved().to_toml(), seed=0, dt=cfg.simulation.dt, species=[meta], checkpoint_template={},
                   observables=recorders("heading"), compression=0)
    mode = np.zeros(N, np.int8)
    try:
        rec.start()
        for t in range(T):   # one frame at a time, as a simulation records
            g = SimpleNamespace(position=fr.position[t], velocity=fr.velocity[t], heading=fr.heading[t],
                                backbone=fr.backbone[t], mode=mode, alive=fr.alive[t], length=lengths)
            rec.record(t, float(fr.times[t]), [g])
        rec.close("imported")
    except BaseException:
        rec.abandon()
        raise
    mark(out, tr, fr.body_length)
    return out


def mark(path: Path, tr: Tracks, body_length: float) -> None:
    """Mark a closed run file as tracked data (``/parameters`` attributes, BL unit attributes)."""
    with h5py.File(path, "r+") as f:
        p = f["parameters"].attrs
        p["tracked"] = np.bool_(True)
        p["tracks_format"] = tr.format
        p["tracks_source"] = str(Path(tr.path).name)
        p["source_unit"] = tr.unit
        p["source_body_length"] = np.float64(body_length)
        p["space_dimensions"] = np.int32(tr.dims)
        p["heading_source"] = "keypoints" if tr.keypoints is not None else "velocity"
        p["individuals"] = np.array(list(tr.individuals), dtype=h5py.string_dtype())
        for sp in f["particles"].values():
            for el, unit in BL_UNITS.items():
                sp[el]["value"].attrs["unit"] = unit
            sp["length"].attrs["unit"] = "BL"
        for sp in f["observables"].values():
            if "speed" in sp:
                sp["speed/value"].attrs["unit"] = "BL s-1"


def is_tracked(run) -> bool:
    """True for a run file imported from tracking data."""
    return "parameters" in run.f and bool(run.f["parameters"].attrs.get("tracked", False))


__all__ = ["write_run", "mark", "is_tracked", "scenario", "SPECIES"]
