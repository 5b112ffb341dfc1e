"""Measurements of swimming that tests, the demo and benchmarks share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .simulation import Simulation
from .species import Body


@dataclass
class SteadySwim:
    """Result of :func:`steady_swim`. Speeds m/s, excursions m."""

    speed: float            # mean surge speed over the last tail beats
    strouhal: float         # f·A/U, A the peak-to-peak tail excursion
    slip: float             # U/V, V = λ·f the wave speed
    tail_excursion: float   # peak-to-peak lateral excursion of the tail tip
    head_excursion: float   # half of the head's peak-to-peak lateral excursion
    time: np.ndarray        # (T,) s
    surge: np.ndarray       # (T,) m/s
    yaw: np.ndarray         # (T,) rad


def lateral_excursion(points: np.ndarray, com: np.ndarray) -> float:
    """Peak-to-peak sideways excursion of ``points`` (T,3) about the straight
    line fitted through ``com`` (T,3), in the horizontal plane."""
    d = com[-1, :2] - com[0, :2]
    d = d / np.linalg.norm(d)
    lat = np.array([-d[1], d[0]])
    y = (points[:, :2] - com[0, :2]) @ lat
    # remove any slow drift of the path so only the oscillation counts
    t = np.arange(len(y))
    y = y - np.polyval(np.polyfit(t, y, 2), t)
    return float(y.max() - y.min())


def steady_swim(frequency: float = 5.0, length: float = 0.3, propulsion: str = "carangiform",
                duration: float = 6.0, dt: float = 0.002, body: Body | None = None,
                average: float = 1.0) -> SteadySwim:
    """Swim one fish from rest at ``frequency`` Hz and measure the last ``average`` s."""
    body = body or Body(length=length, propulsion=propulsion)
    sim = Simulation(dt=dt)
    g = sim.add_group("fish", body, 1, length=length)
    g.commands.frequency[:] = frequency
    steps = int(round(duration / dt))
    keep = int(round(average / dt))
    t = np.empty(steps)
    surge = np.empty(steps)
    yaw = np.empty(steps)
    head = np.empty((keep, 3))
    tail = np.empty((keep, 3))
    com = np.empty((keep, 3))
    for i in range(steps):
        sim.step()
        t[i], surge[i], yaw[i] = sim.time, g.surge[0], g.yaw[0]
        j = i - (steps - keep)
        if j >= 0:
            head[j], tail[j], com[j] = g.backbone[0, 0], g.backbone[0, -1], g.position[0]
    u = float(surge[-keep:].mean())
    a_tail = lateral_excursion(tail, com)
    a_head = 0.5 * lateral_excursion(head, com)
    v_wave = body.wavelength * length * frequency
    return SteadySwim(u, frequency * a_tail / u if u > 0 else np.inf, u / v_wave if v_wave > 0 else 0.0,
                      a_tail, a_head, t, surge, yaw)
