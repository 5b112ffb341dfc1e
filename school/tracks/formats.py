"""Readers of the multi-animal trackers' own files: idtracker.ai and TRex.

* **idtracker.ai** (Romero-Ferrero et al. 2019, Nat. Methods 16:179): ``trajectories.npy`` or
  ``trajectories_wo_gaps.npy`` / ``without_gaps.npy``, a pickled dict whose ``trajectories`` is
  (frames, N, 2) in pixels (image coordinates, y down) with NaN where an animal was not
  identified, beside ``frames_per_second`` and ``body_length`` (pixels).
* **TRex** (Walter & Couzin 2021, eLife 10:e64000): one ``<video>_id<k>.npz`` (older versions
  ``_fish<k>``) per animal, with ``frame`` and ``time`` (s) arrays and the positions
  ``X#wcentroid`` / ``Y#wcentroid`` (else the head's ``X`` / ``Y``) in cm, y down; ``missing``
  is 1, or the values infinite, where the animal was not tracked. An animal's file holds only the
  frames from its first to its last detection; frames align on ``frame``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import SchoolError
from .source import Tracks, check_fps, image_plane

TREX_XY = (("X#wcentroid", "Y#wcentroid"), ("X#centroid", "Y#centroid"), ("X", "Y"))


def read_idtracker(path: Path, fps: float | None = None) -> Tracks:
    """An idtracker.ai trajectories file.

    Parameters
    ----------
    path : Path
    fps : float, optional
        Replaces the file's ``frames_per_second``.

    Returns
    -------
    Tracks
        Positions in px, planar, with the file's ``body_length``.
    """
    # idtracker.ai writes its trajectories as a pickled Python dict inside the .npy, which numpy
    # can only read back by unpickling it (allow_pickle): unpickling runs code the file names, so
    # this is done for this format alone, and only on files the user passes in as tracker output.
    try:
        obj = np.load(path, allow_pickle=True)
    except (OSError, ValueError) as exc:
        raise SchoolError(f"{path}: not a readable .npy file ({exc})") from None
    if not (isinstance(obj, np.ndarray) and obj.dtype == object and obj.shape == () and isinstance(obj.item(), dict)):
        raise SchoolError(f"{path}: not an idtracker.ai trajectories file (allowed: the pickled dict idtracker.ai "
                          "saves, with 'trajectories', 'frames_per_second' and 'body_length')")
    d = obj.item()
    if "trajectories" not in d:
        raise SchoolError(f"{path}: no 'trajectories' in the file (keys: {', '.join(map(str, d))})")
    traj = np.asarray(d["trajectories"], np.float64)
    if traj.ndim != 3 or traj.shape[2] != 2:
        raise SchoolError(f"{path}: trajectories of shape {traj.shape} (allowed: (frames, N, 2) in pixels)")
    rate = check_fps(fps if fps is not None else d.get("frames_per_second"), path, "frames_per_second")
    bl = d.get("body_length")
    bl = float(bl) if bl is not None and np.isfinite(bl) and bl > 0 else None
    T = traj.shape[0]
    return Tracks(position=image_plane(traj), times=np.arange(T) / rate, fps=rate, format="idtracker", path=path,
                  unit="px", dims=2, body_length=bl)


def _trex_files(path: Path) -> list[Path]:
    """Every animal's file of the TRex export that ``path`` (one file, or their folder) belongs to."""
    if path.is_dir():
        files = sorted(path.glob("*.npz"))
    else:
        m = re.match(r"^(.*?)(\d+)\.npz$", path.name)
        if not m:
            return [path]
        prefix = re.escape(m.group(1))
        files = [p for p in path.parent.glob("*.npz") if re.match(rf"^{prefix}\d+\.npz$", p.name)]
    files = [p for p in files if re.search(r"\d+\.npz$", p.name)]
    files.sort(key=lambda p: int(re.search(r"(\d+)\.npz$", p.name).group(1)))
    if not files:
        raise SchoolError(f"{path}: no TRex .npz files (allowed: a <video>_id<k>.npz file or the folder of them)")
    return files


def _trex_one(p: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """frame (F,) int, time (F,) s, xy (F, 2) cm of one animal (NaN where not tracked)."""
    try:
        z = np.load(p, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise SchoolError(f"{p}: not a readable .npz file ({exc})") from None
    with z:
        keys = set(z.files)
        pair = next((xy for xy in TREX_XY if set(xy) <= keys), None)
        if pair is None or "frame" not in keys:
            raise SchoolError(f"{p}: not a TRex export (allowed: .npz with 'frame' and X#wcentroid/Y#wcentroid or "
                              f"X/Y; found {', '.join(sorted(keys))})")
        frame = np.asarray(z["frame"]).astype(np.int64).ravel()
        time = np.asarray(z["time"], np.float64).ravel() if "time" in keys else np.full(frame.shape, np.nan)
        xy = np.column_stack([np.asarray(z[pair[0]], np.float64).ravel(), np.asarray(z[pair[1]], np.float64).ravel()])
        gone = ~np.isfinite(xy).all(axis=1)
        if "missing" in keys:
            gone |= np.asarray(z["missing"]).ravel().astype(bool)
    xy[gone] = np.nan
    return frame, time, xy


def read_trex(path: Path, fps: float | None = None) -> Tracks:
    """A TRex export: the per-animal ``.npz`` files of one video, aligned on ``frame``.

    Parameters
    ----------
    path : Path
        One of the files (its siblings with the same name but the number are read too), or their folder.
    fps : float, optional
        Default: from ``frame`` and ``time``.

    Returns
    -------
    Tracks
        Positions in cm, planar; TRex stores no body length.
    """
    files = _trex_files(path)
    parts = [_trex_one(p) for p in files]
    f0 = min(int(f.min()) for f, _, _ in parts if f.size)
    T = max(int(f.max()) for f, _, _ in parts if f.size) - f0 + 1
    xy = np.full((T, len(parts), 2), np.nan)
    times = np.full(T, np.nan)
    for i, (f, t, p) in enumerate(parts):
        xy[f - f0, i] = p
        times[f - f0] = np.where(np.isfinite(t), t, times[f - f0])
    if fps is None:
        ok = np.isfinite(times)
        fr = np.flatnonzero(ok)
        dt = np.diff(times[ok]) / np.diff(fr) if fr.size > 1 else np.zeros(0)
        fps = 1.0 / float(np.median(dt)) if dt.size and np.median(dt) > 0 else None
    rate = check_fps(fps, path, "frame and time")
    names = tuple(re.search(r"([A-Za-z]*\d+)\.npz$", p.name).group(1) for p in files)
    return Tracks(position=image_plane(xy), times=np.arange(T) / rate, fps=rate, format="trex", path=path,
                  unit="cm", dims=2, individuals=names)


__all__ = ["read_idtracker", "read_trex"]
