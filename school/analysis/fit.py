"""Fitting a model to tracked data: a sweep of config variants on Dask, ranked by their summed
distance to the data (``school fit``).

The grid is a sweep file (``docs/sweep.md``) written into OUT_DIR (``fit_sweep.toml``) and run by
:func:`school.distributed.run_sweep`, so a fit resumes like any sweep. Each complete variant is
then measured like the data (:func:`~school.analysis.distance.compare_runs`'s rules: in the
data's dimensions, with velocities from positions when the data's are) and its :func:`~school.analysis.distance.distances` to it summed. ``summary.csv`` is
the sweep's, with ``distance``, ``rank`` (1 = closest) and ``distance_<measure>`` columns. The
best values are those whose seeds are closest on average; ``best.toml`` is the resolved config of
their closest seed's run.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..errors import SchoolError
from .distance import distances, total
from .measures import MEASURES, SCALARS, default_species, heading_source, measure_run, space_dims

DISTANCE_COLUMNS = [f"distance_{n}" for n in list(MEASURES) + ["neighbour_map"] + list(SCALARS)]


def parse_values(text: str, key: str) -> list:
    """``--values`` text: comma-separated TOML values (``0,2,10`` or ``"a","b"`` or ``true,false``)."""
    out = []
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        try:
            out.append(tomllib.loads(f"v = {item}")["v"])
        except tomllib.TOMLDecodeError:
            out.append(item)   # a bare word: a string
    if not out:
        raise SchoolError(f"--values {text!r} for {key}: no values (allowed: comma-separated values, e.g. 0,2,10)")
    return out


def parse_set(items: list[str]) -> dict:
    """``--set KEY=VALUE`` overrides as a sweep file's ``[set]`` table (values read as TOML)."""
    out = {}
    for it in items or []:
        key, eq, val = it.partition("=")
        if not eq or not key.strip():
            raise SchoolError(f"--set {it!r} (allowed: KEY=VALUE, e.g. simulation.duration=60)")
        try:
            out[key.strip()] = tomllib.loads(f"v = {val.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = val.strip()
    return out


def write_sweep(out_dir: Path, base: Path, keys: list[str], values: list[list], seeds: list[int] | None,
                fixed: dict, species: str | None, t_from: float) -> Path:
    """The sweep file of a fit, ``OUT_DIR/fit_sweep.toml``."""
    import tomli_w

    sweep: dict = {"grid": dict(zip(keys, values))}
    if seeds:
        sweep["seeds"] = list(seeds)
    data: dict = {"base": str(base.resolve())}
    if fixed:
        data["set"] = fixed
    data["sweep"] = sweep
    summary = {"mean_from": float(t_from)}
    if species:
        summary["species"] = species
    data["summary"] = summary
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "fit_sweep.toml"
    path.write_text("# written by school fit: the grid of model variants\n" + tomli_w.dumps(data), encoding="utf-8")
    return path


@dataclass
class FitResult:
    """What :func:`fit` did: ``out_dir``, ``summary`` (CSV), ``best`` (TOML, None if no variant
    completed), ``rows`` (the summary's rows, dicts), ``keys`` and ``best_row`` (the best values'
    closest run, with their ``mean_distance`` over seeds)."""

    out_dir: Path
    summary: Path
    best: Path | None
    rows: list
    keys: tuple
    best_row: dict | None = None

    def ranked(self) -> list[dict]:
        return sorted((r for r in self.rows if r.get("rank")), key=lambda r: r["rank"])

    def text(self) -> str:
        lines = [f"  {'rank':>4} {'distance':>9}  variant"]
        for r in self.ranked():
            lines.append(f"  {r['rank']:>4} {r['distance']:>9.4f}  {r['variant']}")
        failed = sum(r.get("status") == "failed" for r in self.rows)
        if failed:
            lines.append(f"  {failed} variant(s) failed (see the message column)")
        best = self.best_row
        if best is not None:
            vals = ", ".join(f"{k} = {best[k]!r}" for k in self.keys)
            lines.append(f"best: {vals} (mean distance over its seeds {best['mean_distance']:.4f}); wrote {self.best} "
                         f"and {self.summary}")
        else:
            lines.append(f"no variant completed; wrote {self.summary}")
        return "\n".join(lines)


def fit(tracks, config, keys: list[str], values: list[list], out_dir=None, seeds: list[int] | None = None,
        fixed: dict | None = None, species: str | None = None, tracks_species: str | None = None,
        t_from: float = 0.0, scheduler: str | None = None, workers: int | None = None,
        progress: bool = True) -> FitResult:
    """Sweep ``keys`` over ``values`` from the scenario ``config`` and rank the variants by their
    summed distance to ``tracks``.

    Parameters
    ----------
    tracks : str or Path
        The data: a tracks file (``school tracks import``) or any run file.
    config : str or Path
        The base scenario TOML.
    keys : list of str
        Dotted config keys (``behaviour.couzin.orientation_width``).
    values : list of list
        The grid values of each key.
    out_dir : str or Path, optional
        Default ``runs/fit_<tracks stem>``.
    seeds : list of int, optional
        Seeds of each combination (default the base config's).
    fixed : dict, optional
        Overrides of every variant (``--set``).
    species, tracks_species : str, optional
        The model's and the data's species (default each file's first prey).
    t_from : float
        s: the variants' frames before it are left out (a transient).
    scheduler, workers, progress
        As for :func:`school.distributed.run_sweep`.

    Returns
    -------
    FitResult
    """
    from ..distributed.summary import write_summary
    from ..distributed.sweep import run_sweep
    from ..distributed.sweep_config import load_sweep
    from ..io import open_run

    tracks, config = Path(tracks), Path(config)
    if len(keys) != len(values):
        raise SchoolError(f"--keys names {len(keys)} key(s) but --values gives {len(values)} list(s) (allowed: one "
                          "--values per key, in the order of --keys)")
    if not config.is_file():
        raise SchoolError(f"--config {config}: no such file (allowed: a scenario TOML file)")
    with open_run(tracks) as rb:   # the data first: a bad tracks file fails before any run
        dims = space_dims(rb)
        kin = "positions" if heading_source(rb) == "velocity" else "recorded"
        data = measure_run(rb, tracks_species, 0.0, dims, kinematics=kin)
        tracks_species = tracks_species or default_species(rb)
    out = Path(out_dir) if out_dir is not None else Path("runs") / f"fit_{tracks.stem}"
    sw_path = write_sweep(out, config, keys, values, seeds, fixed or {}, species, t_from)
    sw = load_sweep(sw_path)
    res = run_sweep(sw, out, scheduler=scheduler, workers=workers, progress=progress)
    rows = [dict(r) for r in res.rows]
    for r in rows:
        if r.get("status") != "complete":
            continue
        try:
            model = measure_run(r["file"], sw.species, t_from, dims, kinematics=kin)
        except SchoolError as exc:
            r.update(status="failed", message=str(exc))
            continue
        ds = distances(model, data)
        r["distance"] = total(ds)
        for d in ds:
            r[f"distance_{d.name}"] = float(d.distance)
    scored = sorted((r for r in rows if isinstance(r.get("distance"), float)), key=lambda r: r["distance"])
    for i, r in enumerate(scored):
        r["rank"] = i + 1
    best_row = _best(scored, sw.keys)
    summary = write_summary(res.summary, rows, sw.keys, extra=["distance", "rank"] + DISTANCE_COLUMNS)
    best = None
    if best_row is not None:
        v = next(v for v in sw.variants if v.name == best_row["variant"])
        best = out.resolve() / "best.toml"
        head = (f"# school fit: the values of {', '.join(sw.keys)} in {config.name} closest to {tracks.name} "
                f"({tracks_species})\n# {', '.join(f'{k} = {best_row[k]!r}' for k in sw.keys)}: mean summed distance "
                f"{best_row['mean_distance']:.6g} over its seeds; this is its closest seed's run\n")
        best.write_text(head + v.config_text, encoding="utf-8")
    return FitResult(out.resolve(), summary, best, rows, tuple(sw.keys), best_row)


def _best(scored: list[dict], keys) -> dict | None:
    """The row of the best values: the combination of swept values whose seeds have the lowest mean
    distance (one seed can be lucky), and of its seeds the closest; ``mean_distance`` added."""
    groups: dict = {}
    for r in scored:
        groups.setdefault(tuple(repr(r.get(k)) for k in keys), []).append(r)
    if not groups:
        return None
    rows = min(groups.values(), key=lambda g: sum(r["distance"] for r in g) / len(g))
    return {**rows[0], "mean_distance": sum(r["distance"] for r in rows) / len(rows)}


__all__ = ["fit", "FitResult", "parse_values", "parse_set", "write_sweep", "DISTANCE_COLUMNS"]
