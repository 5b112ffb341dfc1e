"""What the exporters read from a run file: its species, the frames asked for, the frame rate,
the obstacles of its config, and frames in blocks (whole arrays over fish).

Only the run file is read (``docs/run-file.md``); nothing is re-simulated.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SchoolError

BLOCK = 32            # frames read from the file at once
DEFAULT_RATE = 30.0   # frames per second when neither the config nor the clock tells


@dataclass(frozen=True)
class Sphere:
    """An obstacle of the run's ``[world]``: centre (3,) m, radius m."""

    center: tuple
    radius: float


def frame_range(frames, n_frames: int, path) -> range:
    """``None``, ``'A:B'``, ``'A:B:S'`` or a range → the run frames to export (B exclusive)."""
    from ..viz.data import parse_frames

    if isinstance(frames, range):
        if len(frames) == 0 or frames.step <= 0 or frames.start < 0 or frames[-1] >= n_frames:
            raise SchoolError(f"{path}: frames {frames} (allowed: a non-empty rising range within 0..{n_frames - 1})")
        return frames
    if frames is not None and not isinstance(frames, str):
        raise SchoolError(f"{path}: frames {frames!r} (allowed: 'A:B', 'A:B:S' or a range)")
    return parse_frames(frames, n_frames, path)


class Source:
    """An open run file with the frames to export.

    Parameters
    ----------
    run_path : str or Path
    frames : None, 'A:B', 'A:B:S' or range
        Run frames (Python slice rules); default all.

    Attributes
    ----------
    run : :class:`~school.io.reader.Run`
    path : Path
    species : list of SpeciesData
        Every particle group in file order, prey and predators.
    frames : range
    times : ndarray (len(frames),) s, run time of each exported frame
    rate : float
        Frames per second of the run (the config's ``frame_rate``, else from the clock).
    obstacles : list of Sphere
    """

    def __init__(self, run_path, frames=None):
        from ..viz.data import drawable_species, open_run_file

        self.run, self._own = open_run_file(run_path)
        self.path = Path(self.run.path)
        try:
            self.species = drawable_species(self.run)
            self.frames = frame_range(frames, self.run.n_frames, self.path)
            all_times = np.asarray(self.run.times, np.float64)
            self.times = all_times[self.frames.start:self.frames.stop:self.frames.step]
            self._config = self._read_config()
            self.rate = self._rate(all_times)
            self.obstacles = self._obstacles()
        except BaseException:
            self.close()
            raise

    def _read_config(self):
        if not self.run.config_text:
            return None
        try:
            return self.run.config
        except SchoolError:
            return None     # like the renderer: an unreadable config loses only obstacles and the nominal rate

    def _rate(self, t: np.ndarray) -> float:
        if self._config is not None and self._config.simulation.frame_rate > 0:
            return float(self._config.simulation.frame_rate)
        if t.size > 1 and t[-1] > t[0]:
            return float((t.size - 1) / (t[-1] - t[0]))
        return DEFAULT_RATE

    def _obstacles(self) -> list[Sphere]:
        if self._config is None:
            return []
        return [Sphere(tuple(float(c) for c in o.center), float(o.radius)) for o in self._config.world.obstacles]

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

    def close(self) -> None:
        if self._own:
            self.run.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


__all__ = ["Source", "Sphere", "frame_range", "BLOCK"]
