"""Readable TOML for saved scenarios: ``[table]`` and ``[[array]]`` headers instead of inline tables.

``tomli_w`` writes a short array of tables inline (``species = [{ ... }]``); an animator editing the
saved file by hand expects the ``[[species]]`` blocks of the shipped configs.
"""

from __future__ import annotations

import tomllib

import tomli_w


def _table(path: str, header: str, data: dict, out: list[str]) -> None:
    out.append(header)
    subtables = []
    for key, value in data.items():
        if isinstance(value, dict):
            subtables.append((key, value))
        else:
            out.append(tomli_w.dumps({key: value}).rstrip("\n"))
    for key, value in subtables:
        out.append("")
        _table(f"{path}.{key}", f"[{path}.{key}]", value, out)


def dumps(data: dict) -> str:
    """TOML text of ``data`` (parsed back, it is equal to ``data``)."""
    out: list[str] = []
    top = {k: v for k, v in data.items() if not isinstance(v, dict) and not _tables(v)}
    if top:
        out.append(tomli_w.dumps(top).rstrip("\n"))
    for key, value in data.items():
        if isinstance(value, dict):
            out.append("")
            _table(key, f"[{key}]", value, out)
        elif _tables(value):
            for item in value:
                out.append("")
                _table(key, f"[[{key}]]", item, out)
    text = "\n".join(out).lstrip("\n") + "\n"
    if tomllib.loads(text) != data:  # pragma: no cover - a guard: never write a file that reads back otherwise
        text = tomli_w.dumps(data)
    return text


def _tables(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


__all__ = ["dumps"]
