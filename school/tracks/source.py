"""What every tracking format is read into: positions (and keypoints) per frame in the file's own
units, with gaps as NaN."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SchoolError


@dataclass
class Tracks:
    """Tracked animals as a file holds them.

    Attributes
    ----------
    position : ndarray (T, N, 3)
        Centre of each animal in ``unit``; NaN where it was not tracked. z = 0 for planar data.
    keypoints : ndarray (T, N, K, 3) or None
        Body points, head first, when the format has them (K >= 2); NaN where missing.
    keypoint_names : tuple of str
    individuals : tuple of str
        N names.
    times : ndarray (T,) s
        Frame times from the first frame.
    fps : float
        Frames per second.
    body_length : float or None
        One body length in ``unit``, when the file says.
    unit : str
        Length unit of the file (``px``, ``cm``, ...).
    dims : int
        2 (image plane) or 3.
    format : str
        Name in :data:`school.tracks.FORMATS`.
    path : Path
    """

    position: np.ndarray
    times: np.ndarray
    fps: float
    format: str
    path: Path
    unit: str = "px"
    dims: int = 2
    body_length: float | None = None
    keypoints: np.ndarray | None = None
    keypoint_names: tuple = ()
    individuals: tuple = field(default_factory=tuple)

    def __post_init__(self):
        T, N = self.position.shape[:2]
        if T < 2 or N < 1:
            raise SchoolError(f"{self.path}: {T} frames of {N} animals (allowed: at least 2 frames of 1 animal)")
        if not self.individuals:
            self.individuals = tuple(f"id_{i}" for i in range(N))
        if not np.isfinite(self.position).any():
            raise SchoolError(f"{self.path}: no animal is tracked in any frame (every position is missing)")


def image_plane(xy: np.ndarray) -> np.ndarray:
    """Image coordinates (..., 2), y down, as world positions (..., 3): y up, z = 0, so that an
    animal's left stays its left (a camera looking down on the tank)."""
    xy = np.asarray(xy, np.float64)
    out = np.zeros(xy.shape[:-1] + (3,))
    out[..., 0] = xy[..., 0]
    out[..., 1] = -xy[..., 1]
    return out


def check_fps(fps, path, where: str) -> float:
    """A frame rate > 0, or one line saying where to give it."""
    try:
        f = float(fps)
    except (TypeError, ValueError):
        f = float("nan")
    if not np.isfinite(f) or f <= 0:
        raise SchoolError(f"{path}: {where}: frame rate {fps!r} (allowed: --fps F, frames per second > 0)")
    return f


__all__ = ["Tracks", "image_plane", "check_fps"]
