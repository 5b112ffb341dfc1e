"""Output files of an export: the kind an extension asks for, and writing through a temporary
name so that an interrupted export never leaves a half-written shot or table behind."""

from __future__ import annotations

import itertools
import os
from contextlib import contextmanager
from pathlib import Path

from ..errors import SchoolError

USD_EXT = (".usd", ".usda", ".usdc")
TABLE_EXT = (".csv", ".parquet")
POSE_EXT = (".dlc.h5", ".dlc.csv", ".analysis.h5")   # school.export.poses.POSE_FORMATS
ALLOWED = ", ".join(USD_EXT + TABLE_EXT + POSE_EXT)

_serial = itertools.count()


def output_kind(out) -> str:
    """``'usd'``, ``'csv'``, ``'parquet'`` or ``'poses'`` from the extension of OUT."""
    p = Path(str(out))
    if any(p.name.lower().endswith(e) for e in POSE_EXT):
        return "poses"
    ext = p.suffix.lower()
    if ext in USD_EXT:
        return "usd"
    if ext in TABLE_EXT:
        return ext[1:]
    raise SchoolError(f"{out}: unknown output type {ext or '(no extension)'!r} (allowed: {ALLOWED})")


def events_path(out) -> Path:
    """The events table written next to a tracks table: TRACKS.csv → TRACKS.events.csv."""
    p = Path(str(out))
    return p.with_name(f"{p.stem}.events{p.suffix}")


@contextmanager
def atomic(out):
    """Yield a temporary path beside OUT (same extension); on success it replaces OUT, on any error
    it is removed."""
    out = Path(str(out))
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SchoolError(f"{out}: cannot create the folder {out.parent} ({exc.strerror})") from None
    if out.is_dir():
        raise SchoolError(f"{out}: is a folder (allowed: a file name ending in {ALLOWED})")
    tmp = out.with_name(f".{out.stem}.partial-{os.getpid()}-{next(_serial)}{out.suffix}")
    try:
        yield tmp
        os.replace(tmp, out)
    except OSError as exc:
        raise SchoolError(f"{out}: cannot write ({exc.strerror or exc})") from None
    finally:
        if tmp.exists():
            tmp.unlink()


__all__ = ["output_kind", "events_path", "atomic", "USD_EXT", "TABLE_EXT", "POSE_EXT", "ALLOWED"]
