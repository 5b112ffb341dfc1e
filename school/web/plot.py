"""The observables of a run drawn as one small SVG chart per series, for the playback page.

Each row is one observable of one species over the whole run, scaled to its own range (its minimum
and maximum are written on the row), so series of different units share the chart. The time axis
spans the full width, so the page's marker for the current time is a plain share of the width.
"""

from __future__ import annotations

import base64
from html import escape

import numpy as np

ROW = 34            # px per series
LINE = "#2b6f8f"


def observable_rows(run) -> list[tuple[str, np.ndarray]]:
    """``[(label, values (T,))]`` for every observable of every species of ``run`` (a Run)."""
    rows = []
    for species, series in run.observables.items():
        for name, values in series.items():
            rows.append((f"{species} {name}", np.asarray(values, np.float64)))
    return rows


def svg(times: np.ndarray, rows, width: int = 960) -> str:
    """SVG text of ``rows`` (label, values (T,)) against ``times`` (T,) s, ``width`` px wide; no rows: ''."""
    if not rows or len(times) == 0:
        return ""
    t = np.asarray(times, np.float64)
    span = max(float(t[-1] - t[0]), 1e-12)
    x = (t - t[0]) / span * width
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {ROW * len(rows)}" '
             f'preserveAspectRatio="none" font-family="sans-serif" font-size="12">']
    for i, (label, v) in enumerate(rows):
        top = i * ROW
        parts.append(f'<rect x="0" y="{top}" width="{width}" height="{ROW}" fill="{"#f4f7f9" if i % 2 else "#fff"}"/>')
        ok = np.isfinite(v)
        if ok.any():
            lo, hi = float(np.min(v[ok])), float(np.max(v[ok]))
            scale = (v - lo) / (hi - lo) if hi > lo else np.full_like(v, 0.5)
            y = top + ROW - 4 - scale * (ROW - 16)
            # a NaN (an empty species) breaks the line: one polyline per finite stretch
            breaks = np.flatnonzero(np.diff(ok.astype(np.int8)) != 0) + 1
            for seg in np.split(np.arange(len(v)), breaks):
                seg = seg[ok[seg]]
                if len(seg):
                    pts = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(x[seg], y[seg]))
                    parts.append(f'<polyline points="{pts}" fill="none" stroke="{LINE}" stroke-width="1.5"/>')
            text = f"{escape(label)}   {lo:.3g} … {hi:.3g}"
        else:
            text = f"{escape(label)}   (no values)"
        parts.append(f'<text x="4" y="{top + 12}" fill="#333">{text}</text>')
    parts.append("</svg>")
    return "".join(parts)


def data_uri(svg_text: str) -> str:
    """``data:`` URI of an SVG text, for an ``<img src>``."""
    return "data:image/svg+xml;base64," + base64.b64encode(svg_text.encode("utf-8")).decode("ascii")


__all__ = ["observable_rows", "svg", "data_uri", "ROW"]
