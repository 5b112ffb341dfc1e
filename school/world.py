"""The world the fish swim in: the ``[world]`` table, its bounds and its obstacles.

One type per shape, used everywhere: these classes are the config schema
(:class:`school.config.Scenario` holds a :class:`World`), the geometry the
behaviour rules avoid (``behaviours.rules``), what the renderer draws
(``school.viz``) and what the exporters write (``school.export``).

Obstacles are told apart by their ``kind`` key (a pydantic discriminated
union, :data:`Obstacle`). A new kind is one class here, with a
``kind: Literal["<name>"]`` field, listed in :data:`OBSTACLE_KINDS`; a table
without ``kind`` is a sphere, as before kinds existed.

Example
-------
>>> w = World.model_validate({"bounds": {"min": [-5, -5, -2], "max": [5, 5, 2]},
...                           "obstacles": [{"kind": "sphere", "center": [1, 0, 0], "radius": 0.5}]})
>>> w.obstacles[0].radius, w.bounds.max
(0.5, (5.0, 5.0, 2.0))
>>> centres, radii = w.spheres()
>>> centres.shape, radii.tolist()
((1, 3), [0.5])
"""

from __future__ import annotations

from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from .species import Strict

__all__ = ["Vec3", "MAX_COORD", "check_point", "Box", "Sphere", "OBSTACLE_KINDS", "Obstacle", "World"]

Vec3 = tuple[float, float, float]

# m: the largest coordinate of a place in the world. Frames are float32 (largest 3.4e38), so a
# position up to 1e38 plus any layout's extent (1e5 m) and any motion (100 m/s for 1e7 s) stays finite.
MAX_COORD = 1.0e38


def check_point(v: Vec3) -> Vec3:
    """``v`` if every coordinate lies within ±:data:`MAX_COORD`; else a ValueError in config terms."""
    bad = next((x for x in v if not abs(x) <= MAX_COORD), None)
    if bad is not None:
        raise ValueError(f"{bad!r} m is beyond what the run file's float32 frames hold "
                         f"(allowed: |x| <= {MAX_COORD:g} m on every axis)")
    return v


class Box(Strict):
    """An axis-aligned box, m: corners ``min`` and ``max``; the world's bounds."""

    min: Vec3
    max: Vec3

    @field_validator("min", "max")
    @classmethod
    def _in_range(cls, v):
        return check_point(v)

    @model_validator(mode="after")
    def _order(self) -> "Box":
        if any(a >= b for a, b in zip(self.min, self.max)):
            raise ValueError("min must be below max on every axis (allowed: min < max)")
        return self


class Sphere(Strict):
    """A solid sphere: ``center`` (3,) m, ``radius`` m."""

    kind: Literal["sphere"] = "sphere"
    center: Vec3 = (0.0, 0.0, 0.0)
    radius: float = Field(1.0, gt=0.0, le=1.0e4, description="m")

    @field_validator("center")
    @classmethod
    def _in_range(cls, v):
        return check_point(v)


# Every obstacle class, by its ``kind``.
OBSTACLE_KINDS: dict[str, type[Strict]] = {"sphere": Sphere}


def _kind(v) -> Optional[str]:
    """The ``kind`` of a raw table or a built obstacle; None for anything else (pydantic: not a table)."""
    if isinstance(v, dict):
        return v.get("kind", "sphere")
    return getattr(v, "kind", None)


Obstacle = Annotated[Union[tuple(Annotated[c, Tag(k)] for k, c in OBSTACLE_KINDS.items())], Discriminator(_kind)]


class World(Strict):
    """``[world]``: the water and what is in it.

    ``bounds``: the world box; the containment rule pulls fish back inside it
    and the obstacles rule avoids its faces. ``obstacles``: solid obstacles,
    avoided by look-ahead and drawn by the renderer.
    """

    water_density: float = Field(1000.0, ge=0.0, le=5000.0, description="kg/m³; 0 = no fluid (a physics check)")
    bounds: Optional[Box] = None
    obstacles: list[Obstacle] = Field(default_factory=list)

    def spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """The sphere obstacles as arrays: centres (S, 3) m and radii (S,) m."""
        s = [o for o in self.obstacles if o.kind == "sphere"]
        return np.array([o.center for o in s], float).reshape(-1, 3), np.array([o.radius for o in s], float)
