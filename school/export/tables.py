"""Tidy tables of a run: one row per fish per frame, and the events, as CSV or Parquet.

Columns and units are listed in ``docs/export.md`` (``TRACK_COLUMNS``, ``EVENT_COLUMNS`` here).
Rows are in frame order, then species in file order, then fish. Floats are written as the
shortest text that reads back to the same float32 (float64 for times and event values).
"""

from __future__ import annotations

import csv

import numpy as np

from ..errors import SchoolError
from .source import Source

# name, unit, meaning
TRACK_COLUMNS = (
    ("frame", "", "run frame index (0 = initial state)"),
    ("time", "s", "run time of the frame"),
    ("species", "", "species name"),
    ("fish", "", "fish index within its species (0..N-1)"),
    ("length", "m", "body length of the fish (BL in a tracks file imported from tracking data)"),
    ("x", "m", "centre of mass, x"), ("y", "m", "centre of mass, y"), ("z", "m", "centre of mass, z"),
    ("vx", "m/s", "velocity of the centre of mass, x"), ("vy", "m/s", "velocity, y"), ("vz", "m/s", "velocity, z"),
    ("hx", "", "heading (unit vector, tail → head), x"), ("hy", "", "heading, y"), ("hz", "", "heading, z"),
    ("mode", "", "swim mode name (steady, turn, rapid_start, ...)"),
    ("alive", "", "1 alive, 0 dead (eaten)"),
)
EVENT_COLUMNS = (
    ("time", "s", "time of the event"),
    ("species", "", "species name"),
    ("fish", "", "fish index within its species"),
    ("kind", "", "turn_start, rapid_start, capture, ..."),
    ("value", "", "turn_start: commanded angle (rad); rapid_start: escape yaw (rad); capture: predator index"),
    ("value_unit", "", "the unit of value: rad, or index (a fish index)"),
    ("value_deg", "deg", "value in degrees for the angle events, as the config's [[script]] angles; empty otherwise"),
)
ANGLE_EVENTS = ("turn_start", "rapid_start")  # their value is an angle (rad)


def _names(values: np.ndarray, names) -> np.ndarray:
    """Index → name, keeping the number when a value has no name."""
    table = np.asarray(list(names) + [""], dtype=object)
    v = np.asarray(values, np.int64)
    ok = (v >= 0) & (v < len(names))
    out = table[np.where(ok, v, len(names))]
    if not ok.all():
        out[~ok] = v[~ok].astype(str)
    return out


def _block(src: Source, idx: np.ndarray, k0: int) -> dict[str, np.ndarray]:
    """All columns of the rows of frames idx, as arrays (rows,), frame-major then species then fish."""
    F = idx.size
    parts: dict[str, list] = {name: [] for name, _, _ in TRACK_COLUMNS}
    for sp in src.species:
        N = sp.count
        pos, vel, head = (src.read(sp, e, idx).astype(np.float32) for e in ("position", "velocity", "heading"))
        mode = src.read(sp, "mode", idx)
        alive = src.read(sp, "alive", idx).astype(bool)
        parts["frame"].append(np.repeat(idx[:, None], N, axis=1))
        parts["time"].append(np.repeat(src.times[k0:k0 + F, None], N, axis=1))
        parts["species"].append(np.full((F, N), sp.name, dtype=object))
        parts["fish"].append(np.broadcast_to(np.arange(N), (F, N)))
        parts["length"].append(np.broadcast_to(np.asarray(sp.length, np.float32), (F, N)))
        for j, c in enumerate("xyz"):
            parts[c].append(pos[..., j])
            parts["v" + c].append(vel[..., j])
            parts["h" + c].append(head[..., j])
        parts["mode"].append(_names(mode.reshape(-1), sp.mode.names).reshape(F, N))
        parts["alive"].append(alive)
    return {k: np.concatenate(v, axis=1).reshape(-1) for k, v in parts.items()}


def _events(src: Source) -> dict[str, np.ndarray]:
    ev = src.run.events
    t = np.asarray(ev["time"], np.float64)
    keep = (t >= src.times[0]) & (t <= src.times[-1])
    kind = _names(ev["kind"][keep], ev["kind_names"])
    value = np.asarray(ev["value"][keep], np.float64)
    angle = np.isin(kind, ANGLE_EVENTS)
    return {"time": t[keep],
            "species": _names(ev["species"][keep], ev["species_names"]),
            "fish": np.asarray(ev["fish"][keep], np.int64),
            "kind": kind, "value": value,
            "value_unit": np.where(angle, "rad", "index").astype(object),
            "value_deg": np.where(angle, np.degrees(value), np.nan)}


def _observables(src: Source) -> dict[str, np.ndarray]:
    """One row per frame and species: frame, time, species, then every observable recorded for it."""
    obs = src.run.observables
    names = sorted({name for per in obs.values() for name in per})
    idx = np.arange(src.frames.start, src.frames.stop, src.frames.step)
    parts: dict[str, list] = {k: [] for k in ("frame", "time", "species", *names)}
    for sp in src.species:
        per = obs.get(sp.name, {})
        parts["frame"].append(idx)
        parts["time"].append(src.times)
        parts["species"].append(np.full(idx.size, sp.name, dtype=object))
        for name in names:
            parts[name].append(np.asarray(per[name], np.float64)[idx] if name in per else np.full(idx.size, np.nan))
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in parts.items()}


def dataframe(run, kind: str = "tracks", frames=None):
    """A pandas DataFrame of a run: ``"tracks"`` (the tracks table), ``"observables"`` (per frame and
    species) or ``"events"``; the same columns as the CSV export (``docs/export.md``).

    Parameters
    ----------
    run : str, Path or school.io.reader.Run
    kind : {'tracks', 'observables', 'events'}
    frames : None, 'A:B', 'A:B:S' or range
    """
    import pandas as pd

    builders = {"tracks": None, "observables": _observables, "events": _events}
    if kind not in builders:
        raise SchoolError(f"to_dataframe: kind {kind!r} (allowed: {', '.join(builders)})")
    with Source(run, frames) as src:
        if kind == "tracks":
            blocks = [_block(src, idx, k0) for k0, idx in src.blocks()]
            cols = {name: np.concatenate([b[name] for b in blocks]) for name, _, _ in TRACK_COLUMNS}
        else:
            cols = builders[kind](src)
    return pd.DataFrame(cols)


def _text(col: np.ndarray) -> list:
    """Column → list of str; numpy's float → str is the shortest round-trip repr of its precision."""
    if col.dtype == bool:
        return np.where(col, "1", "0").tolist()
    if col.dtype == object:
        return col.tolist()
    text = col.astype(str)
    if col.dtype.kind == "f":
        text[np.isnan(col)] = ""  # an empty cell: no value (value_deg of a capture)
    return text.tolist()


def write_csv(src: Source, path, events_path, progress: bool = False, label: str | None = None) -> int:
    """Write the tracks table to ``path`` and the events table to ``events_path``; return the track rows."""
    from tqdm import tqdm

    rows = 0
    with open(path, "w", newline="", encoding="utf-8") as fh, \
            tqdm(total=len(src.frames), unit="frame", desc=f"export {label or path}", disable=not progress,
                 leave=True, dynamic_ncols=True) as bar:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow([name for name, _, _ in TRACK_COLUMNS])
        for k0, idx in src.blocks():
            cols = _block(src, idx, k0)
            w.writerows(zip(*(_text(cols[name]) for name, _, _ in TRACK_COLUMNS)))
            rows += cols["frame"].size
            bar.update(idx.size)
    ev = _events(src)
    with open(events_path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow([name for name, _, _ in EVENT_COLUMNS])
        w.writerows(zip(*(_text(ev[name]) for name, _, _ in EVENT_COLUMNS)))
    return rows


def _pyarrow(path):
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise SchoolError(f"{path}: writing Parquet needs pyarrow, which is not installed "
                          "(allowed: `pip install pyarrow`, or write a .csv)") from None
    return pa, pq


def write_parquet(src: Source, path, events_path, progress: bool = False, label: str | None = None) -> int:
    """As :func:`write_csv`, in Parquet with typed columns (float32 values, bool alive, int frame/fish)."""
    from tqdm import tqdm

    pa, pq = _pyarrow(path)
    types = {"frame": pa.int64(), "time": pa.float64(), "species": pa.string(), "fish": pa.int32(),
             "mode": pa.string(), "alive": pa.bool_()}
    schema = pa.schema([(name, types.get(name, pa.float32())) for name, _, _ in TRACK_COLUMNS])
    rows = 0
    with pq.ParquetWriter(str(path), schema) as writer, \
            tqdm(total=len(src.frames), unit="frame", desc=f"export {label or path}", disable=not progress,
                 leave=True, dynamic_ncols=True) as bar:
        for k0, idx in src.blocks():
            cols = _block(src, idx, k0)
            writer.write_table(pa.table({n: pa.array(cols[n], type=schema.field(n).type) for n in schema.names},
                                        schema=schema))
            rows += cols["frame"].size
            bar.update(idx.size)
    ev = _events(src)
    ev_schema = pa.schema([("time", pa.float64()), ("species", pa.string()), ("fish", pa.int32()),
                           ("kind", pa.string()), ("value", pa.float64()), ("value_unit", pa.string()),
                           ("value_deg", pa.float64())])
    pq.write_table(pa.table({n: pa.array(ev[n], type=ev_schema.field(n).type) for n in ev_schema.names},
                            schema=ev_schema), str(events_path))
    return rows


__all__ = ["write_csv", "write_parquet", "dataframe", "TRACK_COLUMNS", "EVENT_COLUMNS"]
