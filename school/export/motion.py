"""Rates for motion blur: point velocities and body angular velocities from a run's frames.

A run stores each fish's centre-of-mass velocity (the physics' own value) but no rate of its
backbone. The velocity of a body point p is the run's velocity plus the central difference of
the point's offset from the centre of mass x over the run's neighbouring frames,

    v(k) = v_x(k) + [(p − x)(k+1) − (p − x)(k−1)] / (t(k+1) − t(k−1)),

one-sided at the run's first and last frame. The school's translation is exact; only the body's
bending is differenced. Angular velocities come from the body frames at the neighbouring frames.
Neighbours are the run's own frames k ± 1, whatever ``--frames`` step the export takes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .prims import quaternions


@dataclass
class FrameData:
    """One exported frame of one species: ``now``, ``prev`` and ``next`` map element names to arrays
    (N, ...) at run frames ``i``, ``i_prev`` = i−1 and ``i_next`` = i+1 (i itself at the run's ends);
    ``dt`` = t(i_next) − t(i_prev) in s (0 for a one-frame run); ``k`` = position of the frame in the
    exported frames."""

    now: dict
    prev: dict
    next: dict
    dt: float
    k: int
    i: int
    i_prev: int
    i_next: int


def neighbours(idx: np.ndarray, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """(prev, next) run frames (F,) of run frames idx (F,), clipped to 0..n_frames−1."""
    idx = np.asarray(idx, np.int64)
    return np.maximum(idx - 1, 0), np.minimum(idx + 1, n_frames - 1)


def read_at(sp, element: str, frames: np.ndarray) -> np.ndarray:
    """Frames (sorted, unique) of one element: one slice when they are contiguous, else an index read."""
    frames = np.asarray(frames, np.int64)
    if frames.size and frames[-1] - frames[0] + 1 == frames.size:
        return np.asarray(sp[element][int(frames[0]):int(frames[-1]) + 1])
    return np.asarray(sp[element][frames])


def point_velocities(v_com, x_prev, x_next, p_prev, p_next, dt: float) -> np.ndarray:
    """Velocities (N, M, 3) m/s of M body points per fish, in the points' float type.

    Parameters
    ----------
    v_com : array (N, 3) m/s, the run's centre-of-mass velocity at the frame
    x_prev, x_next : array (N, 3) m, centres of mass at the neighbouring frames
    p_prev, p_next : array (N, M, 3) m, the points at the neighbouring frames
    dt : float, s, time between the neighbouring frames (0: a one-frame run, the bodies' rates are 0)
    """
    tp = np.result_type(p_prev, p_next, np.float32)
    v = np.empty(np.broadcast_shapes(np.shape(p_prev), np.shape(p_next)), tp)
    v[...] = np.asarray(v_com, tp)[:, None, :]
    if dt > 0.0:     # whole arrays, in place: these are every vertex of every fish
        off = np.subtract(p_next, p_prev, dtype=tp)
        off -= (np.asarray(x_next, tp) - np.asarray(x_prev, tp))[:, None, :]
        off *= tp.type(1.0 / dt)
        v += off
    return v


def angular_velocities(R_prev: np.ndarray, R_next: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocities (N, 3) in degrees per second (USD's unit) turning the rotations
    R_prev (N, 3, 3) into R_next over dt seconds (the axis times the rate, right-handed)."""

    if dt <= 0.0 or R_prev.shape[0] == 0:
        return np.zeros((R_prev.shape[0], 3))
    q = quaternions(np.einsum("nij,nkj->nik", R_next, R_prev))        # R_next · R_prevᵀ, (x, y, z, w)
    q = np.where(q[:, 3:4] < 0.0, -q, q)                               # the shorter way round
    s = np.linalg.norm(q[:, :3], axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 3])
    axis = q[:, :3] / np.maximum(s, 1e-300)[:, None]
    return np.degrees(axis * (angle / dt)[:, None])


__all__ = ["FrameData", "neighbours", "read_at", "point_velocities", "angular_velocities"]
