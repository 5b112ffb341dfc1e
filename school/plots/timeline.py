"""A run over time: one panel per observable, a raster of events below, predator passes shaded.

Works on simulated runs and on imported tracks alike (both hold ``/observables/<species>/<name>``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SchoolError
from . import style

PANEL_HEIGHT = 1.25     # in per observable panel
RASTER_HEIGHT = 1.1     # in for the event raster
PASS_BL = 3.0           # a predator within this many prey body lengths of a live prey is passing through
EVENT_ORDER = ("rapid_start", "turn_start", "capture", "contact")
EVENT_LABELS = {"rapid_start": "rapid starts", "turn_start": "turns", "capture": "captures", "contact": "contacts"}
ORDER = ("polarization", "rotation", "nnd", "speed", "alive")
GROUP_MEASURES = ("polarization", "rotation", "nnd")   # meaningless for a lone fish (a predator): not drawn


def _label(name: str, unit: str, tracked: bool) -> str:
    known = {"polarization": "polarization $O_p$", "rotation": "rotation $O_r$", "nnd": "nearest-neighbour\ndistance (BL)",
             "speed": "speed (BL/s)", "alive": "fish tracked" if tracked else "fish alive"}
    if name in known:
        return known[name]
    return f"{name} ({unit})" if unit else name


def _unit(run, sp: str, name: str) -> str:
    try:
        u = run.f[f"observables/{sp}/{name}/value"].attrs.get("unit", "")
    except KeyError:
        return ""
    return u.decode() if isinstance(u, bytes) else str(u)


def passes(run, prey: list[str]) -> list[tuple[float, float]]:
    """Time intervals (s) in which a predator is within ``PASS_BL`` prey body lengths of a live prey."""
    from scipy.spatial import cKDTree

    preds = [n for n in run.species if run[n].role == "predator" and run[n].count]
    if not preds or not prey:
        return []
    t = np.asarray(run.times, np.float64)
    near = np.zeros(t.size, bool)
    reach = PASS_BL * float(np.mean(np.concatenate([run[n].length for n in prey])))
    for a in range(0, t.size, 256):
        b = min(t.size, a + 256)
        pp = [(run[n].position[a:b], run[n].alive[a:b]) for n in prey]
        qq = [(run[n].position[a:b], run[n].alive[a:b]) for n in preds]
        for k in range(b - a):   # one frame at a time: a tree over that frame's live prey
            live = np.concatenate([p[k][m[k]] for p, m in pp])
            hunt = np.concatenate([q[k][m[k]] for q, m in qq])
            if live.size and hunt.size:
                near[a + k] = bool(np.isfinite(cKDTree(live).query(hunt, distance_upper_bound=reach)[0]).any())
    edges = np.flatnonzero(np.diff(np.concatenate([[0], near.astype(np.int8), [0]])))
    return [(float(t[s]), float(t[min(e, t.size) - 1])) for s, e in zip(edges[::2], edges[1::2])]


def plot_run(path, out, species: list[str] | None = None, observables: list[str] | None = None) -> Path:
    """Draw a run file's observables over time and its events into ``out`` (FIG.png, .pdf or
    .svg); see :func:`run_figure`."""
    style.check_output(out)
    with style.paper():
        return style.save(run_figure(path, species, observables), out)


def run_figure(path, species: list[str] | None = None, observables: list[str] | None = None):
    """A run file's observables over time and its events.

    Parameters
    ----------
    path : str or Path
        A run file (simulated or imported tracks).
    species : list of str, optional
        Species drawn (default all).
    observables : list of str, optional
        Panels, in order (default every recorded one: polarization, rotation, nnd, speed, alive,
        then the others).

    Returns
    -------
    matplotlib.figure.Figure
        One axes per panel, then the event raster.
    """
    from ..io import open_run
    from ..tracks.runfile import is_tracked

    with open_run(path) as run:
        names = species or run.species
        for n in names:
            run[n]  # noqa: B018 - one line naming the allowed species
        obs = run.observables
        tracked = is_tracked(run)
        recorded = [o for o in ORDER if any(o in obs.get(n, {}) for n in names)]
        recorded += sorted({o for n in names for o in obs.get(n, {})} - set(recorded))
        panels = observables or recorded
        bad = [o for o in panels if o not in recorded]
        if bad:
            raise SchoolError(f"{run.path}: --observables {bad[0]!r}: not recorded (allowed: {', '.join(recorded)})")
        if not panels:
            raise SchoolError(f"{run.path}: no observables recorded for {', '.join(names)} (allowed: a run file "
                              "written by school run or school tracks import)")
        t = np.asarray(run.times, np.float64)
        ev = run.events
        prey = [n for n in names if run[n].role == "prey"]
        shaded = passes(run, prey)
        series = {(n, o): np.asarray(obs[n][o], np.float64) for n in names for o in panels if o in obs.get(n, {})}
        lengths = {n: float(np.mean(run[n].length)) if run[n].count else 1.0 for n in names}
        units = {o: next((_unit(run, n, o) for n in names if o in obs.get(n, {})), "") for o in panels}
        roles = {n: run[n].role for n in names}
        counts = {n: run[n].count for n in names}
        title = f"{Path(run.path).name}" + (f" — tracked data ({run.f['parameters'].attrs.get('tracks_format', '')})"
                                             if tracked else "")
    with style.paper():
        fig = style.figure(style.WIDTH, PANEL_HEIGHT * len(panels) + RASTER_HEIGHT)
        axes = fig.subplots(len(panels) + 1, 1, sharex=True,
                            gridspec_kw={"height_ratios": [PANEL_HEIGHT] * len(panels) + [RASTER_HEIGHT]})
        for ax, o in zip(axes, panels):
            for i, n in enumerate(names):
                y = series.get((n, o))
                if y is None or (o in GROUP_MEASURES and counts[n] < 2):
                    continue
                if o == "speed":
                    y = y / lengths[n]
                label = n if roles[n] == "prey" else f"{n} ({roles[n]})"
                ax.plot(t[:y.size], y, color=style.color(i), label=label)
            ax.set_ylabel(_label(o, units[o], tracked))
            if o in ("polarization", "rotation"):
                ax.set_ylim(-0.02, 1.02)
        _raster(axes[-1], ev, names, t)
        for ax in axes:
            for k, (a, b) in enumerate(shaded):
                ax.axvspan(a, max(b, a + (t[1] - t[0] if t.size > 1 else 0.0)), color=style.PASS_COLOR, alpha=0.12,
                           lw=0, label="predator pass" if k == 0 and ax is axes[0] else None)
        seen: dict = {}   # every species drawn in any panel, then the pass, once each
        for ax in axes:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                seen.setdefault(lab, h)
        labs = sorted(seen, key=lambda lab: lab == "predator pass")
        axes[0].legend([seen[lab] for lab in labs], labs, loc="upper left", bbox_to_anchor=(1.0, 1.0), title="species")
        axes[0].set_title(title, loc="left")
        axes[-1].set_xlabel("time (s)")
        if t.size:
            axes[-1].set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
        return fig


def _raster(ax, ev, names: list[str], t: np.ndarray) -> None:
    """Events of the drawn species as ticks, one row per kind that occurred."""
    kinds = list(ev["kind_names"])
    sp_names = list(ev["species_names"])
    want = [sp_names.index(n) for n in names if n in sp_names]
    keep = np.isin(ev["species"], want) if ev["kind"].size else np.zeros(0, bool)
    present = [k for k in sorted(set(kinds), key=lambda k: (EVENT_ORDER + tuple(kinds)).index(k))
               if (ev["kind"][keep] == kinds.index(k)).any()]
    ax.set_ylabel("events")
    ax.spines["left"].set_visible(False)
    if not present:
        ax.set_yticks([])
        ax.text(0.5, 0.5, "no events recorded", transform=ax.transAxes, ha="center", va="center", color="0.4")
        return
    for row, k in enumerate(present):
        for i, n in enumerate(names):
            if n not in sp_names:
                continue
            m = keep & (ev["kind"] == kinds.index(k)) & (ev["species"] == sp_names.index(n))
            if m.any():
                ax.plot(ev["time"][m], np.full(m.sum(), row), "|", color=style.color(i), ms=7, mew=0.8)
    ax.set_yticks(range(len(present)), [EVENT_LABELS.get(k, k) for k in present])
    ax.set_ylim(-0.6, len(present) - 0.4)
    ax.invert_yaxis()


__all__ = ["plot_run", "run_figure", "passes", "PASS_BL"]
