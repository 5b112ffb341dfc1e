"""Escapes and collective escape patterns with swimming bodies (issue 14, items 3 and 4).

The measurements of school.measure are first checked on hand-built motion, then on
configs/predator_prey.toml (swimming herring, a swimming reef shark) as MEASURED from the motion:
escape directions (Domenici et al. 2011, J Exp Biol 214:2463), flash expansion (Partridge 1982),
fountain (Hall, Wardle & MacLennan 1986) and vacuole (Pitcher & Parrish 1993), each absent in a
control without flee; and startle cascades (Rosenthal et al. 2015, PNAS 112:4690) against the
flee rule's ``cascade`` probability.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from behaviour_helpers import run_scene, scene_from
from conftest import REPO

from school import measure
from school.vocabulary import EVENT_RAPID, EVENT_STARTLE

# ----------------------------------------------------------------- the measurements, on hand-built motion

T = np.arange(0.0, 2.0, 0.02)


def test_escape_angle_is_read_from_the_motion():
    """A fish that swims straight away from the threat is at 180°, one that swims across it at 90°,
    one that swims at it at 0°, whatever it was commanded."""
    threat = np.zeros((T.size, 3))
    pos = np.zeros((T.size, 3, 3))
    pos[:, 0, 0] = 1.0 + T        # at +x, moving +x: away
    pos[:, 1, 0] = 1.0
    pos[:, 1, 1] = T - 0.5        # at +x at the start, moving +y: across
    pos[:, 2, 0] = 1.0 - 0.2 * T  # moving toward the threat
    a = measure.escape_angles(T, pos, threat, [0.5, 0.5, 0.5], [0, 1, 2])
    assert np.allclose(a, [180.0, 90.0, 0.0], atol=1e-6)
    # a start too close to the end of the samples is left out
    assert measure.escape_angles(T, pos, threat, [1.9], [0]).size == 0


def test_flash_expansion_is_a_burst_outward_relative_to_the_drift():
    """Prey drifting together give ~0; prey bursting away from the attack point at 2 m/s give ~2 m/s."""
    rng = np.random.default_rng(0)
    p0 = rng.normal(0.0, 0.3, (20, 3))
    p0 = np.r_[p0, -p0]  # symmetric about the attack point: the burst has no mean drift
    drift = p0[None] + T[:, None, None] * np.array([0.5, 0.0, 0.0])
    out = p0 / np.linalg.norm(p0, axis=1, keepdims=True)
    burst = p0[None] + 2.0 * T[:, None, None] * out[None]
    threat = np.zeros((T.size, 3))
    assert abs(measure.flash_expansion(T, drift, threat, 0.2, 1.0)) < 1e-6
    assert measure.flash_expansion(T, burst, threat, 0.2, 1.0) == pytest.approx(2.0, rel=0.05)


def test_vacuole_ratio_sees_a_hole_around_the_predator():
    """A lattice school with a 0.6 m hole around the predator: ratio 0 and inside; the same school
    without the hole: ratio near 1."""
    g = np.stack(np.meshgrid(*(np.arange(-2.0, 2.01, 0.25),) * 3, indexing="ij"), -1).reshape(-1, 3)
    holed = g[np.linalg.norm(g, axis=1) > 0.6]
    threat = np.zeros((1, 3))
    r, inside = measure.vacuole([0.0], holed[None], threat, 0.5)
    assert r[0] == 0.0 and inside[0]
    r, inside = measure.vacuole([0.0], g[None], threat, 0.5)
    assert 0.8 < r[0] < 1.3 and inside[0]
    # a predator outside the school is not inside it
    _, inside = measure.vacuole([0.0], g[None], np.array([[5.0, 0.0, 0.0]]), 0.5)
    assert not inside[0]


def test_fountain_split_and_rejoin_times_on_a_hand_built_pass():
    """Two rows of prey ahead of a predator moving +x at 1 m/s step 0.5 m aside while it is within 1 m
    ahead of them and back once it is 0.5 m past: split at once, re-join when the first fish of the two
    sides are back together 0.5 m behind it (after 1 s). A predator ploughing through prey that do not part:
    no split."""
    x = np.arange(0.5, 3.01, 0.1)
    prey0 = np.stack([np.r_[x, x], np.r_[np.full(x.size, 0.05), np.full(x.size, -0.05)], np.zeros(2 * x.size)], 1)
    threat = np.stack([T, np.zeros_like(T), np.zeros_like(T)], 1)
    heading = np.tile([1.0, 0.0, 0.0], (T.size, 1))
    ahead = prey0[None, :, 0] - threat[:, None, 0]                     # (T, N) m ahead of the predator
    aside = (ahead > -0.5) & (ahead < 1.0)
    pos = np.repeat(prey0[None], T.size, 0)
    pos[..., 1] = np.sign(prey0[:, 1]) * (0.05 + 0.5 * aside)
    split, rejoin = measure.fountain(T, pos, threat, heading, width=0.3, ahead=1.0)
    assert split == 0.0 and 0.9 < rejoin < 1.1, (split, rejoin)
    assert np.isnan(measure.fountain(T, np.repeat(prey0[None], T.size, 0), threat, heading, 0.3, 1.0)[0])


def test_cascade_sizes_follow_startles_down_the_chain():
    """Fish 0 sees the predator; it startles 1 and 2, 2 startles 3: one cascade of 4. Fish 5 starts
    alone: a cascade of 1. A startle whose source started long before joins no cascade."""
    R, S = EVENT_RAPID, EVENT_STARTLE
    ev = [(1.0, 0, R, 0.0), (1.1, 1, S, 0), (1.1, 1, R, 0.0), (1.1, 2, S, 0), (1.1, 2, R, 0.0),
          (1.2, 3, S, 2), (1.2, 3, R, 0.0), (4.0, 5, R, 0.0), (9.0, 6, S, 5), (9.0, 6, R, 0.0)]
    t, f, k, v = (np.array(c) for c in zip(*ev))
    assert sorted(measure.cascade_sizes(t, f, k, v, window=2.0).tolist()) == [1, 1, 4]


def test_lateral_flee_steps_aside_of_the_predators_path():
    """flee.lateral: a fish dead ahead of a predator swimming at it is pushed off the predator's line of
    travel (to its own side) instead of along it; one beside or behind it, or any fish with lateral = 0,
    is pushed straight away, as before."""
    from behaviours.rules import flee_kernel

    pos = np.array([[1.0, 0.05, 0.0], [1.0, -0.05, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    head = pos / np.linalg.norm(pos, axis=1, keepdims=True)  # facing away (360° view): no sideways fix-up

    def push(lateral):
        o = np.zeros((4, 3))
        flee_kernel(pos, np.zeros((4, 3)), head, np.ones(4), np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]), 8.0,
                    -1.0, 0.5, 1.0, np.ones(4), np.ones(4), o, lateral)
        return o

    plain, aside = push(0.0), push(0.8)
    assert np.allclose(plain / np.linalg.norm(plain, axis=1, keepdims=True), head)
    # ahead on its path: mostly sideways, each to its own side, still not toward the predator
    assert abs(aside[0, 1]) > 2 * abs(aside[0, 0]) and aside[0, 1] > 0 > aside[1, 1] and aside[0, 0] > 0
    assert np.allclose(aside[2:], plain[2:])  # beside and behind: unchanged
    assert np.allclose(np.linalg.norm(aside, axis=1), np.linalg.norm(plain, axis=1))  # the strength is kept


# ----------------------------------------------------------------- predator_prey.toml, swimming bodies

DURATION = 10.0  # s: the shark's first pass and the school re-forming (the config runs longer, with more passes)
EVERY = 0.032    # s between samples: 0.3 s after a start is resolved to ~3 %
SEEDS = (1, 2, 3)


def scene_config(seed: int, flee: bool = True) -> dict:
    """configs/predator_prey.toml, shortened to DURATION; the control has no flee and no startle."""
    data = tomllib.loads((REPO / "configs" / "predator_prey.toml").read_text(encoding="utf-8"))
    data["simulation"].update(duration=DURATION, seed=seed)
    if not flee:
        data["behaviour"].setdefault("species", {})["herring"] = {"flee": {"weight": 0.0},
                                                                  "arbiter": {"startle": 0.0}}
    return data


def _watch(scene):
    prey, pred = scene.groups
    return (prey.position.copy(), prey.alive.copy(), pred.position[0].copy(), pred.heading[0].copy(),
            measure.overlap(scene.groups).depth)


def _run(seed: int, flee: bool) -> dict:
    r = run_scene(scene_from(scene_config(seed, flee)), DURATION, every=EVERY, watch=_watch)
    w = r.pop("watched")
    r["prey"] = np.array([x[0] for x in w])
    r["alive"] = np.array([x[1] for x in w])
    r["pred"] = np.array([x[2] for x in w])
    r["pred_heading"] = np.array([x[3] for x in w])
    r["overlap"] = np.array([x[4] for x in w])
    return r


@pytest.fixture(scope="module")
def scene_runs():
    """Three seeds of the scene and one control without flee (seed 1): shared by every test below."""
    runs = {(s, True): _run(s, True) for s in SEEDS}
    runs[SEEDS[0], False] = _run(SEEDS[0], False)
    return runs


L_PREY = 0.25   # m, configs/predator_prey.toml
STARTLE = 4.0   # BL of prey, configs/predator_prey.toml


def _starts(r):
    ev = r["events"]
    rs = (ev["kind"] == EVENT_RAPID) & (ev["species"] == 0)
    return ev["time"][rs], ev["fish"][rs].astype(int)


@pytest.mark.slow
def test_realised_escapes_lie_90_to_180_degrees_from_the_threat(scene_runs):
    """Domenici et al. 2011 (J Exp Biol 214:2463; Domenici & Blake 1993): escapes mostly 90°–180° from
    the stimulus. The heading realised 0.3 s after each rapid start (from the centre-of-mass motion)
    lies 90–180° from the direction to the shark at the start for ≥ 60 % of starts, pooled over three seeds."""
    angles = []
    for s in SEEDS:
        r = scene_runs[s, True]
        t, fish = _starts(r)
        angles.append(measure.escape_angles(r["time"], r["prey"], r["pred"], t, fish, delay=0.3))
    angles = np.concatenate(angles)
    assert angles.size >= 30, angles.size
    share = float(np.mean(angles >= 90.0))
    assert share >= 0.6, (share, np.round(angles))


def _attacks(r):
    return measure.attack_times(r["time"], r["prey"], r["pred"], r["alive"], reach=STARTLE * L_PREY)


def _flash(r, onset):
    return measure.flash_expansion(r["time"], r["prey"], r["pred"], onset, 8 * L_PREY, window=0.5, alive=r["alive"])


@pytest.mark.slow
def test_flash_expansion_in_the_scene_and_not_in_the_control(scene_runs):
    """Partridge 1982: the school bursts outward around the attack point. Within 0.5 s of the shark's
    first approach (its nearest prey within the startle distance) the prey within 8 BL of it move away
    from it, relative to their own drift, at more than 1 BL/s on average, in every seed; in the control
    without flee they do not (below 0.5 BL/s, from the same onset: the runs are one run until the first
    reaction)."""
    onset = {s: _attacks(scene_runs[s, True]) for s in SEEDS}
    assert all(o.size >= 1 for o in onset.values()), onset
    burst = [_flash(scene_runs[s, True], onset[s][0]) / L_PREY for s in SEEDS]
    control = _flash(scene_runs[SEEDS[0], False], onset[SEEDS[0]][0]) / L_PREY
    assert min(burst) > 1.0, (burst, control)
    assert control < 0.5, (burst, control)


def _vacuole(r):
    ratio, inside = measure.vacuole(r["time"], r["prey"], r["pred"], 4 * L_PREY, alive=r["alive"],
                                    around=8 * L_PREY)
    return measure.vacuole_time(r["time"], ratio, inside, r["pred"], below=0.35)


@pytest.mark.slow
def test_vacuole_travels_with_the_predator_and_not_in_the_control(scene_runs):
    """Pitcher & Parrish 1993: the school keeps an empty region around a predator that moves with it.
    While the shark is inside the school (prey on every side within 8 BL), the density of prey within
    4 BL (one shark length) of it stays below 0.35 of the school's own for at least 1 s while it moves at
    least 4 BL, in every seed; in the control that never lasts 0.5 s."""
    for s in SEEDS:
        span, travel = _vacuole(scene_runs[s, True])
        assert span >= 1.0 and travel >= 4 * L_PREY, (s, span, travel)
    span_c, _ = _vacuole(scene_runs[SEEDS[0], False])
    assert span_c < 0.5, span_c


def _fountain(r):
    return measure.fountain(r["time"], r["prey"], r["pred"], r["pred_heading"], width=1.5 * L_PREY,
                            ahead=4 * L_PREY, alive=r["alive"])


@pytest.mark.slow
def test_fountain_the_school_splits_ahead_of_the_predator_and_rejoins_behind_it(scene_runs):
    """Hall, Wardle & MacLennan 1986: the school splits ahead of the predator, flows past its flanks and
    re-forms behind it. The corridor of the shark's path (1.5 BL either side, 4 BL ahead and behind) falls
    below half the density of its flanks while both flanks hold prey (split), and later the fish of the two
    flanks are back within 3 BL of each other behind the shark (re-join), in at least 2 of 3 seeds; in the
    control the shark ploughs through prey that never part."""
    got = [_fountain(scene_runs[s, True]) for s in SEEDS]
    assert sum(np.isfinite(split) and np.isfinite(rejoin) and rejoin > split for split, rejoin in got) >= 2, got
    split_c, _ = _fountain(scene_runs[SEEDS[0], False])
    assert not np.isfinite(split_c), split_c


@pytest.mark.slow
def test_no_two_bodies_overlap_in_any_sample(scene_runs):
    """Issue 14: no overlap in any frame of predator_prey.toml, prey and shark alike (school.measure.overlap:
    backbones closer than the sum of the local half-widths), in every sample of every run, control too."""
    deepest = {k: float(r["overlap"].max()) for k, r in scene_runs.items()}
    assert all(d == 0.0 for d in deepest.values()), deepest


# ----------------------------------------------------------------- startle cascades

CASCADE = (0.0, 0.3, 0.7)


def cascade_config(seed: int, cascade: float) -> dict:
    """A point-agent school of 200 sprat and a pike's single pass (point agents: the cascade is a
    matter of who sees whom, the bodies add nothing to it and cost 50× more), 6 s."""
    return {
        "simulation": {"duration": 6.0, "dt": 0.01, "frame_rate": 10, "seed": seed},
        "species": [
            {"name": "sprat", "body": "point", "count": 200, "length": 0.1, "speed": 0.3,
             "initial": {"layout": "box", "center": [0, 0, 0], "size": [1.4, 1.4, 0.5], "heading": [1, 0, 0]}},
            {"name": "pike", "role": "predator", "body": "point", "count": 1, "length": 0.5, "speed": 0.5,
             "initial": {"layout": "line", "center": [-2.5, 0, 0], "heading": [1, 0, 0]}},
        ],
        "behaviour": {"model": "reynolds", "flee": {"cascade": cascade, "cascade_distance": 2.0},
                      "arbiter": {"startle": 2.0}, "point": {"burst": 5.0},
                      "predator": {"target": "nearest", "cruise": 1.0, "sprint_speed": 3.0, "sprint_distance": 3.0,
                                   "sprint_time": 1.5, "rest_time": 3.0}},
    }


@pytest.fixture(scope="module")
def cascade_runs():
    return {c: run_scene(scene_from(cascade_config(1, c)), 6.0, every=0.5) for c in CASCADE}


def test_startle_events_name_a_visible_startled_neighbour(cascade_runs):
    """Each startle event is followed by its fish's rapid start in the same step and names as its source a
    fish of the same school that started one update (0.1 s) earlier; none without the option."""
    assert not (cascade_runs[0.0]["events"]["kind"] == EVENT_STARTLE).any()
    ev = cascade_runs[0.7]["events"]
    st = np.flatnonzero(ev["kind"] == EVENT_STARTLE)
    assert st.size >= 5
    starts = {(round(float(t), 6), int(f)) for t, f, k in zip(ev["time"], ev["fish"], ev["kind"]) if k == EVENT_RAPID}
    for e in st:
        t, f, src = float(ev["time"][e]), int(ev["fish"][e]), int(ev["value"][e])
        assert (round(t, 6), f) in starts
        assert (round(t - 0.1, 6), src) in starts and src != f


def test_mean_cascade_size_rises_with_the_cascade_probability(cascade_runs):
    """Rosenthal et al. 2015 (PNAS 112:4690): a startle spreads through the neighbours that see it.
    The mean cascade size (school.measure.cascade_sizes) is 1 without cascades and rises with
    flee.cascade (0 → 0.3 → 0.7)."""
    means = []
    for c in CASCADE:
        ev = cascade_runs[c]["events"]
        sizes = measure.cascade_sizes(ev["time"], ev["fish"], ev["kind"], ev["value"], ev["species"], which=0)
        assert sizes.size >= 1
        means.append(sizes.mean())
    assert means[0] == 1.0
    assert means[0] < means[1] < means[2], means
