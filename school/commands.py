"""The command array: the one interface between behaviour and bodies.

Every step, each fish of a group reads one row of its group's
:class:`Commands`. The behaviour layer (or a script, or the driving mode)
writes it; the body layer never knows why.

Semantics, per fish
-------------------
``mode``
    ``STEADY`` (0): cruise with the travelling wave. ``TURN`` (1): start (or
    retarget) a turn by ``turn`` radians from the current heading.
    ``RAPID_START`` (2): start a C-start toward the absolute yaw ``escape``
    unless one is already running. A manoeuvre in progress finishes before a
    later ``STEADY`` takes effect. ``TURN`` and ``RAPID_START`` are requests:
    the controller reads them every step, so writers leave them set only for
    as long as they mean them (scripts set them for one step).
``speed``
    Target speed, m/s. ``NaN`` means "use ``frequency``".
``frequency``
    Tail-beat frequency, Hz, used when ``speed`` is ``NaN``.
``turn``
    Heading change, rad, positive = counter-clockwise seen from +z.
``escape``
    Absolute escape yaw, rad (rapid start).
``climb``
    Commanded climb (pitch) angle, rad, positive = up.
``strength``
    0..1, scales the bend of turns and rapid starts.
``bias``
    Curvature bias of steady swimming, in units of 1/L (positive =
    counter-clockwise). Turns the fish gently while it cruises.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .vocabulary import MODE_NAMES, RAPID_START, STEADY, TURN  # noqa: F401  (modes are part of the interface)


@dataclass
class Commands:
    """Structure of arrays, one entry per fish. Shapes (N,)."""

    mode: np.ndarray
    speed: np.ndarray
    frequency: np.ndarray
    turn: np.ndarray
    escape: np.ndarray
    climb: np.ndarray
    strength: np.ndarray
    bias: np.ndarray

    @classmethod
    def empty(cls, n: int, frequency: float = 0.0) -> "Commands":
        """Steady swimming at ``frequency`` Hz for ``n`` fish."""
        return cls(
            mode=np.zeros(n, np.int8),
            speed=np.full(n, np.nan),
            frequency=np.full(n, float(frequency)),
            turn=np.zeros(n),
            escape=np.zeros(n),
            climb=np.zeros(n),
            strength=np.ones(n),
            bias=np.zeros(n),
        )

    def __len__(self) -> int:
        return self.mode.shape[0]

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def take(self, index: np.ndarray) -> "Commands":
        """A copy holding the rows ``index`` (for permutations and subsets)."""
        return Commands(**{k: v[index].copy() for k, v in self.arrays().items()})
