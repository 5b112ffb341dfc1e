"""What a group of fish offers: the one protocol that swimmers and point agents share.

A group holds every fish of one species as a structure of arrays. The
simulation steps it, the behaviour engine reads its state and writes its
``commands``, the recorder writes its frames. Code that must treat the two
kinds differently asks ``group.kind`` (:data:`SWIMMER` or :data:`POINT`),
never which attributes happen to exist.

Shapes: N fish, P backbone points (segments + 1).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .commands import Commands
from .errors import NonFiniteStateError

SWIMMER = "swimmer"  # a Gates body: controllers, kinematics, propulsion (school.simulation.Group)
POINT = "point"      # a constant-speed agent with a turning-rate limit (school.points.PointGroup)
KINDS = (SWIMMER, POINT)


@runtime_checkable
class FishGroup(Protocol):
    """The attributes and methods every group has.

    Attributes
    ----------
    kind : str
        :data:`SWIMMER` or :data:`POINT`.
    name, role : str
        Species name; ``"prey"`` or ``"predator"``.
    n : int
        Fish count N.
    index : int
        Position in :attr:`school.simulation.Simulation.groups` (set by ``Simulation.add``).
    length : (N,) m · position, velocity, heading : (N, 3) m, m/s, unit · yaw : (N,) rad
    alive : (N,) bool · mode : (N,) int8 codes of :data:`school.vocabulary.MODE_NAMES`
    backbone : (N, P, 3) m, head first
    commands : Commands
        Written by the behaviour engine, the script or the driver; read by ``step``.
    event_kind, event_value : (N,) int8, float
        The event each fish began in the last step (:data:`school.vocabulary.EVENT_NONE` if none).
    """

    kind: str
    name: str
    role: str
    n: int
    index: int
    length: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    heading: np.ndarray
    yaw: np.ndarray
    alive: np.ndarray
    commands: Commands
    event_kind: np.ndarray
    event_value: np.ndarray

    @property
    def mode(self) -> np.ndarray: ...

    @property
    def backbone(self) -> np.ndarray: ...

    def step(self, dt: float) -> None:
        """Advance every fish by ``dt`` s following ``commands``; set ``event_kind``/``event_value``."""

    def check_finite(self, time: float) -> None:
        """Raise :class:`~school.errors.NonFiniteStateError` if any recorded quantity of a fish is NaN or inf."""

    def state_dict(self) -> dict[str, np.ndarray]:
        """Full double-precision state, for checkpoints."""

    def load_state(self, d: dict[str, np.ndarray]) -> None:
        """Restore a :meth:`state_dict`."""




def check_finite(name: str, time: float, arrays: dict[str, np.ndarray]) -> None:
    """Raise :class:`~school.errors.NonFiniteStateError` naming the first fish with a NaN or inf.

    ``arrays`` maps a quantity's name to its (N, ...) array. One reduction per array: only a bad
    step pays for the search (a finite sum can overflow to inf, which the search then clears).
    """
    for what, a in arrays.items():
        if np.isfinite(a.sum()):
            continue
        ok = np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
        if not ok.all():
            raise NonFiniteStateError(name, int(np.flatnonzero(~ok)[0]), time, what)


__all__ = ["FishGroup", "SWIMMER", "POINT", "KINDS", "check_finite"]
