"""Rule kernels, the prioritised sum, the arbiter and point agents, on hand-solvable cases
(issue 4: "each rule is a small, separately testable function")."""

import numpy as np
import pytest

from behaviours.arbiter import ArbiterState, arbitrate, escape_yaw, wrap
from behaviours.config import ArbiterConfig
from behaviours.couzin import limit_turn, zonal_direction
from behaviours.neighbours import neighbours
from behaviours.reynolds import prioritised_sum, rule_order
from behaviours.rules import (RULES, RuleContext, alignment_kernel, cohesion_kernel, containment_kernel, flee_kernel, goal_kernel,
                              separation_kernel, sphere_kernel, wander_update)
from school.commands import RAPID_START, STEADY, TURN, Commands
from school.points import PointGroup

X = np.array([1.0, 0.0, 0.0])


def pair(d):
    pos = np.array([[0.0, 0, 0], [d, 0, 0]])
    nl = neighbours(pos, 10.0)
    return pos, nl


def test_separation_pushes_apart_harder_when_closer():
    out = {}
    for d in (0.3, 0.6, 0.9, 1.1):
        pos, nl = pair(d)
        o = np.zeros((2, 3))
        separation_kernel(pos, np.ones(2), nl.index, nl.count, 1.0, np.ones(2), 100.0, o)
        out[d] = o[0, 0]
    assert out[0.3] < out[0.6] < out[0.9] < 0 and out[1.1] == 0.0
    assert out[0.6] == pytest.approx(-(1 / 0.6 - 1))


def test_alignment_and_cohesion():
    pos, nl = pair(1.0)
    vel = np.array([[1.0, 0, 0], [0.0, 1.0, 0]])
    o = np.zeros((2, 3))
    alignment_kernel(pos, vel, np.ones(2), nl.index, nl.count, 2.0, 0.5, o)
    assert np.allclose(o[0], 0.5 * (vel[1] - vel[0]))
    o[:] = 0
    cohesion_kernel(pos, np.ones(2), nl.index, nl.count, 2.0, np.ones(2), o)
    assert np.allclose(o[0], [0.5, 0, 0]) and np.allclose(o[1], [-0.5, 0, 0])


def test_flee_is_stronger_when_close_and_approaching():
    """Issue 4: flee from predators inside the detection radius, stronger when close and approaching."""
    pos = np.zeros((1, 3))
    head = np.array([X])

    def push(d, closing):
        o = np.zeros((1, 3))
        flee_kernel(pos, np.zeros((1, 3)), head, np.ones(1), np.array([[d, 0.0, 0]]),
                    np.array([[-closing, 0.0, 0]]), 8.0, -1.0, 0.5, 1.0, np.ones(1), np.ones(1), o)
        return np.linalg.norm(o[0]), o[0]

    assert push(2.0, 0.0)[0] > push(6.0, 0.0)[0] > 0.0
    assert push(6.0, 1.0)[0] > push(6.0, 0.0)[0]
    assert push(9.0, 1.0)[0] == 0.0
    assert push(2.0, 0.0)[1][0] < 0  # away from the predator


def test_sphere_is_avoided_by_look_ahead_before_contact():
    """Obstacle avoidance acts while the fish is still far outside the sphere, and pushes sideways."""
    pos = np.array([[0.0, 0.1, 0]])
    o = np.zeros((1, 3))
    sphere_kernel(pos, np.array([X]), np.ones(1), np.array([5.0]), np.array([[4.0, 0, 0]]), np.array([1.0]),
                  0.5, np.ones(1), o)
    assert o[0, 1] > 0 and abs(o[0, 0]) < 1e-12  # 2.5 m from the surface, steering to +y
    o[:] = 0
    sphere_kernel(pos, np.array([-X]), np.ones(1), np.array([5.0]), np.array([[4.0, 0, 0]]), np.array([1.0]),
                  0.5, np.ones(1), o)
    assert not o.any()  # swimming away: nothing to avoid


def test_containment_pulls_back_inside_the_margin():
    pos = np.array([[9.5, 0, 0], [0.0, 0, 0]])
    o = np.zeros((2, 3))
    containment_kernel(pos, np.array([X, X]), np.ones(2), np.full(3, -10.0), np.full(3, 10.0), 2.0, np.ones(2), o)
    assert o[0, 0] < 0 and not o[1].any()


def test_goal_moves_on_to_the_next_waypoint():
    wp = np.array([[5.0, 0, 0], [5.0, 5, 0]])
    target = np.zeros(2, np.int64)
    o = np.zeros((2, 3))
    goal_kernel(np.array([[0.0, 0, 0], [4.5, 0, 0]]), wp, True, 1.0, target, np.ones(2), o)
    assert target.tolist() == [0, 1]
    assert np.allclose(o[0], X) and np.allclose(o[1], np.array([0.5, 5.0, 0]) / np.hypot(0.5, 5.0))


def test_wander_is_smooth_with_unit_variance():
    rng = np.random.default_rng(0)
    s = np.zeros((4000, 3))
    prev = []
    for _ in range(60):
        prev.append(s.copy())
        wander_update(s, rng.standard_normal(s.shape), 0.1, 2.0, 1.0)
    assert np.std(s) == pytest.approx(1.0, abs=0.1)  # stationary after 3 correlation times
    step = np.std(s - prev[-1])
    assert step < 0.4  # consecutive updates are close: smooth, not white, noise


def test_prioritised_sum_gives_avoidance_the_budget_first():
    """Reynolds 1987: collision avoidance outranks velocity matching, which outranks centring."""
    order = rule_order()
    assert order.index("separation") < order.index("alignment") < order.index("cohesion")
    assert order.index("obstacles") < order.index("alignment")
    req = np.array([[[0.0, 3.0, 0]], [[2.0, 0, 0]], [[0, 0, 5.0]]])
    assert np.allclose(prioritised_sum(req, np.array([4.0])), [[1.0, 3.0, 0.0]])


def test_couzin_zones_and_turn_limit():
    """Couzin et al. 2002 (J Theor Biol 218:1): repulsion overrides; else ½(d_o + d_a)."""
    pos = np.array([[0.0, 0, 0], [0.5, 0, 0], [3.0, 0, 0]])
    v = np.array([X, [0, 1.0, 0], [0, 1.0, 0]])
    nl = neighbours(pos, 20.0)
    d = zonal_direction(pos, v, np.ones(3), nl.index, nl.count, 1.0, 2.0, 10.0)
    assert np.allclose(d[0], -X)  # fish 1 is inside r_r
    far = np.array([[0.0, 0, 0], [2.0, 0, 0], [10.0, 0, 0]])
    nl = neighbours(far, 20.0)
    d = zonal_direction(far, v, np.ones(3), nl.index, nl.count, 1.0, 2.0, 10.0)
    assert np.allclose(d[0], np.array([1.0, 1.0, 0]) / np.sqrt(2))  # orient to fish 1, attract to fish 2
    h = limit_turn(np.array([X]), np.array([[0, 1.0, 0]]), np.radians(4.0))
    assert np.degrees(np.arccos(h[0, 0])) == pytest.approx(4.0)


def test_arbiter_steady_turn_and_rapid_start():
    """Small error → steady with a curvature bias; large → turn; predator inside startle → rapid start
    90°–180° away from it, then a refractory period."""
    cfg = ArbiterConfig(startle=3.0, refractory=1.5, escape_away=1.0)
    c = Commands.empty(3)
    st = ArbiterState.draw(3, cfg, np.random.default_rng(0))
    yaw = np.zeros(3)
    desired = np.array([[1.0, 0.1, 0], [0.0, 1.0, 0], [1.0, 0, 0]])
    rows = np.arange(3)
    u = np.full((3, 2), 0.5)
    threat = np.array([np.inf, np.inf, 0.2])
    r = arbitrate(c, rows, yaw, desired, np.full(3, 0.3), cfg, st, 0.0, threat, np.array([0, 0, np.pi]), u)
    assert c.mode.tolist() == [STEADY, TURN, RAPID_START] and r.tolist() == [False, False, True]
    assert c.bias[0] > 0 and c.turn[1] == pytest.approx(np.pi / 2)
    assert abs(np.degrees(wrap(c.escape[2] - np.pi))) == pytest.approx(135.0)
    arbitrate(c, rows, yaw, desired, np.full(3, 0.3), cfg, st, 1.0, threat, np.array([0, 0, np.pi]), u)
    assert c.mode[2] != RAPID_START  # refractory
    e = escape_yaw(np.zeros(1000), np.full(1000, 0.5), np.linspace(0, 1, 1000), np.full(1000, 0.0), cfg)
    a = np.degrees(np.abs(wrap(e - 0.5)))
    assert a.min() >= 90 - 1e-9 and a.max() <= 180 + 1e-9


def test_point_agent_latches_a_turn_and_keeps_its_speed():
    """Point agents (issue 4.6): constant speed, a turning-rate limit, and a TURN request is a
    target heading reached at that rate, as a swimmer's controller does."""
    g = PointGroup("p", 1, length=0.1, speed=0.5, turn_rate=90.0)
    g.commands.mode[:] = TURN
    g.commands.turn[:] = np.pi / 2
    g.step(0.01)
    assert g.event_kind[0] == 0
    g.commands.mode[:] = STEADY
    for _ in range(99):
        g.step(0.01)
    assert np.degrees(g.yaw[0]) == pytest.approx(90.0, abs=0.5)
    assert np.linalg.norm(g.velocity[0]) == pytest.approx(0.5)
    for _ in range(50):
        g.step(0.01)
    assert np.degrees(g.yaw[0]) == pytest.approx(90.0, abs=0.5)  # stops at the target


def test_rules_read_the_scenario_world():
    """One world model: the [world] table of a scenario is what the obstacle rule avoids, as given."""
    from school.config import parse_config

    cfg = parse_config({"world": {"bounds": {"min": [-10, -10, -10], "max": [10, 10, 10]},
                                  "obstacles": [{"kind": "sphere", "center": [2.0, 0.1, 0], "radius": 0.5}]},
                        "species": [{"name": "a"}]})
    w = cfg.world
    assert w.bounds.max == (10, 10, 10) and w.obstacles[0].radius == 0.5
    centres, radii = w.spheres()
    assert centres.tolist() == [[2.0, 0.1, 0.0]] and radii.tolist() == [0.5]
    ctx = RuleContext(np.zeros((1, 3)), np.array([X]), np.array([X]), np.ones(1), np.ones(1), world=w)
    out = np.zeros((1, 3))
    RULES["obstacles"].apply(ctx, cfg.behaviour.obstacles, out)
    want = np.zeros((1, 3))
    sphere_kernel(ctx.position, ctx.heading, ctx.length, cfg.behaviour.obstacles.lookahead * ctx.cruise + 1.0,
                  centres, radii, cfg.behaviour.obstacles.margin, cfg.behaviour.obstacles.weight * ctx.cruise, want)
    assert out[0, 1] < 0.0 and np.array_equal(out, want)  # sideways, away from the sphere's side
