"""Tracks in a file's units → the frames of a run file: body lengths and seconds, velocities,
headings and backbones, and which animals each frame counts.

* velocity: the central difference (p[t+1] − p[t−1]) / (t[t+1] − t[t−1]) where the animal is
  tracked in both neighbouring frames, else the one-sided difference with the neighbour it has;
  NaN in a frame with neither (one tracked frame between gaps);
* heading: from the tail keypoint to the head keypoint where both are tracked, else the
  direction of the velocity; a standing animal keeps its last heading;
* an animal counts in a frame (``alive``) when its position, velocity and heading are all known
  there. Gaps stay gaps: nothing is interpolated, and the frame's observables are over the
  animals it counts (``alive`` is their number). Where an animal is not counted its position,
  heading and backbone hold those of its last counted frame (its first, before it) and its
  velocity is 0, so that every reader of run files gets finite numbers; ``alive`` false marks
  the gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analysis.frame import unit
from ..errors import SchoolError
from .source import Tracks

STRAIGHT_POINTS = 5   # backbone points of an animal tracked as one point (a straight body of 1 BL)


@dataclass
class Frames:
    """Run-file frames of tracked animals, BL and s.

    Attributes
    ----------
    times : ndarray (T,) s
    position, velocity, heading : ndarray (T, N, 3)
        BL, BL/s, unit vectors; held (velocity 0) where ``alive`` is false.
    backbone : ndarray (T, N, P, 3) BL
        Head first: the keypoints, or a straight body of 1 BL along the heading.
    alive : ndarray (T, N) bool
        Animals counted in each frame.
    body_length : float
        One body length in the file's unit.
    """

    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    heading: np.ndarray
    backbone: np.ndarray
    alive: np.ndarray
    body_length: float


def velocity(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Velocities (T, N, 3) of positions (T, N, 3) at times (T,), by the rule of this module."""
    fin = np.isfinite(p).all(axis=2)
    v = np.full(p.shape, np.nan)
    tt = t[:, None, None]
    with np.errstate(invalid="ignore"):
        fwd = (p[1:] - p[:-1]) / (tt[1:] - tt[:-1])              # between t and t+1 (T-1)
        has_fwd = np.zeros(fin.shape, bool)
        has_fwd[:-1] = fin[1:] & fin[:-1]
        has_bwd = np.zeros(fin.shape, bool)
        has_bwd[1:] = has_fwd[:-1]
        v[:-1] = np.where(has_fwd[:-1, :, None], fwd, v[:-1])
        v[1:] = np.where((has_bwd[1:] & ~has_fwd[1:])[:, :, None], fwd, v[1:])
        both = has_fwd & has_bwd
        central = (p[2:] - p[:-2]) / (tt[2:] - tt[:-2])
        v[1:-1] = np.where(both[1:-1, :, None], central, v[1:-1])
    return v


def along(v: np.ndarray) -> np.ndarray:
    """Unit vectors (T, N, 3) along velocities (T, N, 3); NaN where the animal stands or is unknown."""
    moving = np.linalg.norm(v, axis=2) > 0
    return np.where(moving[..., None], unit(np.nan_to_num(v).reshape(-1, 3)).reshape(v.shape), np.nan)


def heading_from_velocity(v: np.ndarray) -> np.ndarray:
    """Headings (T, N, 3) of animals tracked as points: along the velocity, held while they stand."""
    return _hold(along(v))


def _hold(u: np.ndarray) -> np.ndarray:
    """Rows of u (T, N, D) that are NaN take the animal's last known one (unknown before its first)."""
    ok = np.isfinite(u).all(axis=2)
    idx = np.where(ok, np.arange(u.shape[0])[:, None], -1)
    np.maximum.accumulate(idx, axis=0, out=idx)
    out = np.take_along_axis(u, np.maximum(idx, 0)[:, :, None], axis=0)
    out[idx < 0] = np.nan
    return out


def body_length(tr: Tracks, given: float | None) -> float:
    """One body length in the file's unit: ``given`` (``--body-length``), else the file's own,
    else the median head-to-tail polyline through the keypoints."""
    if given is not None:
        if not (np.isfinite(given) and given > 0):
            raise SchoolError(f"--body-length {given!r} (allowed: a length > 0 in the file's unit, {tr.unit})")
        return float(given)
    if tr.body_length is not None:
        return float(tr.body_length)
    if tr.keypoints is not None:
        seg = np.linalg.norm(np.diff(tr.keypoints, axis=2), axis=3).sum(axis=2)   # (T, N)
        seg = seg[np.isfinite(seg) & (seg > 0)]
        if seg.size:
            return float(np.median(seg))
    raise SchoolError(f"{tr.path}: the {tr.format} file gives no body length (allowed: --body-length L, one body "
                      f"length in the file's unit, {tr.unit})")


def _straight(position: np.ndarray, heading: np.ndarray, n: int) -> np.ndarray:
    """Backbones (T, N, n, 3) of 1 BL through ``position`` along ``heading``, head (+½) first."""
    s = 0.5 - np.arange(n) / (n - 1)
    return position[:, :, None, :] + s[None, None, :, None] * heading[:, :, None, :]


def to_frames(tr: Tracks, given_length: float | None = None) -> Frames:
    """The run-file frames of ``tr`` (see the module's rules)."""
    L = body_length(tr, given_length)
    t = np.asarray(tr.times, np.float64)
    p = tr.position / L
    v = velocity(t, p)
    head = np.full(p.shape, np.nan)
    if tr.keypoints is not None:
        axis = tr.keypoints[:, :, 0] - tr.keypoints[:, :, -1]
        n = np.linalg.norm(axis, axis=2)
        with np.errstate(invalid="ignore"):
            head = np.where((n > 0)[..., None], axis / np.where(n > 0, n, 1.0)[..., None], np.nan)
    head = _hold(np.where(np.isfinite(head).all(axis=2)[..., None], head, along(v)))
    tracked = np.isfinite(p).all(axis=2)
    head[~tracked] = np.nan
    alive = tracked & np.isfinite(v).all(axis=2) & np.isfinite(head).all(axis=2)
    if tr.keypoints is not None:
        bb = tr.keypoints / L
        whole = np.isfinite(bb).all(axis=(2, 3))
        bb = np.where(whole[..., None, None], bb, _straight(p, head, bb.shape[2]))
    else:
        bb = _straight(p, head, STRAIGHT_POINTS)
    return Frames(times=t, position=_parked(p, alive), velocity=np.where(alive[..., None], v, 0.0),
                  heading=_parked(head, alive), backbone=_parked(bb, alive), alive=alive, body_length=L)


def _parked(x: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """Values (T, N, ...) of frames where an animal is not counted: its last counted ones (its first
    before that; zeros if never counted). Readers of run files (renderers, exporters) expect finite
    numbers everywhere; ``alive`` false is what marks the gap."""
    T, N = alive.shape
    flat = np.where(alive[..., None], x.reshape(T, N, -1), np.nan)
    held = _hold(flat)
    first = _hold(flat[::-1])[::-1]
    out = np.where(np.isfinite(held), held, first)
    return np.nan_to_num(out, nan=0.0).reshape(x.shape)


__all__ = ["Frames", "to_frames", "velocity", "heading_from_velocity", "body_length", "STRAIGHT_POINTS"]
