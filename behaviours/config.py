"""The ``[behaviour]`` table of a scenario, as validated pydantic models.

Lengths are in body lengths (BL) of the fish that applies the rule, speeds
in BL/s, angles in degrees, times in seconds, unless a name or description
says otherwise. The geometry the rules avoid (bounds and sphere obstacles)
is the scenario's ``[world]`` table, in metres (:meth:`World.from_scenario`).

A species may get its own parameters under ``[behaviour.species.<name>]``
(:class:`SpeciesBehaviour`) with the keys ``model``, ``reynolds``,
``couzin``, ``arbiter``, ``predator``, ``point``; the keys it sets override
the global ones, key by key (:meth:`BehaviourConfig.for_species`).

Example
-------
>>> cfg = BehaviourConfig.model_validate({"model": "couzin", "couzin": {"orientation_width": 2}})
>>> cfg.couzin.repulsion, cfg.couzin.field_of_view
(1.0, 270.0)
>>> cfg = BehaviourConfig.model_validate({"model": "couzin", "couzin": {"orientation_width": 2},
...                                       "species": {"sprat": {"couzin": {"noise": 0.1}}}})
>>> cfg.for_species("sprat").couzin.noise, cfg.for_species("sprat").couzin.orientation_width
(0.1, 2.0)
"""

from __future__ import annotations

from typing import Literal, Optional

from pydantic import ConfigDict, Field, model_validator

from school.species import Strict

__all__ = [
    "BehaviourConfig", "SpeciesBehaviour", "PointAgent", "World", "Sphere", "Box",
    "ReynoldsConfig", "CouzinConfig", "ArbiterConfig", "PredatorConfig", "NeighbourConfig",
    "cross_check",
]

Vec3 = tuple[float, float, float]


class _Table(Strict):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


# --------------------------------------------------------------------------- world

class Sphere(_Table):
    """A spherical obstacle, avoided by look-ahead."""

    centre: Vec3 = Field(description="m")
    radius: float = Field(gt=0.0, description="m")


class Box(_Table):
    """An axis-aligned box, m: ``min`` and ``max`` corners."""

    min: Vec3
    max: Vec3

    @model_validator(mode="after")
    def _order(self) -> "Box":
        if any(a >= b for a, b in zip(self.min, self.max)):
            raise ValueError("box: every min must be below its max")
        return self


class World(_Table):
    """Scene geometry the rules see, m.

    ``bounds``: the world box. The containment rule pulls fish back inside
    it, and the obstacles rule avoids its faces as walls, by look-ahead.
    ``spheres``: spherical obstacles (obstacles rule).
    """

    bounds: Optional[Box] = None
    spheres: list[Sphere] = Field(default_factory=list)

    @classmethod
    def from_scenario(cls, world) -> "World":
        """The geometry of a scenario's ``[world]`` table (``school.config.WorldConfig``)."""
        if world is None:
            return cls()
        if isinstance(world, World):
            return world
        b = getattr(world, "bounds", None)
        return cls(bounds=None if b is None else Box(min=tuple(b.min), max=tuple(b.max)),
                   spheres=[Sphere(centre=tuple(o.center), radius=o.radius)
                            for o in getattr(world, "obstacles", []) if o.kind == "sphere"])


# --------------------------------------------------------------------------- rules

class Separation(_Table):
    """Steer away from neighbours closer than ``radius``: push Σ −r̂·(radius/d − 1), capped at ``cap``."""

    weight: float = Field(2.0, ge=0.0)
    radius: float = Field(1.5, gt=0.0, description="BL")
    cap: float = Field(3.0, gt=0.0, description="largest push, in weights")


class Alignment(_Table):
    """Match the mean velocity of neighbours within ``radius``."""

    weight: float = Field(1.0, ge=0.0)
    radius: float = Field(2.5, gt=0.0, description="BL")


class Cohesion(_Table):
    """Steer toward the centroid of neighbours within ``radius``."""

    weight: float = Field(0.8, ge=0.0)
    radius: float = Field(5.0, gt=0.0, description="BL")


class Flee(_Table):
    """Steer away from predators within ``radius``; stronger when close and approaching."""

    weight: float = Field(4.0, ge=0.0)
    radius: float = Field(8.0, gt=0.0, description="BL, detection radius")
    approach_gain: float = Field(1.0, ge=0.0, description="extra strength per cruise speed of closing speed")
    rear_detection: float = Field(0.5, gt=0.0, le=1.0, description="share of the radius for a predator in the blind sector")


class Obstacles(_Table):
    """Look-ahead avoidance of the world's sphere obstacles and of the faces of its bounds."""

    weight: float = Field(5.0, ge=0.0)
    lookahead: float = Field(1.5, gt=0.0, description="s of travel at cruise speed (plus one BL)")
    margin: float = Field(1.5, ge=0.0, description="BL of clearance of the centre of mass from surfaces (the head reaches ½ BL ahead)")


class Containment(_Table):
    """Soft pull back inside the world bounds, growing over ``margin`` inside the edge."""

    weight: float = Field(3.0, ge=0.0)
    margin: float = Field(3.0, gt=0.0, description="BL")


class Goal(_Table):
    """Follow ``waypoints`` (m) in order; each fish moves on once it is within
    ``arrive`` m of its waypoint or has passed it."""

    weight: float = Field(0.6, ge=0.0)
    waypoints: list[Vec3] = Field(default_factory=list, description="m")
    loop: bool = True
    arrive: float = Field(1.0, gt=0.0, description="m")


class Wander(_Table):
    """Smooth random steering: an Ornstein–Uhlenbeck vector of correlation ``time``."""

    weight: float = Field(0.3, ge=0.0)
    time: float = Field(2.0, gt=0.0, description="s")
    vertical: float = Field(0.3, ge=0.0, le=1.0, description="share of the noise in z")


class Cruise(_Table):
    """Pull the speed toward the fish's preferred cruising speed (``arbiter.speed``)."""

    weight: float = Field(1.0, ge=0.0)


class ReynoldsConfig(_Table):
    """Reynolds 1987 rule set: prioritised sum, budget ``max_steer`` cruise speeds.

    Priority (registry order): obstacles, containment, flee, separation >
    alignment, cruise > cohesion, goal, wander.
    """

    field_of_view: float = Field(300.0, gt=0.0, le=360.0, description="deg")
    k_nearest: int = Field(16, ge=0, le=256, description="topological limit on neighbours (Heras et al. 2019: 8–22 interact); 0: every neighbour in the radii")
    max_steer: float = Field(0.6, gt=0.0, description="steering budget, in cruise speeds")
    separation: Separation = Field(default_factory=Separation)
    alignment: Alignment = Field(default_factory=Alignment)
    cohesion: Cohesion = Field(default_factory=Cohesion)
    flee: Flee = Field(default_factory=Flee)
    obstacles: Obstacles = Field(default_factory=Obstacles)
    containment: Containment = Field(default_factory=Containment)
    goal: Goal = Field(default_factory=Goal)
    wander: Wander = Field(default_factory=Wander)
    cruise: Cruise = Field(default_factory=Cruise)


class CouzinConfig(_Table):
    """Couzin et al. 2002 zonal model (contract keys). Lengths in BL.

    Defaults are the paper's parameters (r_r = 1, α = 270°, θ = 40°/s,
    σ = 0.05 rad) with Δr_o and Δr_a in the polarized range.
    """

    repulsion: float = Field(1.0, gt=0.0, description="r_r, BL")
    orientation_width: float = Field(10.0, ge=0.0, description="Δr_o, BL")
    attraction_width: float = Field(14.0, ge=0.0, description="Δr_a, BL")
    field_of_view: float = Field(270.0, gt=0.0, le=360.0, description="α, deg")
    turn_rate: float = Field(40.0, gt=0.0, description="θ, deg/s")
    noise: float = Field(0.05, ge=0.0, description="σ, rad")


class ArbiterConfig(_Table):
    """Desired velocity → body command (steady / turn / rapid start)."""

    speed: float = Field(2.0, gt=0.0, description="preferred cruising speed, BL/s (swimmers; point agents use species.speed)")
    min_speed: float = Field(0.5, ge=0.0, description="BL/s")
    max_speed: float = Field(4.0, gt=0.0, description="BL/s, outside rapid starts")
    turn_threshold: float = Field(30.0, ge=0.0, le=180.0, description="deg of heading error above which a TURN is requested")
    steer_time: Optional[float] = Field(None, gt=0.0, description="s in which steady curvature closes the heading error (default: 0.5 s for reynolds; the behaviour period for couzin, whose turn_rate already limits each update)")
    max_bias: float = Field(0.8, ge=0.0, description="largest steady curvature bias, 1/L")
    strength_angle: float = Field(90.0, gt=0.0, le=180.0, description="deg of heading error giving a full-strength turn")
    min_strength: float = Field(0.3, ge=0.0, le=1.0)
    max_climb: float = Field(30.0, ge=0.0, le=89.0, description="deg")
    startle: float = Field(3.0, ge=0.0, description="BL: a predator closer than this (perceived) triggers a rapid start")
    refractory: float = Field(1.5, ge=0.0, description="s between two rapid starts of one fish")
    escape_angle: tuple[float, float] = Field((90.0, 180.0), description="deg from the threat, range of escapes away")
    escape_away: float = Field(0.85, ge=0.0, le=1.0, description="share of escapes inside escape_angle (others 30°–90°)")
    speed_jitter: float = Field(0.05, ge=0.0, le=0.5, description="relative sd of each fish's preferred speed")
    gait_jitter: float = Field(0.05, ge=0.0, le=0.3, description="relative sd of each swimmer's tail amplitude")

    @model_validator(mode="after")
    def _ranges(self) -> "ArbiterConfig":
        lo, hi = self.escape_angle
        if not 0.0 <= lo <= hi <= 180.0:
            raise ValueError("escape_angle must be [lo, hi] degrees (allowed: 0 <= lo <= hi <= 180)")
        if self.min_speed > self.max_speed:
            raise ValueError("min_speed must not exceed max_speed (allowed: min_speed <= max_speed)")
        return self


class PredatorConfig(_Table):
    """Pursuit by ``role = "predator"`` species. Lengths in predator BL."""

    target: Literal["nearest", "isolated", "centre"] = "nearest"
    detection: float = Field(20.0, gt=0.0, description="BL: prey farther than this are not chosen (centre: all)")
    cruise: float = Field(1.0, gt=0.0, description="BL/s between attacks")
    sprint_speed: float = Field(4.0, gt=0.0, description="BL/s")
    sprint_distance: float = Field(4.0, ge=0.0, description="BL from the target at which the sprint starts")
    sprint_time: float = Field(1.5, gt=0.0, description="s")
    rest_time: float = Field(3.0, ge=0.0, description="s of straight cruising after a sprint (a pass)")
    capture_radius: float = Field(0.25, ge=0.0, description="BL from the snout")
    handling_time: float = Field(1.0, ge=0.0, description="s after a capture before the next")
    start: float = Field(0.0, ge=0.0, description="s: hunting starts")
    stop: Optional[float] = Field(None, ge=0.0, description="s: hunting stops (the predator cruises on)")


class NeighbourConfig(_Table):
    k_max: int = Field(32, ge=1, le=4096, description="initial neighbour buffer per fish (grows on overflow)")


# --------------------------------------------------------------------------- top level

Model = Literal["none", "reynolds", "couzin"]


class SpeciesBehaviour(_Table):
    """Per-species ``behaviour`` sub-table: the keys set here override the global table."""

    model: Optional[Model] = None
    reynolds: Optional[ReynoldsConfig] = None
    couzin: Optional[CouzinConfig] = None
    arbiter: Optional[ArbiterConfig] = None
    predator: Optional[PredatorConfig] = None
    point: Optional[PointAgent] = None


class PointAgent(_Table):
    """``body = "point"`` species: constant-speed agents with a turning-rate limit.

    Their cruising speed is ``species.speed`` (else ``species.initial.speed``),
    m/s, and their pitch limit ``species.climb.max_pitch``.
    """

    turn_rate: float = Field(180.0, gt=0.0, le=7200.0, description="deg/s, turning-rate limit")
    escape_turn_rate: float = Field(700.0, gt=0.0, le=7200.0, description="deg/s in a rapid start (Domenici et al. 2004: 434–1023)")
    burst: float = Field(3.0, ge=1.0, le=20.0, description="speed multiple of a rapid start")
    burst_time: float = Field(0.5, gt=0.0, le=10.0, description="s")
    speed_time: float = Field(0.5, gt=0.0, le=100.0, description="s, relaxation of speed changes")


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


class BehaviourConfig(_Table):
    """The ``[behaviour]`` table.

    ``model``: ``"none"`` leaves commands to the script, ``"reynolds"`` or ``"couzin"``.
    ``rate``: Hz at which behaviour updates (≤ physics rate; a reaction time).
    ``species``: per-species overrides, ``[behaviour.species.<name>]``.
    """

    model: Model = "none"
    rate: float = Field(10.0, gt=0.0, le=10000.0, description="Hz")
    neighbours: NeighbourConfig = Field(default_factory=NeighbourConfig)
    reynolds: ReynoldsConfig = Field(default_factory=ReynoldsConfig)
    couzin: CouzinConfig = Field(default_factory=CouzinConfig)
    arbiter: ArbiterConfig = Field(default_factory=ArbiterConfig)
    predator: PredatorConfig = Field(default_factory=PredatorConfig)
    point: PointAgent = Field(default_factory=PointAgent)
    species: dict[str, SpeciesBehaviour] = Field(default_factory=dict)

    def for_species(self, name: str) -> "BehaviourConfig":
        """This table with ``[behaviour.species.<name>]`` laid over it (``species`` emptied)."""
        own = self.species.get(name)
        base = self.model_dump(exclude={"species"})
        if own is not None:
            base = _merge(base, own.model_dump(exclude_unset=True))
        return BehaviourConfig.model_validate(base)

    @property
    def active(self) -> bool:
        """Whether any species runs a rule set."""
        return self.model != "none" or any(s.model not in (None, "none") for s in self.species.values())


def cross_check(scenario, file: str) -> list[str]:
    """Problems of ``[behaviour]`` that need the rest of the scenario, one line each.

    ``FILE: key: problem (allowed: ...)``, as :func:`school.config.parse_config` reports them.
    """
    b = getattr(scenario, "behaviour", None)
    if not isinstance(b, BehaviourConfig):
        return []
    names = [s.name for s in scenario.species]
    out = []
    for name in b.species:
        if name not in names:
            out.append(f"{file}: behaviour.species.{name}: no species {name!r} (allowed: {', '.join(names)})")
    if b.active and b.rate * scenario.simulation.dt > 1.0 + 1e-9:
        out.append(f"{file}: behaviour.rate: {b.rate:g} Hz is above the physics rate 1/dt = "
                   f"{1.0 / scenario.simulation.dt:g} Hz (allowed: <= {1.0 / scenario.simulation.dt:g})")
    return out
