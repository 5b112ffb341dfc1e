"""What the exporters read from a run file: its species, the frames asked for, the frame rate,
the obstacles of its config, and frames in blocks (whole arrays over fish).

Only the run file is read (``docs/run-file.md``); nothing is re-simulated.
"""

from __future__ import annotations

import numpy as np

from ..errors import SchoolError
from ..viz.data import OpenRun, parse_frames

BLOCK = 32            # frames read from the file at once
DEFAULT_RATE = 30.0   # frames per second when neither the config nor the clock tells


def frame_range(frames, n_frames: int, path) -> range:
    """``None``, ``'A:B'``, ``'A:B:S'`` or a range → the run frames to export (B exclusive)."""
    if isinstance(frames, range):
        if len(frames) == 0 or frames.step <= 0 or frames.start < 0 or frames[-1] >= n_frames:
            raise SchoolError(f"{path}: frames {frames} (allowed: a non-empty rising range within 0..{n_frames - 1})")
        return frames
    if frames is not None and not isinstance(frames, str):
        raise SchoolError(f"{path}: frames {frames!r} (allowed: 'A:B', 'A:B:S' or a range)")
    return parse_frames(frames, n_frames, path)


class Source(OpenRun):
    """An open run file with the frames to export (:class:`~school.viz.data.OpenRun`: ``run``, ``path``,
    ``species``, ``config``, ``obstacles``).

    Parameters
    ----------
    run_path : str or Path
    frames : None, 'A:B', 'A:B:S' or range
        Run frames (Python slice rules); default all.

    Attributes
    ----------
    frames : range
    times : ndarray (len(frames),) s, run time of each exported frame
    rate : float
        Frames per second of the run (the config's ``frame_rate``, else from the clock; an
        unreadable config loses only this nominal rate and the obstacles).
    """

    def __init__(self, run_path, frames=None):
        self._frames = frames
        super().__init__(run_path)

    def _read(self) -> None:
        self.frames = frame_range(self._frames, self.run.n_frames, self.path)
        all_times = np.asarray(self.run.times, np.float64)
        self.times = all_times[self.frames.start:self.frames.stop:self.frames.step]
        self.rate = self._rate(all_times)

    def _rate(self, t: np.ndarray) -> float:
        if self.config is not None and self.config.simulation.frame_rate > 0:
            return float(self.config.simulation.frame_rate)
        if t.size > 1 and t[-1] > t[0]:
            return float((t.size - 1) / (t[-1] - t[0]))
        return DEFAULT_RATE

    def blocks(self, block: int = BLOCK):
        """Yield ``(k0, idx)``: the position k0 of the block in ``frames`` and its run frame indices (F,)."""
        idx = np.arange(self.frames.start, self.frames.stop, self.frames.step)
        for k0 in range(0, idx.size, block):
            yield k0, idx[k0:k0 + block]

    @staticmethod
    def read(sp, element: str, idx: np.ndarray) -> np.ndarray:
        """Frames ``idx`` (rising, evenly spaced) of one element, read as one slice."""
        step = int(idx[1] - idx[0]) if idx.size > 1 else 1
        return np.asarray(sp[element][int(idx[0]):int(idx[-1]) + 1:step])

__all__ = ["Source", "frame_range", "BLOCK"]
