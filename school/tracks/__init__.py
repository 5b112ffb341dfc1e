"""Real tracking data in: ``school tracks import FILE -o TRACKS.h5``.

>>> from school.tracks import import_tracks
>>> import_tracks("trajectories.npy", "tracks.h5")                              # doctest: +SKIP
>>> import_tracks("video_id0.npz", "tracks.h5", body_length=3.2)                # doctest: +SKIP
>>> import_tracks("fish.predictions.h5", "tracks.h5", fmt="deeplabcut", fps=50)  # doctest: +SKIP

Formats (:data:`FORMATS`): ``idtracker`` and ``trex`` (:mod:`.formats`), and through the
``movement`` package ``deeplabcut``, ``sleap``, ``lightningpose``, ``anipose`` and ``nwb``
(:mod:`.pose`). The output is a run file (:mod:`.runfile`) in body lengths and seconds, whose
frames follow :mod:`.convert`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import h5py

from ..errors import SchoolError
from .convert import to_frames
from .runfile import SPECIES, is_tracked, write_run
from .source import Tracks

FORMATS = ("idtracker", "trex", "deeplabcut", "sleap", "lightningpose", "anipose", "nwb")


def detect(path: Path) -> str:
    """The format of ``path`` from its name and, for .h5 and .csv, its first bytes."""
    name = path.name.lower()
    if path.is_dir() or name.endswith(".npz"):
        return "trex"
    if name.endswith(".npy"):
        return "idtracker"
    if name.endswith(".slp") or name.endswith(".analysis.h5"):
        return "sleap"
    if name.endswith(".nwb"):
        return "nwb"
    if name.endswith(".h5"):
        try:
            with h5py.File(path, "r") as f:
                return "sleap" if "tracks" in f else "deeplabcut"
        except OSError:
            raise SchoolError(f"{path}: not an HDF5 file (allowed: a DeepLabCut or SLEAP .h5)") from None
    if name.endswith(".csv"):
        with open(path, encoding="utf-8", errors="replace") as fh:
            first = fh.readline()
        return "deeplabcut" if first.lower().startswith("scorer") else "anipose"
    raise SchoolError(f"{path}: unknown tracking file type (allowed: .npy (idtracker.ai), .npz (TRex), .h5 or .csv "
                      "(DeepLabCut, LightningPose), .slp or .analysis.h5 (SLEAP), .csv (Anipose), .nwb; or --format)")


def read(path: str | Path, fmt: str | None = None, fps: float | None = None, head: str | None = None,
         tail: str | None = None) -> Tracks:
    """Read a tracking file into :class:`~school.tracks.source.Tracks` (its own units)."""
    path = Path(path)
    if not path.exists():
        raise SchoolError(f"{path}: no such file (allowed: a tracking file, see docs/analysis.md)")
    fmt = fmt or detect(path)
    if fmt not in FORMATS:
        raise SchoolError(f"{path}: --format {fmt!r} (allowed: {', '.join(FORMATS)})")
    if fmt == "idtracker":
        from .formats import read_idtracker

        return read_idtracker(path, fps)
    if fmt == "trex":
        from .formats import read_trex

        return read_trex(path, fps)
    from .pose import read_pose

    return read_pose(path, fmt, fps, head, tail)


@dataclass
class ImportResult:
    """What :func:`import_tracks` wrote: ``path``, ``format``, ``frames``, ``animals``, ``fps``,
    ``body_length`` (one BL in the file's ``unit``), ``dims``, ``present`` (mean animals counted per
    frame) and ``seconds`` (wall time)."""

    path: Path
    format: str
    frames: int
    animals: int
    fps: float
    body_length: float
    unit: str
    dims: int
    present: float
    seconds: float

    def text(self) -> str:
        return (f"wrote {self.path}: {self.frames} frames of {self.animals} animals ({self.format}, {self.dims}D) at "
                f"{self.fps:g} fps; 1 BL = {self.body_length:.4g} {self.unit}; {self.present:.3g} animals tracked "
                f"per frame on average; in {self.seconds:.3g} s")


def import_tracks(path, out, fmt: str | None = None, body_length: float | None = None, fps: float | None = None,
                  head: str | None = None, tail: str | None = None, species: str = SPECIES) -> ImportResult:
    """Import a tracking file as a run file.

    Parameters
    ----------
    path : str or Path
        The tracker's output (for TRex one of its per-animal files, or their folder).
    out : str or Path
        The run file to write (TRACKS.h5).
    fmt : str, optional
        One of :data:`FORMATS`; default from the file (:func:`detect`).
    body_length : float, optional
        One body length in the file's unit (px, cm, ...); default the file's, or the keypoints'.
    fps : float, optional
        Frames per second; default the file's.
    head, tail : str, optional
        Keypoints defining the heading (pose formats).
    species : str
        Species name in the run file.

    Returns
    -------
    ImportResult

    Raises
    ------
    SchoolError
        An unreadable or foreign file, a missing frame rate or body length, movement not installed.
    """
    t0 = time.perf_counter()
    tr = read(path, fmt, fps, head, tail)
    fr = to_frames(tr, body_length)
    written = write_run(tr, fr, out, species)
    T, N = fr.alive.shape
    return ImportResult(written, tr.format, T, N, tr.fps, fr.body_length, tr.unit, tr.dims,
                        float(fr.alive.sum(axis=1).mean()), time.perf_counter() - t0)


__all__ = ["import_tracks", "read", "detect", "is_tracked", "FORMATS", "ImportResult", "Tracks"]
