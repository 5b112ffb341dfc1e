"""Scenario configs (issue 3 §1, Acceptance "Config errors"): schema, --set overrides, validation messages."""

from __future__ import annotations

import copy
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from school.cli import main
from school.config import load_config, parse_config
from school.errors import SchoolError

from conftest import CONFIGS

BASE = {
    "simulation": {"duration": 1.0, "dt": 0.002, "frame_rate": 30.0, "seed": 3},
    "world": {"water_density": 1000.0},
    "species": [{"name": "mackerel", "count": 3, "length": 0.3,
                 "initial": {"layout": "line", "spacing": 0.5, "heading": [1, 0, 0]}}],
    "behaviour": {"model": "none"},
    "script": [{"time": 0.0, "species": "mackerel", "fish": "all", "command": "steady", "frequency": 4.0}],
}


def base():
    return copy.deepcopy(BASE)


def problem_lines(err: str, file: str) -> list[tuple[str, str]]:
    """Split a CLI error into (key, line); assert every line has the shape FILE: key: problem (allowed: ...)."""
    assert err.startswith("school: "), err
    lines = err[len("school: "):].rstrip("\n").split("\n")
    shape = re.compile(r"^" + re.escape(file) + r": (\S+): .+ \(allowed: .+\)$")
    out = []
    for line in lines:
        m = shape.match(line)
        assert m, f"bad message shape: {line!r}"
        out.append((m.group(1), line))
    return out


def validate(path, capsys, *extra):
    code = main(["validate", str(path), *extra])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_repo_configs_validate(capsys):
    """Acceptance "Configs": every file in configs/ passes `school validate` (exit 0, runs nothing)."""
    assert len(CONFIGS) >= 3
    for path in CONFIGS:
        code, out, err = validate(path, capsys)
        assert code == 0, err
        assert "ok" in out


def test_contract_keys_parse(write_toml, capsys):
    """§1: every contract key of the issue's example is accepted with its documented meaning."""
    data = {
        "simulation": {"duration": 10.0, "dt": 0.002, "frame_rate": 60.0, "seed": 1},
        "world": {"water_density": 1000.0, "bounds": {"min": [-20, -20, -10], "max": [20, 20, 10]},
                  "obstacles": [{"kind": "sphere", "center": [5, 0, 0], "radius": 1.5}]},
        "species": [{"name": "mackerel", "role": "prey", "body": "swimmer", "count": 1, "length": 0.3,
                     "length_jitter": 0.0, "segments": 20, "propulsion": "carangiform", "flexibility": 30.0,
                     "initial": {"layout": "line", "center": [0, 0, 0], "radius": 1.0, "size": [2.0, 2.0, 1.0],
                                 "spacing": 0.5, "heading": [1, 0, 0], "speed": 0.0}}],
        "behaviour": {"model": "none"},
        "script": [{"time": 0.0, "species": "mackerel", "fish": "all", "command": "steady", "frequency": 4.0},
                   {"time": 1.0, "species": "mackerel", "fish": [0], "command": "turn", "angle": 90.0},
                   {"time": 2.0, "species": "mackerel", "command": "steady", "speed": 0.9},
                   {"time": 3.0, "species": "mackerel", "command": "rapid_start", "angle": -120.0},
                   {"time": 4.0, "species": "mackerel", "command": "climb", "angle": 10.0}],
    }
    cfg = parse_config(data, "x.toml")
    assert cfg.world.obstacles[0].radius == 1.5 and cfg.world.bounds.max == (20, 20, 10)
    assert cfg.species[0].initial.heading == (1.0, 0.0, 0.0)
    assert [e.command for e in cfg.script] == ["steady", "turn", "steady", "rapid_start", "climb"]
    # gait, turn and rapid-start shapes and fins live under each species, with defaults
    sp = cfg.species[0]
    assert sp.gait.frequency > 0 and sp.turn.bend > 0 and sp.rapid_start.bend > 0 and sp.fins.caudal.area > 0
    # the resolved config round-trips through its TOML text
    assert parse_config(__import__("tomllib").loads(cfg.to_toml()), "again") == cfg


def test_set_overrides_and_seed(write_toml):
    """§1 "--set key=value overrides any key, with dotted paths"; §2 --seed."""
    path = write_toml(base())
    cfg = load_config(path, ["simulation.duration=5", "species.0.count=50", "species.0.initial.heading=random",
                             "species.0.initial.layout=box", "species.0.initial.size=[20, 20, 4]",
                             "world.bounds={min = [-1, -1, -1], max = [1, 1, 1]}"], seed=11)
    assert cfg.simulation.duration == 5.0 and cfg.species[0].count == 50
    assert cfg.species[0].initial.heading == "random" and cfg.species[0].initial.size == (20, 20, 4)
    assert cfg.world.bounds.min == (-1, -1, -1) and cfg.simulation.seed == 11


# Each case: a mutation of BASE, the key the message must name, a word it must contain.
def _set(path, value):
    def f(d):
        node = d
        for p in path[:-1]:
            node = node.setdefault(p, {}) if isinstance(node, dict) else node[p]
        node[path[-1]] = value
    return f


def _drop(path):
    def f(d):
        node = d
        for p in path[:-1]:
            node = node[p]
        del node[path[-1]]
    return f


MALFORMED = [
    ("unknown top-level table", _set(("simulaton",), {}), "simulaton", "did you mean 'simulation'"),
    ("unknown key", _set(("simulation", "durration"), 2.0), "simulation.durration", "did you mean 'duration'"),
    ("unknown nested key", _set(("species", 0, "gait", "frequncy"), 3.0), "species.0.gait.frequncy",
     "did you mean 'frequency'"),
    ("string for a number", _set(("simulation", "duration"), "long"), "simulation.duration", "expected number"),
    ("float for an integer", _set(("species", 0, "count"), 2.5), "species.0.count", "expected integer"),
    ("boolean for an integer", _set(("species", 0, "count"), True), "species.0.count", "expected integer"),
    ("string for an integer", _set(("species", 0, "count"), "3"), "species.0.count", "expected integer"),
    ("count below 0", _set(("species", 0, "count"), -1), "species.0.count", ">= 0"),
    ("dt out of range", _set(("simulation", "dt"), 0.0), "simulation.dt", "> 0"),
    ("nan", _set(("simulation", "duration"), float("nan")), "simulation.duration", "not finite"),
    ("inf in a vector", _set(("species", 0, "initial", "center"), [float("inf"), 0, 0]),
     "species.0.initial.center.0", "not finite"),
    ("vector too short", _set(("species", 0, "initial", "center"), [0, 0]), "species.0.initial.center",
     "expected 3 numbers"),
    ("unknown choice", _set(("species", 0, "initial", "layout"), "ring"), "species.0.initial.layout",
     "line, grid, box, sphere, disc"),
    ("unknown propulsion", _set(("species", 0, "propulsion"), "jet"), "species.0.propulsion", "thunniform"),
    ("unknown command", _set(("script", 0, "command"), "swim"), "script.0.command", "rapid_start"),
    ("unknown behaviour model", _set(("behaviour", "model"), "boids"), "behaviour.model", "none"),
    ("frame rate above 1/dt", _set(("simulation", "frame_rate"), 1000.0), "simulation.frame_rate", "1/dt"),
    ("dt above the stable limit", _set(("simulation", "dt"), 0.05), "simulation.dt", "stable limit"),
    ("script names no species", _set(("script", 0, "species"), "mackrel"), "script.0.species",
     "did you mean 'mackerel'"),
    ("script names no fish", _set(("script", 0, "fish"), [0, 7]), "script.0.fish", "0..2"),
    ("line too tight", _set(("species", 0, "initial", "spacing"), 0.01), "species.0.initial.spacing", "too small"),
    ("sphere too small", lambda d: d["species"][0].update(count=200, initial={"layout": "sphere", "radius": 0.5}),
     "species.0.initial.radius", "holds at most"),
    ("grid too small", lambda d: d["species"][0].update(count=20, initial={"layout": "grid", "size": [1, 1, 0],
                                                                          "spacing": 0.5}),
     "species.0.initial.size", "holds at most"),
    ("missing species", _drop(("species",)), "species", "missing required key"),
    ("missing name", _drop(("species", 0, "name")), "species.0.name", "missing required key"),
    ("duplicate species name", lambda d: d["species"].append({"name": "mackerel"}), "species.1.name", "used by"),
    ("steady without a rate", _drop(("script", 0, "frequency")), "script.0", "frequency or speed"),
    ("turn without an angle", _set(("script", 0, "command"), "turn"), "script.0", "needs angle"),
    ("bounds inverted", _set(("world", "bounds"), {"min": [1, 1, 1], "max": [0, 0, 0]}), "world.bounds", "min < max"),
    ("table given a number", _set(("simulation",), 3), "simulation", "expected a table"),
    ("zero heading", _set(("species", 0, "initial", "heading"), [0, 0, 0]), "species.0.initial.heading", "random"),
    ("unknown obstacle kind", _set(("world", "obstacles"), [{"kind": "cube"}]), "world.obstacles.0.kind", "sphere"),
    ("obstacle radius out of range", _set(("world", "obstacles"), [{"kind": "sphere", "radius": -1.0}]),
     "world.obstacles.0.radius", "> 0"),
    ("unknown obstacle key", _set(("world", "obstacles"), [{"radus": 1.0}]), "world.obstacles.0.radus",
     "did you mean 'radius'"),
    ("obstacle not a table", _set(("world", "obstacles"), [3]), "world.obstacles.0", 'kind = "sphere"'),
    ("bounds beyond float32", _set(("world", "bounds"), {"min": [-1, -1, -1], "max": [1e39, 1, 1]}),
     "world.bounds.max", "float32"),
    ("obstacle beyond float32", _set(("world", "obstacles"), [{"center": [0, -1e39, 0], "radius": 1.0}]),
     "world.obstacles.0.center", "float32"),
    ("centre beyond float32", _set(("species", 0, "initial", "center"), [1e39, 0, 0]), "species.0.initial.center",
     "|x| <= 1e+38"),
    ("no fish at all", _set(("species", 0, "count"), 0), "species", "count >= 1 in at least one species"),
    ("shared rule at old and new key", _set(("behaviour",), {"reynolds": {"flee": {}}, "flee": {}}),
     "behaviour.reynolds.flee", "behaviour.flee"),
]


@pytest.mark.parametrize("name,mutate,key,word", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_config(name, mutate, key, word, write_toml, capsys):
    """Acceptance "Config errors": each malformed config gives exit 2 and FILE: key: problem (allowed: ...)."""
    data = base()
    mutate(data)
    path = write_toml(data)
    code, out, err = validate(path, capsys)
    assert code == 2
    assert "Traceback" not in err and out == ""
    lines = problem_lines(err, str(path))
    assert key in [k for k, _ in lines], err
    assert any(word in line for k, line in lines if k == key), err


def test_distinct_malformed_cases():
    """Acceptance: at least 15 distinct malformed configs."""
    assert len({m[0] for m in MALFORMED}) >= 15


@pytest.mark.parametrize("text,key", [
    ("[simulation\nduration = 1", "(syntax)"),
    ("[simulation]\nduration = 1\nduration = 2", "(syntax)"),
])
def test_toml_syntax_error(text, key, tmp_path, capsys):
    """§1 Validation: a file that is not TOML is one FILE: key: problem line, exit 2."""
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code, _, err = validate(path, capsys)
    assert code == 2 and [k for k, _ in problem_lines(err, str(path))] == [key]


def test_missing_file(tmp_path, capsys):
    """§1 Validation: a missing config file is a one-line error, exit 2."""
    path = tmp_path / "nope.toml"
    code, _, err = validate(path, capsys)
    assert code == 2 and problem_lines(err, str(path))[0][0] == "(file)"


@pytest.mark.parametrize("item,key", [("simulation.duration", "simulation.duration"), ("species.4.count=3", "species.4"),
                                      ("simulation.dt.x=1", "simulation.dt")])
def test_bad_override(item, key, write_toml, capsys):
    """§1 --set: a malformed override or a path through a missing item names the key, exit 2."""
    path = write_toml(base())
    code, _, err = validate(path, capsys, "--set", item)
    assert code == 2 and key in [k for k, _ in problem_lines(err, str(path))], err


def test_every_problem_reported(write_toml, capsys):
    """§1 Validation: several problems in one file are all reported, one line each."""
    data = base()
    data["simulation"]["durration"] = 1.0
    data["species"][0]["count"] = -2
    data["species"][0]["initial"]["layout"] = "ring"
    path = write_toml(data)
    code, _, err = validate(path, capsys)
    keys = [k for k, _ in problem_lines(err, str(path))]
    assert code == 2 and {"simulation.durration", "species.0.count", "species.0.initial.layout"} <= set(keys)


# ---------------------------------------------------------------- fuzzing

LEAVES = [
    ("simulation", "duration"), ("simulation", "dt"), ("simulation", "frame_rate"), ("simulation", "seed"),
    ("simulation", "checkpoint_interval"), ("world", "water_density"), ("world", "bounds"), ("world", "obstacles"),
    ("species", 0, "name"), ("species", 0, "role"), ("species", 0, "body"), ("species", 0, "count"),
    ("species", 0, "length"), ("species", 0, "length_jitter"), ("species", 0, "segments"),
    ("species", 0, "propulsion"), ("species", 0, "flexibility"), ("species", 0, "density"),
    ("species", 0, "initial", "layout"), ("species", 0, "initial", "center"), ("species", 0, "initial", "radius"),
    ("species", 0, "initial", "size"), ("species", 0, "initial", "spacing"), ("species", 0, "initial", "heading"),
    ("species", 0, "initial", "speed"), ("species", 0, "gait", "frequency"), ("species", 0, "turn", "bend"),
    ("species", 0, "rapid_start", "shape"), ("species", 0, "fins", "caudal"), ("species", 0, "profile", "s"),
    ("behaviour", "model"), ("script", 0, "time"), ("script", 0, "species"), ("script", 0, "fish"),
    ("script", 0, "command"), ("script", 0, "frequency"), ("script", 0, "speed"), ("script", 0, "angle"),
]

scalars = st.one_of(
    st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
    st.sampled_from(["all", "random", "line", "sphere", "C", "steady", "turn", "mackerel", "none", "x"]),
    st.text(max_size=8),
)
values = st.one_of(scalars, st.lists(scalars, max_size=4), st.dictionaries(st.sampled_from(["min", "max", "kind",
                                                                                             "radius", "q"]),
                                                                           st.lists(st.floats(-5, 5), max_size=3),
                                                                           max_size=2))


def _apply(data, path, value):
    node = data
    for p in path[:-1]:
        node = node.setdefault(p, {}) if isinstance(node, dict) else node[p]
    node[path[-1]] = value


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(st.tuples(st.sampled_from(LEAVES), values), min_size=1, max_size=3))
def test_fuzz_values(edits, tmp_path, capsys):
    """Acceptance "Config errors", property-based: any values at any keys give exit 0, or exit 2 with
    every line shaped FILE: key: problem (allowed: ...), never a traceback."""
    data = base()
    for path, value in edits:
        _apply(data, path, value)
    path = tmp_path / "fuzz.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    code, out, err = validate(path, capsys)
    assert code in (0, 2)
    if code == 2:
        problem_lines(err, str(path))
    else:
        assert err == "" and "ok" in out


@settings(max_examples=60, deadline=None)
@given(value=st.floats(allow_nan=True, allow_infinity=True), key=st.sampled_from(
    ["duration", "dt", "frame_rate", "checkpoint_interval"]))
def test_fuzz_simulation_numbers(value, key):
    """§1 ranges: simulation numbers are accepted exactly when finite, inside the documented range and
    consistent (frame_rate <= 1/dt, dt <= stable limit); otherwise one SchoolError naming the key."""
    data = base()
    data["simulation"][key] = value
    try:
        cfg = parse_config(data, "f.toml")
    except SchoolError as exc:
        assert any(line.startswith(f"f.toml: simulation.{key}:") or line.startswith("f.toml: simulation.")
                   for line in str(exc).splitlines())
        return
    s = cfg.simulation
    assert math.isfinite(value) and value > 0 and s.frame_rate <= 1.0 / s.dt * (1 + 1e-12)


def test_docs_list_every_run_key():
    """Standards "documented in docs/": docs/config.md names every key of the run-file schema's own tables."""
    from pathlib import Path

    from school.config import Initial, ScriptEntry, SimulationConfig, Species
    from school.species import Body
    from school.world import OBSTACLE_KINDS, Box, World

    text = (Path(__file__).resolve().parents[1] / "docs" / "config.md").read_text()
    tables = {"simulation.": SimulationConfig, "world.": World, "world.bounds.": Box,
              "species[].initial.": Initial, "script[].": ScriptEntry}
    tables.update({"world.obstacles[].": kind for kind in OBSTACLE_KINDS.values()})
    keys = [p + k for p, m in tables.items() for k in m.model_fields]
    keys += ["species[]." + k for k in Species.model_fields if k not in Body.model_fields or k == "length"]
    missing = [k for k in keys if f"`{k}`" not in text]
    assert not missing, missing


# ---------------------------------------------------------------- renamed keys: the shared rules

OLD_KEYS = {"model": "reynolds", "reynolds": {"flee": {"weight": 1.5}, "separation": {"weight": 2.5}},
            "species": {"mackerel": {"reynolds": {"containment": {"margin": 2.0}}}}}
NEW_KEYS = {"model": "reynolds", "reynolds": {"separation": {"weight": 2.5}}, "flee": {"weight": 1.5},
            "species": {"mackerel": {"containment": {"margin": 2.0}}}}


def _with_behaviour(table: dict) -> dict:
    data = base()
    data["behaviour"] = copy.deepcopy(table)
    return data


def test_new_shared_rule_keys():
    """[behaviour.flee], [behaviour.obstacles], [behaviour.containment] (and per species) are read without a warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cfg = parse_config(_with_behaviour(NEW_KEYS), "new.toml")
    b = cfg.behaviour
    assert b.flee.weight == 1.5 and b.rule("flee") is b.flee and b.rule("separation").weight == 2.5
    assert b.containment.margin == 3.0 and b.for_species("mackerel").containment.margin == 2.0
    assert not {"flee", "obstacles", "containment"} & set(type(b.reynolds).model_fields)


def test_old_shared_rule_keys_work_and_warn():
    """The old keys behaviour[.species.<name>].reynolds.<rule> still work: moved to the new key, one
    FutureWarning each naming both keys; the result equals the config written with the new keys."""
    with pytest.warns(FutureWarning) as caught:
        old = parse_config(_with_behaviour(OLD_KEYS), "old.toml")
    assert [str(w.message) for w in caught] == [
        "old.toml: behaviour.reynolds.flee: deprecated key, read as behaviour.flee (allowed: behaviour.flee)",
        "old.toml: behaviour.species.mackerel.reynolds.containment: deprecated key, read as "
        "behaviour.species.mackerel.containment (allowed: behaviour.species.mackerel.containment)",
    ]
    assert old == parse_config(_with_behaviour(NEW_KEYS), "new.toml")
    assert "[behaviour.flee]" in old.to_toml() and "reynolds.flee" not in old.to_toml()


def test_old_shared_rule_keys_in_the_engine_api():
    """Behaviour(dict) reads an old key too (with the warning); old and new together are a SchoolError."""
    from behaviours.engine import Behaviour

    with pytest.warns(FutureWarning, match="behaviour.reynolds.obstacles: deprecated key, read as behaviour.obstacles"):
        b = Behaviour({"model": "couzin", "reynolds": {"obstacles": {"weight": 0.5}}})
    assert b.config.obstacles.weight == 0.5
    with pytest.raises(SchoolError, match=r"behaviour\.reynolds\.flee: given together with behaviour\.flee"):
        Behaviour({"reynolds": {"flee": {"weight": 1.0}}, "flee": {"weight": 2.0}})


def test_old_and_new_shared_rule_key_is_one_error_line(write_toml, capsys):
    """Both the old and the new key of a rule: exit 2 and exactly one line, naming both keys."""
    data = _with_behaviour({"species": {"mackerel": {"reynolds": {"obstacles": {"weight": 1.0}},
                                                     "obstacles": {"weight": 2.0}}}})
    path = write_toml(data)
    code, out, err = validate(path, capsys)
    assert code == 2 and out == ""
    (key, line), = problem_lines(err, str(path))
    assert key == "behaviour.species.mackerel.reynolds.obstacles" and "behaviour.species.mackerel.obstacles" in line


def test_old_shared_rule_key_through_the_installed_command(write_toml):
    """`school validate` (the installed console script) accepts an old key and says once, on stderr,
    which key to use now; --print shows the config under the new key."""
    school = Path(sys.executable).with_name("school")
    data = _with_behaviour({"model": "reynolds", "reynolds": {"obstacles": {"weight": 2.0}}})
    path = write_toml(data)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    r = subprocess.run([str(school), "validate", str(path), "--print"], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{path}: ok:" in r.stdout and "[behaviour.obstacles]\nweight = 2.0\n" in r.stdout
    warned = [line for line in r.stderr.splitlines() if "FutureWarning" in line]
    assert len(warned) == 1, r.stderr
    assert (f"{path}: behaviour.reynolds.obstacles: deprecated key, read as behaviour.obstacles "
            "(allowed: behaviour.obstacles)") in warned[0]
