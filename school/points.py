"""Point agents (``body = "point"``): constant-speed fish with a turning-rate limit.

Used for quick previews, huge background schools (a level of detail) and for
checking the rule sets against their papers (Couzin et al. 2002 uses exactly
such agents). A :class:`PointGroup` has the attributes the behaviour layer
and the recorder read from any group, and reads its :class:`Commands`:

``STEADY``
    cruise at ``speed`` (m/s; NaN → the species speed), curving at a yaw rate
    ``bias·speed/L`` toward pitch ``climb``;
``TURN``
    as a swimmer's controller does: the request latches the target yaw
    ``yaw + turn`` (a TURN while turning retargets it), and the agent turns
    toward it, and pitch ``climb``, until it is reached, whatever later
    commands say;
``RAPID_START``
    unless one is running: turn toward the absolute yaw ``escape`` at the
    escape turning rate and burst to ``burst ×`` the species speed for
    ``burst_time`` s (flash expansion, 10–20 BL/s, Partridge 1982; peak turning
    rate 434–1023 °/s, Domenici et al. 2004, JEB 207:2339).

Every step the heading rotates along a great circle toward the target
direction by at most ``rate·dt``, the speed relaxes toward its target over
``speed_time`` s (outside bursts), and the centre advances by ``speed·dt``
along the new heading. Dead agents (``alive`` False) stop.

A started turn or rapid start is reported in ``event_kind``/``event_value``
for that step, with the codes of :mod:`school.vocabulary`, so the run loop
records the events of point agents and swimmers alike.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from numba import njit, prange

from .commands import RAPID_START, STEADY, TURN, Commands
from .vocabulary import EVENT_NONE, EVENT_RAPID, EVENT_TURN
from .group import POINT, check_finite

__all__ = ["PointGroup"]


@njit(cache=True, parallel=True)
def _step(pos, vel, heading, speed, alive, mode_out, esc_timer, esc_target, turn_target,
          c_mode, c_speed, c_turn, c_escape, c_climb, c_bias,
          length, base, rate, esc_rate, burst, burst_time, speed_time, max_pitch, turn_event, dt, event_kind,
          event_value):
    for i in prange(pos.shape[0]):
        event_kind[i] = EVENT_NONE
        event_value[i] = 0.0
        if not alive[i]:
            speed[i] = 0.0
            vel[i, 0] = 0.0
            vel[i, 1] = 0.0
            vel[i, 2] = 0.0
            mode_out[i] = STEADY
            continue
        hx = heading[i, 0]
        hy = heading[i, 1]
        hz = heading[i, 2]
        yaw = np.arctan2(hy, hx)
        m = c_mode[i]
        if m == RAPID_START and esc_timer[i] <= 0.0:
            esc_timer[i] = burst_time
            esc_target[i] = c_escape[i]
            speed[i] = burst * base[i]
            turn_target[i] = np.nan
            event_kind[i] = EVENT_RAPID
            event_value[i] = c_escape[i]
        elif m == TURN and esc_timer[i] <= 0.0:
            if np.isnan(turn_target[i]) and abs(c_turn[i]) >= turn_event:
                event_kind[i] = EVENT_TURN
                event_value[i] = c_turn[i]
            turn_target[i] = yaw + c_turn[i]
        escaping = esc_timer[i] > 0.0
        r = rate
        if escaping:
            ty = esc_target[i]
            tp = 0.0
            r = esc_rate
            vt = burst * base[i]
            esc_timer[i] -= dt
        else:
            vt = c_speed[i] if np.isfinite(c_speed[i]) else base[i]
            tp = min(max(c_climb[i], -max_pitch), max_pitch)
            if not np.isnan(turn_target[i]):
                ty = turn_target[i]
            else:
                dy = c_bias[i] * speed[i] / length[i] * dt
                ty = yaw + min(max(dy, -rate * dt), rate * dt)
        # target direction, then a great-circle turn of at most r·dt
        cp = np.cos(tp)
        tx = cp * np.cos(ty)
        tyv = cp * np.sin(ty)
        tz = np.sin(tp)
        c = min(max(hx * tx + hy * tyv + hz * tz, -1.0), 1.0)
        ang = np.arccos(c)
        lim = r * dt
        if ang <= lim:
            nx, ny, nz = tx, tyv, tz
        else:
            px = tx - c * hx
            py = tyv - c * hy
            pz = tz - c * hz
            pn = np.sqrt(px * px + py * py + pz * pz)
            if pn < 1e-12:  # exactly behind: turn left
                px, py, pz = -hy, hx, 0.0
                pn = np.sqrt(px * px + py * py)
                if pn < 1e-12:
                    px, py, pz, pn = 1.0, 0.0, 0.0, 1.0
            ca = np.cos(lim)
            sa = np.sin(lim)
            nx = ca * hx + sa * px / pn
            ny = ca * hy + sa * py / pn
            nz = ca * hz + sa * pz / pn
        nn = np.sqrt(nx * nx + ny * ny + nz * nz)
        nx /= nn
        ny /= nn
        nz /= nn
        if not escaping:
            speed[i] += (vt - speed[i]) * min(1.0, dt / speed_time)
        heading[i, 0] = nx
        heading[i, 1] = ny
        heading[i, 2] = nz
        vel[i, 0] = speed[i] * nx
        vel[i, 1] = speed[i] * ny
        vel[i, 2] = speed[i] * nz
        pos[i, 0] += vel[i, 0] * dt
        pos[i, 1] += vel[i, 1] * dt
        pos[i, 2] += vel[i, 2] * dt
        if escaping:
            mode_out[i] = RAPID_START
        elif not np.isnan(turn_target[i]) and ang > lim:
            mode_out[i] = TURN
        else:
            turn_target[i] = np.nan  # reached (or never turning): steady from here
            mode_out[i] = STEADY


@njit(cache=True, parallel=True)
def _straight(pos, heading, length, out):
    n = out.shape[1] - 1
    for i in prange(pos.shape[0]):
        for j in range(n + 1):
            s = (0.5 - j / n) * length[i]  # +½ L at the head … −½ L at the tail
            for a in range(3):
                out[i, j, a] = pos[i, a] + s * heading[i, a]


class PointGroup:
    """A species of point agents: a :class:`~school.group.FishGroup` of kind ``"point"``.

    Parameters
    ----------
    name : str.   n : int.
    length : float or (N,) m, body length (sets BL-scaled radii and the backbone).
    speed : float or (N,) m/s, species cruising speed (``species.speed``).
    turn_rate : float, deg/s, turning-rate limit (``species.turn_rate``).
    role : "prey" | "predator".
    position : (N, 3) m.   heading : (N, 3) unit (normalised here).
    segments : int, backbone segments drawn (n+1 points).
    escape_turn_rate : deg/s.   burst : speed multiple in a rapid start.
    burst_time : s.   speed_time : s, relaxation of speed changes.
    max_pitch : deg.   turn_event_angle : deg, smallest turn reported as a ``turn_start``
        event (point agents steer by small turns all the time; only manoeuvres are events).

    Attributes
    ----------
    position, velocity, heading : (N, 3).   yaw : (N,) rad.   alive : (N,) bool.
    length, speed, cruise_speed : (N,).   backbone : (N, segments+1, 3) m, head first.
    mode : (N,) int8, what each agent is doing.   commands : Commands.
    """

    body = "point"
    kind = "point"

    kind = POINT

    def __init__(self, name: str, n: int, length=1.0, speed=0.6, turn_rate: float = 180.0, role: str = "prey",
                 position: Optional[np.ndarray] = None, heading: Optional[np.ndarray] = None, segments: int = 8,
                 escape_turn_rate: float = 700.0, burst: float = 3.0, burst_time: float = 0.5,
                 speed_time: float = 0.5, max_pitch: float = 60.0, turn_event_angle: float = 30.0):
        self.name = name
        self.role = role
        self.n = int(n)
        self.length = np.broadcast_to(np.asarray(length, float), (n,)).copy()
        self.cruise_speed = np.broadcast_to(np.asarray(speed, float), (n,)).copy()
        self.speed = self.cruise_speed.copy()
        self.turn_rate = np.radians(turn_rate)
        self.escape_turn_rate = np.radians(escape_turn_rate)
        self.burst = float(burst)
        self.burst_time = float(burst_time)
        self.speed_time = float(speed_time)
        self.max_pitch = np.radians(max_pitch)
        self.turn_event_angle = np.radians(turn_event_angle)
        self.segments = int(segments)
        self.position = np.zeros((n, 3)) if position is None else np.array(position, float).reshape(n, 3)
        h = np.tile([1.0, 0.0, 0.0], (n, 1)) if heading is None else np.array(heading, float).reshape(n, 3)
        self.heading = h / np.linalg.norm(h, axis=1, keepdims=True)
        self.velocity = self.heading * self.speed[:, None]
        self.alive = np.ones(n, bool)
        self.mode = np.zeros(n, np.int8)
        self.commands = Commands.empty(n)
        self._esc_timer = np.zeros(n)
        self._esc_target = np.zeros(n)
        self._turn_target = np.full(n, np.nan)
        self.event_kind = np.full(n, -1, np.int8)
        self.event_value = np.zeros(n)
        self.index = -1
        self.yaw = np.zeros(n)
        self._backbone = np.zeros((n, self.segments + 1, 3))
        self._derive()

    @classmethod
    def scattered(cls, name: str, n: int, rng: np.random.Generator, radius: float, centre=(0.0, 0.0, 0.0),
                  **kw) -> "PointGroup":
        """Agents uniform in a ball of ``radius`` m with uniformly random headings."""
        u = rng.standard_normal((n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        r = radius * rng.uniform(0.0, 1.0, n) ** (1.0 / 3.0)
        h = rng.standard_normal((n, 3))
        return cls(name, n, position=np.asarray(centre, float) + u * r[:, None], heading=h, **kw)

    def _derive(self) -> None:
        """Yaw from the heading; the backbone is drawn when next read."""
        self.yaw[:] = np.arctan2(self.heading[:, 1], self.heading[:, 0])
        self._backbone_stale = True

    @property
    def backbone(self) -> np.ndarray:
        """(N, segments+1, 3) m, the straight body, head first; built only when read (frames,
        renders), not every step: for a million agents it is most of the step's memory traffic."""
        if self._backbone_stale:
            _straight(self.position, self.heading, self.length, self._backbone)
            self._backbone_stale = False
        return self._backbone

    def step(self, dt: float) -> None:
        """Advance every agent by ``dt`` s following its commands."""
        c = self.commands
        _step(self.position, self.velocity, self.heading, self.speed, self.alive, self.mode,
              self._esc_timer, self._esc_target, self._turn_target,
              np.asarray(c.mode, np.int8), np.asarray(c.speed, float), np.asarray(c.turn, float),
              np.asarray(c.escape, float), np.asarray(c.climb, float), np.asarray(c.bias, float),
              self.length, self.cruise_speed, self.turn_rate, self.escape_turn_rate, self.burst,
              self.burst_time, self.speed_time, self.max_pitch, self.turn_event_angle, float(dt), self.event_kind,
              self.event_value)
        self._derive()

    def check_finite(self, time: float) -> None:
        """Raise :class:`~school.errors.NonFiniteStateError` if an agent's position, velocity or heading is not
        finite (the backbone is drawn from the position and heading)."""
        check_finite(self.name, time, {"position": self.position, "velocity": self.velocity, "heading": self.heading})

    _STATE = ("position", "velocity", "heading", "speed", "_esc_timer", "_esc_target", "_turn_target")
    STATE = tuple(k.lstrip("_") for k in _STATE) + ("alive", "mode")

    def state_dict(self) -> dict[str, np.ndarray]:
        """Full state as float64 arrays (for checkpoints)."""
        d = {k.lstrip("_"): np.array(getattr(self, k), np.float64) for k in self._STATE}
        d["alive"] = self.alive.astype(np.float64)
        d["mode"] = self.mode.astype(np.float64)
        return d

    def load_state(self, d: dict) -> None:
        """Restore a :meth:`state_dict`."""
        for k in self._STATE:
            getattr(self, k)[...] = np.asarray(d[k.lstrip("_")], np.float64)
        self.alive[...] = np.asarray(d["alive"]) > 0.5
        self.mode[...] = np.asarray(d["mode"]).astype(np.int8)
        self._derive()
