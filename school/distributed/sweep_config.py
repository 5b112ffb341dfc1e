"""Sweep files: a base scenario, the keys to vary, and the seeds.

A sweep file is TOML (``docs/sweep.md``)::

    base = "couzin.toml"                  # scenario, relative to this file
    [set]                                 # optional: overrides for every variant
    "simulation.duration" = 100.0
    [sweep]
    seeds = [1, 2, 3]
    [sweep.grid]                          # every combination of these values
    "behaviour.couzin.orientation_width" = [0, 1, 2, 4, 8, 12]
    # or: samples = K, sample_seed = 0 and [sweep.ranges] key = [lo, hi] or {min, max, log}
    [summary]                             # optional
    species = "fish"                      # whose observables fill the summary (default the first prey)
    mean_from = 50.0                      # s: means over frames at t >= mean_from (default 0)

:func:`load_sweep` validates the whole sweep before anything runs: every
variant's scenario is built and checked by :func:`school.config.parse_config`,
and each problem is one ``FILE: key: problem (allowed: ...)`` line, the key
being where it sits in the sweep file (``sweep.grid.<config key>``).
"""

from __future__ import annotations

import copy
import difflib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Scenario, apply_overrides, parse_config, read_toml
from ..errors import SchoolError

TOP_KEYS = ("base", "set", "sweep", "summary")
SWEEP_KEYS = ("grid", "samples", "ranges", "seeds", "sample_seed")
SUMMARY_KEYS = ("species", "mean_from")
RANGE_KEYS = ("min", "max", "log")
MAX_VARIANTS = 100_000
MAX_PROBLEMS = 30            # lines of one error; the rest are counted
MAX_NAME = 120               # longer readable names fall back to numbered ones
SEED_KEY = "simulation.seed"
_SENTINEL = "\x00sweep\x00"  # file label of parse_config, rewritten to the sweep file's own keys


@dataclass(frozen=True)
class Variant:
    """One run of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep (the summary's row order).
    name : str
        File stem: ``OUT_DIR/<name>.h5``.
    overrides : dict
        Swept dotted key → value (``simulation.seed`` when seeds are swept).
    seed : int
        ``simulation.seed`` of the run.
    config_text : str
        The fully resolved scenario, TOML.
    """

    index: int
    name: str
    overrides: dict
    seed: int
    config_text: str

    @property
    def config(self) -> Scenario:
        return parse_config(tomllib.loads(self.config_text), file=f"variant {self.name}")


@dataclass
class Sweep:
    """A validated sweep file.

    Attributes
    ----------
    path, base : Path
    mode : {'grid', 'samples', 'seeds'}
    keys : tuple of str
        Swept config keys (summary columns), without ``simulation.seed``.
    fixed : dict
        ``[set]`` overrides applied to every variant.
    seeds : list of int or None
    variants : list of Variant
    species : str
        Species whose observables fill the summary.
    mean_from : float
        s: summary means are over frames at t >= mean_from.
    """

    path: Path
    base: Path
    mode: str
    keys: tuple
    fixed: dict
    seeds: list | None
    variants: list = field(default_factory=list)
    species: str = ""
    mean_from: float = 0.0


# ---------------------------------------------------------------- values


def literal(v: Any) -> str:
    """A TOML literal of a TOML value (inline tables and arrays included), for ``apply_overrides``."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(literal(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {literal(x)}" for k, x in v.items()) + "}"
    return json.dumps(str(v))  # dates and times: as text


def _fmt(v: Any) -> str:
    """A value as it appears in a variant name."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        s = repr(v)
        return s[:-2] if s.endswith(".0") else s
    if isinstance(v, (list, tuple)):
        return "x".join(_fmt(x) for x in v)
    if isinstance(v, dict):
        return "-".join(f"{k}{_fmt(x)}" for k, x in v.items())
    return str(v)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _type_name(v) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(v), type(v).__name__)


def _flatten(table: dict, prefix: str, leaf) -> list[tuple[str, Any]]:
    """Dotted keys of a (possibly nested) table: ``a.b = 1`` and ``"a.b" = 1`` are the same key."""
    out = []
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict) and not leaf(v):
            out += _flatten(v, key, leaf)
        else:
            out.append((key, v))
    return out


def _unknown(file, where: str, key: str, allowed) -> str:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    hint = f", did you mean {close[0]!r}?" if close else ""
    return f"{file}: {where}{key}: unknown key{hint} (allowed: {', '.join(allowed)})"


# ---------------------------------------------------------------- the sweep file's own tables


def _ranges(path, table, problems) -> list[tuple[str, tuple]]:
    """``[sweep.ranges]``: key → (lo, hi, log, integer)."""
    out = []
    leaf = lambda v: "min" in v or "max" in v  # noqa: E731 - a {min, max, log} range, not a nested table
    for key, v in _flatten(table, "", leaf):
        where = f"{path}: sweep.ranges.{key}"
        log = False
        if isinstance(v, dict):
            extra = [k for k in v if k not in RANGE_KEYS]
            if extra:
                problems.append(_unknown(path, f"sweep.ranges.{key}.", extra[0], RANGE_KEYS))
                continue
            if "min" not in v or "max" not in v:
                problems.append(f"{where}: needs min and max (allowed: {{ min = lo, max = hi, log = false }})")
                continue
            lo, hi, log = v["min"], v["max"], v.get("log", False)
            if not isinstance(log, bool):
                problems.append(f"{where}.log: expected a boolean, got {_type_name(log)} (allowed: true or false)")
                continue
        elif isinstance(v, list) and len(v) == 2:
            lo, hi = v
        else:
            problems.append(f"{where}: expected [lo, hi] or {{ min, max, log }}, got {_type_name(v)} {v!r} "
                            "(allowed: two numbers lo <= hi)")
            continue
        if not (_is_number(lo) and _is_number(hi)) or not (math.isfinite(lo) and math.isfinite(hi)):
            problems.append(f"{where}: bounds {lo!r}, {hi!r} are not finite numbers (allowed: two numbers lo <= hi)")
            continue
        if lo > hi:
            problems.append(f"{where}: {lo!r} is above {hi!r} (allowed: lo <= hi)")
            continue
        if log and lo <= 0:
            problems.append(f"{where}: a log range needs lo > 0, got {lo!r} (allowed: 0 < lo <= hi)")
            continue
        out.append((key, (lo, hi, log, isinstance(lo, int) and isinstance(hi, int))))
    if not out and not problems:
        problems.append(f"{path}: sweep.ranges: no keys (allowed: key = [lo, hi] for each sampled key)")
    return out


def _grid(path, table, problems) -> list[tuple[str, list]]:
    out = []
    for key, v in _flatten(table, "", lambda v: False):
        where = f"{path}: sweep.grid.{key}"
        if not isinstance(v, list) or not v:
            problems.append(f"{where}: expected a non-empty array of values, got {_type_name(v)} {v!r} "
                            "(allowed: key = [value, value, ...])")
            continue
        bad = [x for x in v if isinstance(x, float) and not math.isfinite(x)]
        if bad:
            problems.append(f"{where}: {bad[0]!r} is not finite (allowed: finite numbers)")
            continue
        dup = next((x for i, x in enumerate(v) if any(x == y for y in v[:i])), None)
        if dup is not None:
            problems.append(f"{where}: {dup!r} is listed twice (allowed: distinct values)")
            continue
        out.append((key, v))
    if not out and not problems:
        problems.append(f"{path}: sweep.grid: no keys (allowed: key = [values] for each swept key)")
    return out


def _seeds(path, v, problems) -> list[int] | None:
    if v is None:
        return None
    ok = isinstance(v, list) and v and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63
                                           for s in v)
    if not ok:
        problems.append(f"{path}: sweep.seeds: {v!r} is not a list of seeds (allowed: a non-empty array of integers "
                        f"0..{2**63 - 1})")
        return None
    if len(set(v)) != len(v):
        dup = next(s for i, s in enumerate(v) if s in v[:i])
        problems.append(f"{path}: sweep.seeds: {dup} is listed twice (allowed: distinct seeds)")
        return None
    return list(v)


# ---------------------------------------------------------------- scenario checks


def _rewrite(exc: SchoolError, sections: dict[str, str]) -> list[tuple[str | None, str]]:
    """parse_config's lines, labelled with _SENTINEL, in the sweep file's terms: (where, "key: problem").

    ``sections``: override key → where it is set (``FILE: sweep.grid``, ``FILE: set``, ...). A problem
    at (or inside, or around) one of those keys is reported there (``where.key``); any other has
    ``where`` None: it belongs to the variant as a whole.
    """
    out = []
    for line in str(exc).splitlines():
        if not line.startswith(_SENTINEL + ": "):
            out.append((None, line))
            continue
        rest = line[len(_SENTINEL) + 2:]
        key = rest.partition(": ")[0]
        where = next((sec for k, sec in sections.items()
                      if key == k or key.startswith(k + ".") or k.startswith(key + ".")), None)
        out.append((where, rest))
    return out


def _build(data: dict, overrides: list[tuple[str, Any]], sections: dict) -> Scenario:
    """The scenario of ``data`` with ``overrides``; a SchoolError holds the problems as _rewrite gives them."""
    problems = []
    for k, v in overrides:  # one at a time, so that one bad path does not hide the others' problems
        try:
            apply_overrides(data, [f"{k}={literal(v)}"], file=_SENTINEL)
        except SchoolError as exc:
            problems += _rewrite(exc, sections)
    try:
        cfg = parse_config(data, file=_SENTINEL)
    except SchoolError as exc:
        problems += [p for p in _rewrite(exc, sections) if p not in problems]
    if problems:
        err = SchoolError("\n".join(f"{w}.{t}" if w else t for w, t in problems))
        err.problems = problems
        raise err
    return cfg


def _names(keys: list[str], combos: list[tuple], seeds: list | None, mode: str) -> list[str]:
    """Readable, file-safe, unique names: ``orientation_width=2_seed=1``; numbered if that fails."""
    depth, labels = 1, [k.split(".")[-1] for k in keys]
    while len(set(labels)) < len(labels):
        depth += 1
        labels = [".".join(k.split(".")[-depth:]) for k in keys]
    n = len(combos) * (len(seeds) if seeds else 1)
    width = len(str(max(n - 1, 0)))
    names = []
    for i, combo in enumerate(combos):
        if mode == "samples":
            parts = [f"sample={i:0{len(str(len(combos) - 1))}d}"]
        else:
            parts = [f"{lab}={_fmt(v)}" for lab, v in zip(labels, combo)]
        for s in seeds or [None]:
            names.append("_".join(parts + ([f"seed={s}"] if s is not None else [])))
    names = [re.sub(r"[^A-Za-z0-9._=+-]", "_", nm) for nm in names]
    if len(set(names)) < len(names) or any(len(nm) > MAX_NAME or not nm for nm in names):
        names = [f"variant={i:0{width}d}" for i in range(n)]
    return names


@dataclass
class _Tables:
    """The sweep file's own tables, checked: what :func:`load_sweep` builds the variants from."""

    base: str
    fixed: list            # [set]: (dotted key, value)
    mean_from: float
    species: str | None
    seeds: list | None
    grid: list             # (key, values)
    ranges: list           # (key, (lo, hi, log, integer))
    mode: str
    sample_seed: int
    samples: int | None

    @property
    def swept(self) -> list[str]:
        return [k for k, _ in self.grid] + [k for k, _ in self.ranges]


def _top(path, data: dict, problems: list) -> tuple:
    """Top-level keys, ``base``, ``[set]``, ``[sweep]`` and ``[summary]``: (base, fixed, sweep table, mean_from, species)."""
    for k in data:
        if k not in TOP_KEYS:
            problems.append(_unknown(path, "", k, TOP_KEYS))
    base_text = data.get("base")
    if not isinstance(base_text, str) or not base_text:
        problems.append(f"{path}: base: {'missing required key' if base_text is None else repr(base_text)} "
                        "(allowed: the scenario file to vary, relative to the sweep file)")
    fixed_tbl = data.get("set", {})
    if not isinstance(fixed_tbl, dict):
        problems.append(f"{path}: set: expected a table, got {_type_name(fixed_tbl)} (allowed: [set] with "
                        "dotted keys = values)")
        fixed_tbl = {}
    fixed = _flatten(fixed_tbl, "", lambda v: False)
    sw = data.get("sweep")
    if not isinstance(sw, dict):
        problems.append(f"{path}: sweep: {'missing required table' if sw is None else 'expected a table'} "
                        "(allowed: [sweep] with grid, or samples and ranges, and seeds)")
        sw = {}
    for k in sw:
        if k not in SWEEP_KEYS:
            problems.append(_unknown(path, "sweep.", k, SWEEP_KEYS))
    summ = data.get("summary", {})
    if not isinstance(summ, dict):
        problems.append(f"{path}: summary: expected a table (allowed: [summary] with {', '.join(SUMMARY_KEYS)})")
        summ = {}
    for k in summ:
        if k not in SUMMARY_KEYS:
            problems.append(_unknown(path, "summary.", k, SUMMARY_KEYS))
    mean_from = summ.get("mean_from", 0.0)
    if not _is_number(mean_from) or not math.isfinite(mean_from) or mean_from < 0:
        problems.append(f"{path}: summary.mean_from: {mean_from!r} (allowed: a time >= 0 s)")
        mean_from = 0.0
    species = summ.get("species")
    if species is not None and not isinstance(species, str):
        problems.append(f"{path}: summary.species: expected a string, got {_type_name(species)} "
                        "(allowed: a species name of the base scenario)")
        species = None
    return base_text, fixed, sw, mean_from, species


def _variation(path, sw: dict, seeds, problems: list) -> tuple:
    """``[sweep]``'s grid, or samples and ranges, and sample_seed: (grid, ranges, mode, sample_seed)."""
    has_grid, has_samples = "grid" in sw, "samples" in sw
    grid: list = []
    ranges: list = []
    mode = "grid" if has_grid else "samples" if has_samples else "seeds"
    if has_grid and (has_samples or "ranges" in sw):
        problems.append(f"{path}: sweep: grid and samples/ranges exclude each other (allowed: grid, or samples "
                        "with ranges)")
    elif has_grid:
        if not isinstance(sw["grid"], dict):
            problems.append(f"{path}: sweep.grid: expected a table, got {_type_name(sw['grid'])} "
                            "(allowed: [sweep.grid] with dotted keys = [values])")
        else:
            grid = _grid(path, sw["grid"], problems)
    elif has_samples or "ranges" in sw:
        k = sw.get("samples")
        if not (isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= MAX_VARIANTS):
            problems.append(f"{path}: sweep.samples: {'missing required key' if k is None else repr(k)} "
                            f"(allowed: an integer 1..{MAX_VARIANTS}, with [sweep.ranges])")
        if not isinstance(sw.get("ranges"), dict):
            what = "missing required table" if "ranges" not in sw else "expected a table"
            problems.append(f"{path}: sweep.ranges: {what} (allowed: [sweep.ranges] with key = [lo, hi])")
        else:
            ranges = _ranges(path, sw["ranges"], problems)
    elif seeds is None and not problems:
        problems.append(f"{path}: sweep: nothing to vary (allowed: grid, or samples with ranges, and/or seeds)")
    sample_seed = sw.get("sample_seed", 0)
    if "sample_seed" in sw and not has_samples:
        problems.append(f"{path}: sweep.sample_seed: only for samples (allowed: samples = K with sample_seed)")
    if not (isinstance(sample_seed, int) and not isinstance(sample_seed, bool) and sample_seed >= 0):
        problems.append(f"{path}: sweep.sample_seed: {sample_seed!r} (allowed: an integer >= 0)")
        sample_seed = 0
    return grid, ranges, mode, sample_seed


def _tables(path: Path, data: dict) -> _Tables:
    """Check the sweep file's own tables; a SchoolError lists every problem, one a line."""
    problems: list[str] = []
    base_text, fixed, sw, mean_from, species = _top(path, data, problems)
    seeds = _seeds(path, sw.get("seeds"), problems)
    grid, ranges, mode, sample_seed = _variation(path, sw, seeds, problems)
    t = _Tables(base_text, fixed, mean_from, species, seeds, grid, ranges, mode, sample_seed, sw.get("samples"))
    fixed_keys = [k for k, _ in fixed]
    for k in t.swept:
        if k in fixed_keys:
            problems.append(f"{path}: set.{k}: is swept too (allowed: a key in either [set] or [sweep])")
    if seeds is not None:
        for sec, keys in (("set", fixed_keys), ("sweep.grid" if grid else "sweep.ranges", t.swept)):
            if SEED_KEY in keys:
                problems.append(f"{path}: {sec}.{SEED_KEY}: seeds come from sweep.seeds (allowed: one of them)")
    if problems:
        raise SchoolError("\n".join(problems))
    return t


def _base(path: Path, t: _Tables) -> tuple[Path, dict]:
    """The base scenario file and its data with ``[set]`` applied."""
    base_text = t.base
    base = (path.parent / base_text).resolve() if not Path(base_text).is_absolute() else Path(base_text)
    if not base.is_file():
        raise SchoolError(f"{path}: base: {base_text!r}: no such file {base} (allowed: a scenario TOML file, "
                          "relative to the sweep file)")
    base_data = read_toml(base)
    try:
        apply_overrides(base_data, [f"{k}={literal(v)}" for k, v in t.fixed], file=_SENTINEL)
    except SchoolError as exc:
        sections = {k: f"{path}: set" for k, _ in t.fixed}
        raise SchoolError("\n".join(f"{w}.{txt}" if w else txt for w, txt in _rewrite(exc, sections))) from None
    return base, base_data


def _combos(path: Path, t: _Tables) -> list[tuple]:
    """The swept values of each variant before seeds: the grid's product, or the samples drawn.
    Their number is checked first, from the lengths alone (a grid of 10^12 is never built)."""
    n = (math.prod(len(v) for _, v in t.grid) if t.grid else t.samples if t.ranges else 1) * len(t.seeds or [1])
    if n > MAX_VARIANTS:
        raise SchoolError(f"{path}: sweep: {n} variants (allowed: at most {MAX_VARIANTS})")
    if t.grid:
        return list(itertools.product(*[v for _, v in t.grid]))
    if t.ranges:
        rng = np.random.default_rng(t.sample_seed)
        return [tuple(_draw(rng, r) for _, r in t.ranges) for _ in range(t.samples)]
    return [()]


def _variants(path: Path, t: _Tables, base_data: dict, combos: list) -> tuple[list, list[str]]:
    """Every variant's scenario built and checked: (variants, problems), a problem placed at its key in
    the sweep file, or else naming the variants that have it."""
    swept = t.swept
    names = _names(swept, combos, t.seeds, t.mode)
    sec = f"{path}: {'sweep.grid' if t.grid else 'sweep.ranges'}"
    sections = {k: f"{path}: set" for k, _ in t.fixed}
    sections.update({k: sec for k in swept})
    sections[SEED_KEY] = f"{path}: sweep.seeds"
    variants, placed, whole = [], [], {}  # whole: problem → variants having it
    i = 0
    for combo in combos:
        for seed in t.seeds or [None]:
            name = names[i]
            i += 1
            over = list(zip(swept, combo)) + ([(SEED_KEY, seed)] if seed is not None else [])
            try:
                cfg = _build(copy.deepcopy(base_data), over, sections)
            except SchoolError as exc:
                for where, text in exc.problems:
                    if where is None:
                        whole.setdefault(text, []).append(name)
                    elif f"{where}.{text}" not in placed:
                        placed.append(f"{where}.{text}")
                continue
            if t.mean_from >= cfg.simulation.duration:
                whole.setdefault(f"summary.mean_from: {t.mean_from:g} s is not before the end of the run at "
                                 f"{cfg.simulation.duration:g} s (allowed: 0 <= mean_from < duration)", []).append(name)
            variants.append(Variant(i - 1, name, dict(over), int(cfg.simulation.seed), cfg.to_toml()))
    problems = placed + [f"{path}: variant {v[0]}{f' (and {len(v) - 1} more)' if len(v) > 1 else ''}: {text}"
                         for text, v in whole.items()]
    return variants, problems


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; build every variant's scenario.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Sweep

    Raises
    ------
    SchoolError
        Every problem found, one ``FILE: key: problem (allowed: ...)`` a line: the sweep file's
        own tables, then any key or value that no variant's scenario accepts.
    """
    path = Path(path)
    t = _tables(path, read_toml(path, "a TOML sweep file, see docs/sweep.md", "docs/sweep.md"))
    base, base_data = _base(path, t)
    variants, problems = _variants(path, t, base_data, _combos(path, t))
    species = t.species
    if not problems:
        names_sp = [s.name for s in variants[0].config.species]
        if species is not None and species not in names_sp:
            problems.append(f"{path}: summary.species: no species {species!r} in {base.name} "
                            f"(allowed: {', '.join(names_sp)})")
        elif species is None:
            species = next((s.name for s in variants[0].config.species if s.role == "prey"), names_sp[0])
    if problems:
        more = len(problems) - MAX_PROBLEMS
        raise SchoolError("\n".join(problems[:MAX_PROBLEMS] + ([f"... and {more} more"] if more > 0 else [])))
    return Sweep(path=path, base=base, mode=t.mode, keys=tuple(t.swept), fixed=dict(t.fixed), seeds=t.seeds,
                 variants=variants, species=species, mean_from=float(t.mean_from))


def _draw(rng: np.random.Generator, r: tuple):
    lo, hi, log, integer = r
    if integer:
        if log:
            return int(round(math.exp(rng.uniform(math.log(lo), math.log(hi)))))
        return int(rng.integers(lo, hi + 1))
    if log:
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return float(rng.uniform(lo, hi))


__all__ = ["Sweep", "Variant", "load_sweep", "literal"]
