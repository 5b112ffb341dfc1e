"""Two runs' measures side by side: overlaid histograms, both neighbour density maps, and a report
(PNG, PDF, SVG, or HTML with the figure and the table of distances)."""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import numpy as np

from ..analysis.distance import MAP_BINS, MAP_HALF, Distance, neighbour_map, total
from ..analysis.measures import MEASURES, Measures
from ..errors import SchoolError
from . import style

REPORT_EXT = style.EXTENSIONS + (".html",)
HIST_BINS = 40


def _hist(ax, name: str, a: Measures, b: Measures, d: Distance) -> None:
    xa, xb = a.samples[name], b.samples[name]
    both = np.concatenate([xa, xb])
    if both.size == 0:
        ax.text(0.5, 0.5, "no samples", transform=ax.transAxes, ha="center", va="center", color="0.4")
    else:
        # the central 99 % of both: a few outliers do not squeeze the rest into one bin
        lo, hi = np.percentile(both, [0.5, 99.5]) if name != "neighbour_bearing" else (-180.0, 180.0)
        if name in ("polarization", "rotation"):
            lo, hi = 0.0, 1.0
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
        bins = np.linspace(lo, hi, HIST_BINS + 1)
        for x, c, lab in ((xa, style.MODEL_COLOR, a.label), (xb, style.DATA_COLOR, b.label)):
            if x.size:
                ax.hist(x, bins=bins, density=True, histtype="step", color=c, lw=1.1, label=lab)
    unit = MEASURES[name][0]
    ax.set_xlabel(MEASURES[name][1] + (f" ({unit})" if unit else ""))
    ax.set_ylabel("density")
    ks = f"D = {d.distance:.3f}" if math.isfinite(d.distance) else "D = –"
    w = f", W = {d.wasserstein:.3g}{(' ' + unit) if unit else ''}" if math.isfinite(d.wasserstein) else ""
    ax.set_title(ks + w)


def _map(ax, fig, xy: np.ndarray, label: str, vmax: float, bar: bool) -> None:
    m = neighbour_map(xy) / (2 * MAP_HALF / MAP_BINS) ** 2       # share per BL²
    img = ax.imshow(m.T, origin="lower", extent=(-MAP_HALF, MAP_HALF, -MAP_HALF, MAP_HALF), cmap="magma",
                    vmin=0.0, vmax=vmax, interpolation="nearest")
    ax.plot([0], [0], marker=(3, 0, -90), color="#7fd1ff", ms=7)   # the focal fish, heading +x
    ax.set_xlabel("ahead (BL)")
    ax.set_ylabel("left (BL)")
    ax.set_title(label, fontsize=7)
    if bar:
        fig.colorbar(img, ax=ax, label="share of neighbours per BL²")


def figure(a: Measures, b: Measures, ds: list[Distance]):
    """The comparison figure of model ``a`` and data ``b``: a histogram per measure, then both
    neighbour maps on one colour scale."""
    by = {d.name: d for d in ds}
    names = list(MEASURES)
    cells = names + ["text"]
    mosaic = [[c for c in cells[i:i + 3] for _ in range(2)] for i in range(0, 9, 3)] + [["map_a"] * 3 + ["map_b"] * 3]
    with style.paper():
        fig = style.figure(style.WIDTH, 11.0)
        ax = fig.subplot_mosaic(mosaic, height_ratios=[1, 1, 1, 1.6])
        for n in names:
            _hist(ax[n], n, a, b, by[n])
        handles, labels = ax[names[0]].get_legend_handles_labels()
        both = [neighbour_map(x) for x in (a.neighbour_xy, b.neighbour_xy) if len(x)]
        vmax = max((float(m.max()) for m in both), default=1.0) / (2 * MAP_HALF / MAP_BINS) ** 2 or 1.0
        _map(ax["map_a"], fig, a.neighbour_xy, "neighbours around a fish: model", vmax, bar=False)
        _map(ax["map_b"], fig, b.neighbour_xy, "neighbours around a fish: data", vmax, bar=True)
        ax["text"].axis("off")
        ax["text"].legend(handles, ["model: " + a.label, "data: " + b.label], loc="lower left", fontsize=6.5)
        sp = by["speed_polarization"]
        lines = [f"neighbour map: TV = {by['neighbour_map'].distance:.3f}",
                 f"speed–polarization r:\n  model {sp.a:.3f}, data {sp.b:.3f}", f"summed distance: {total(ds):.3f}",
                 f"{min(a.dims, b.dims)}D, {a.frames} and {b.frames} frames"]
        ax["text"].text(0.05, 0.95, "\n".join(lines), transform=ax["text"].transAxes, va="top", fontsize=7.5)
        return fig


def table(ds: list[Distance]) -> list[tuple[str, str, str, str, str]]:
    """Rows (measure, distance, Wasserstein, unit, medians or r) of the report."""
    out = []
    for d in ds:
        def f(v, fmt=".4g"):
            return format(v, fmt) if math.isfinite(v) else "–"
        out.append((d.name, f(d.distance, ".4f"), f(d.wasserstein), d.unit, f"{f(d.a)} / {f(d.b)}"))
    return out


def write_report(a: Measures, b: Measures, ds: list[Distance], out) -> Path:
    """The figure (``.png``/``.pdf``/``.svg``), or an HTML page with it and the table (``.html``)."""
    p = Path(str(out))
    ext = p.suffix.lower()
    if ext not in REPORT_EXT:
        raise SchoolError(f"-o {out}: unknown report type {ext or '(no extension)'!r} (allowed: {', '.join(REPORT_EXT)})")
    fig = figure(a, b, ds)
    if ext != ".html":
        return style.save(fig, p)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=style.DPI, metadata={"Software": None})
    img = base64.b64encode(buf.getvalue()).decode("ascii")
    rows = "\n".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in table(ds))
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>school compare</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}td,th{{padding:2px 10px;text-align:right}}
td:first-child,th:first-child{{text-align:left}}table{{border-collapse:collapse}}tr:nth-child(even){{background:#f3f3f3}}
</style></head><body>
<h1>{html.escape(a.label)} vs {html.escape(b.label)}</h1>
<p>{a.frames} vs {b.frames} frames, compared in {min(a.dims, b.dims)}D. Distance: Kolmogorov–Smirnov D for
distributions, total variation for the neighbour map, |Δr|/2 for the correlation (each 0…1);
Wasserstein in the measure's unit. Summed distance <b>{total(ds):.4f}</b>.</p>
<table><tr><th>measure</th><th>distance</th><th>Wasserstein</th><th>unit</th><th>median (or r): model / data</th></tr>
{rows}
</table>
<p><img alt="histograms and neighbour maps" style="width:100%" src="data:image/png;base64,{img}"></p>
</body></html>
"""
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(page, encoding="utf-8")
    except OSError as exc:
        raise SchoolError(f"-o {out}: cannot write ({exc.strerror or exc})") from None
    return p


__all__ = ["figure", "write_report", "table", "REPORT_EXT"]
