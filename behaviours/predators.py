"""Predators: target choice, pursuit with a sprint, and captures.

A predator (``role = "predator"``) hunts between ``predator.start`` and
``predator.stop``. It swims at ``cruise`` toward its target (nearest prey,
most isolated prey, or the school centre), sprints at ``sprint_speed`` for
``sprint_time`` once within ``sprint_distance`` of it, then cruises straight
on for ``rest_time`` (so it makes passes through the school). Live prey
within ``capture_radius`` of its snout are caught, one per
``handling_time``: the prey's ``alive`` goes False and a capture event is
recorded. Lengths are in the predator's body lengths.

All work is whole-array numpy over (M predators × N prey); M is small.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["PredatorState", "snout", "isolation", "choose_targets", "pursue", "captures"]


@dataclass
class PredatorState:
    """Per-predator state, shapes (M,), times in s (−inf: never)."""

    sprint_start: np.ndarray
    rest_until: np.ndarray
    last_capture: np.ndarray

    @classmethod
    def new(cls, m: int) -> "PredatorState":
        return cls(np.full(m, -np.inf), np.full(m, -np.inf), np.full(m, -np.inf))


def snout(position: np.ndarray, heading: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Snout positions (M, 3) m: half a body length ahead of the centre."""
    return position + 0.5 * length[:, None] * heading


def isolation(prey_pos: np.ndarray) -> np.ndarray:
    """Distance (N,) m from each prey to its nearest other prey (inf if alone)."""
    if prey_pos.shape[0] < 2:
        return np.full(prey_pos.shape[0], np.inf)
    d, _ = cKDTree(prey_pos).query(prey_pos, k=2)
    return d[:, 1]


def choose_targets(pred_pos, pred_len, prey_pos, prey_vel, mode: str, detection: float):
    """Aim points of the predators.

    Parameters
    ----------
    pred_pos : (M, 3) m.   pred_len : (M,) m.
    prey_pos, prey_vel : (N, 3) live prey of every prey species.
    mode : "nearest" | "isolated" | "centre".
    detection : BL of predator; "isolated" and "centre" only consider prey
        this close (if none is, the nearest prey / all prey).

    Returns
    -------
    target : (M,) int, prey index (−1 for the centre or no prey).
    point : (M, 3) m, position aimed at.   aim_vel : (M, 3) m/s, its velocity.
    dist : (M,) m, distance to it (inf without prey).
    """
    m = pred_pos.shape[0]
    target = np.full(m, -1)
    point = pred_pos.copy()
    aim_vel = np.zeros((m, 3))
    dist = np.full(m, np.inf)
    if prey_pos.shape[0] == 0 or m == 0:
        return target, point, aim_vel, dist
    d = np.linalg.norm(prey_pos[None, :, :] - pred_pos[:, None, :], axis=2)  # (M, N)
    near = d <= (detection * pred_len)[:, None]
    if mode == "nearest":
        target = np.argmin(d, axis=1)
    elif mode == "isolated":
        iso = isolation(prey_pos)
        score = np.where(near, iso[None, :], -np.inf)
        target = np.where(near.any(axis=1), np.argmax(score, axis=1), np.argmin(d, axis=1))
    elif mode == "centre":
        w = np.where(near.any(axis=1)[:, None], near, True).astype(float)
        point = (w @ prey_pos) / w.sum(axis=1)[:, None]
        aim_vel = (w @ prey_vel) / w.sum(axis=1)[:, None]
        return target, point, aim_vel, np.linalg.norm(point - pred_pos, axis=1)
    else:
        raise ValueError(f"unknown predator target {mode!r}")
    return target, prey_pos[target], prey_vel[target], d[np.arange(m), target]


def pursue(pred_pos, pred_heading, pred_len, point, aim_vel, dist, cfg, state: PredatorState, time: float):
    """Desired velocity (M, 3) m/s and sprint flags (M,) of the predators.

    Updates ``state`` (sprint start, rest). The aim leads a moving target by
    the time the sprint would take to cover the gap (at most 1 s).
    """
    hunting = (time >= cfg.start) & (cfg.stop is None or time < cfg.stop)
    ended = np.isfinite(state.sprint_start) & (time - state.sprint_start >= cfg.sprint_time)
    ended &= state.rest_until < state.sprint_start
    state.rest_until[ended] = state.sprint_start[ended] + cfg.sprint_time + cfg.rest_time
    resting = time < state.rest_until
    sprinting = time - state.sprint_start < cfg.sprint_time
    go = hunting & ~resting & ~sprinting & np.isfinite(dist) & (dist < cfg.sprint_distance * pred_len)
    state.sprint_start[go] = time
    sprinting |= go
    chase = hunting & ~resting & np.isfinite(dist)
    speed = np.where(sprinting, cfg.sprint_speed, cfg.cruise) * pred_len
    lead = np.minimum(dist / np.maximum(speed, 1e-12), 1.0)
    aim = point + lead[:, None] * aim_vel - pred_pos
    n = np.linalg.norm(aim, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        toward = np.where(n > 0.0, aim / n, pred_heading)
    direction = np.where(chase[:, None], toward, pred_heading)
    return direction * speed[:, None], sprinting & chase


def captures(pred_snout, pred_len, prey_pos, radius: float, ready: np.ndarray):
    """Prey caught now.

    Parameters
    ----------
    pred_snout : (M, 3) m.   pred_len : (M,) m.   prey_pos : (N, 3) live prey.
    radius : BL of predator.   ready : (M,) bool, predators able to catch.

    Returns
    -------
    pred : (C,) int, prey : (C,) int — each predator takes its nearest prey in
    reach; a prey reached by two goes to the first.
    """
    if prey_pos.shape[0] == 0 or pred_snout.shape[0] == 0:
        return np.zeros(0, int), np.zeros(0, int)
    d = np.linalg.norm(prey_pos[None, :, :] - pred_snout[:, None, :], axis=2)
    j = np.argmin(d, axis=1)
    hit = ready & (d[np.arange(d.shape[0]), j] <= radius * pred_len)
    pred = np.flatnonzero(hit)
    prey = j[pred]
    _, first = np.unique(prey, return_index=True)
    keep = np.sort(first)
    return pred[keep], prey[keep]
