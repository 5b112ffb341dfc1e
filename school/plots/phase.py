"""A sweep's ``summary.csv`` as a phase diagram.

One swept key: the final or mean observables against it, every seed a point and their mean a line;
polarization and rotation share the first panel with the Tunstrøm state of the means written above
it, so the Couzin et al. (2002) swarm → torus → parallel transition reads at a glance. Two swept
keys: a heat map per observable of the mean over seeds.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import SchoolError
from . import style

LABELS = {"polarization": "polarization $O_p$", "rotation": "rotation $O_r$", "distance": "summed distance to the data",
          "nnd": "nearest-neighbour distance (BL)", "speed": "speed", "alive": "fish alive"}
STATE_NAMES = {"swarm": "swarm", "mill": "torus", "polarized": "parallel", "transition": "mixed"}
DEFAULT = ("polarization", "rotation", "nnd", "speed")


def _value(text: str):
    """A summary cell as a number when it is one, else its text (a list, a name)."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        return text
    return v


def read(path) -> tuple[list[str], list[dict]]:
    """(swept keys, complete rows) of a summary.csv."""
    import csv

    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
            header = list(rows[0].keys()) if rows else []
    except OSError as exc:
        raise SchoolError(f"{path}: cannot read ({exc.strerror})") from None
    if not header or "seed" not in header or header[:4] != ["variant", "status", "action", "message"]:
        raise SchoolError(f"{path}: not a sweep summary (allowed: OUT_DIR/summary.csv written by school sweep or "
                          "school fit)")
    keys = header[4:header.index("seed")]
    done = [r for r in rows if r["status"] == "complete"]
    if not done:
        raise SchoolError(f"{path}: no complete variant to draw (allowed: a summary with complete rows)")
    if not keys:
        raise SchoolError(f"{path}: no swept key, only seeds (allowed: a sweep over one or two keys)")
    return keys, done


def _speed_scale(rows: list[dict]) -> tuple[float, str]:
    """Divide summary speeds (m/s) by the runs' mean body length when a run file says it."""
    from ..io import open_run

    for r in rows:
        f = Path(r.get("file", ""))
        if f.is_file():
            try:
                with open_run(f, check=False) as run:
                    sp = next((n for n in run.species if run[n].role == "prey"), run.species[0])
                    return float(np.mean(run[sp].length)), "speed (BL/s)"
            except SchoolError:
                continue
    return 1.0, "speed (m/s)"


def plot_summary(path, out, stat: str = "mean", observables: list[str] | None = None) -> Path:
    """Draw a sweep summary into ``out`` (FIG.png, .pdf or .svg); see :func:`summary_figure`."""
    style.check_output(out)
    with style.paper():
        return style.save(summary_figure(path, stat, observables), out)


def summary_figure(path, stat: str = "mean", observables: list[str] | None = None):
    """A sweep summary as a phase diagram (one key) or heat maps (two keys).

    Parameters
    ----------
    path : str or Path
        summary.csv.
    stat : {'mean', 'final'}
        Which column of each observable.
    observables : list of str, optional
        Default polarization, rotation, nnd, speed.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if stat not in ("mean", "final"):
        raise SchoolError(f"--stat {stat!r} (allowed: mean, final)")
    keys, rows = read(path)
    obs = observables or list(DEFAULT)
    have = [c[:-len("_mean")] for c in rows[0] if c.endswith("_mean")]
    have += [c for c in ("distance",) if c in rows[0]]     # a fit's summed distance to the data
    bad = [o for o in obs if o not in have]
    if bad:
        raise SchoolError(f"{path}: --observables {bad[0]!r}: no such column (allowed: {', '.join(have)})")
    scale, speed_label = _speed_scale(rows) if "speed" in obs else (1.0, "")
    labels = {**LABELS, "speed": speed_label}

    def col(o):
        c = f"{o}_{stat}" if f"{o}_{stat}" in rows[0] else o
        v = np.array([float(r[c]) if r[c] not in ("", "nan") else math.nan for r in rows])
        return v / scale if o == "speed" else v

    if len(keys) == 1:
        return _lines(path, keys[0], rows, obs, col, labels, stat)
    if len(keys) == 2:
        return _heat(path, keys, rows, obs, col, labels, stat)
    raise SchoolError(f"{path}: {len(keys)} swept keys (allowed: one key for a phase diagram, two for heat maps)")


def _axis(rows, key) -> tuple[np.ndarray, list, bool]:
    """x per row, the distinct values in order, and whether they are numbers."""
    vals = [_value(r[key]) for r in rows]
    numeric = all(isinstance(v, float) for v in vals)
    uniq = sorted(set(vals)) if numeric else list(dict.fromkeys(vals))
    x = np.array(vals, float) if numeric else np.array([uniq.index(v) for v in vals], float)
    return x, uniq, numeric


def _lines(path, key, rows, obs, col, labels, stat):
    x, uniq, numeric = _axis(rows, key)
    xs = np.array(uniq, float) if numeric else np.arange(len(uniq), dtype=float)
    panels = [["polarization", "rotation"]] if "polarization" in obs and "rotation" in obs else []
    panels += [[o] for o in obs if not (panels and o in panels[0])]
    with style.paper():
        fig = style.figure(style.WIDTH, 1.9 * len(panels) + 0.4)
        axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
        for ax, group in zip(axes, panels):
            for i, o in enumerate(group):
                y = col(o)
                c = style.color(i if len(group) > 1 else 0)
                mean = np.array([np.nanmean(y[x == v]) if np.isfinite(y[x == v]).any() else np.nan for v in xs])
                ax.plot(x, y, "o", ms=3.2, color=c, alpha=0.55, mec="none",
                        label=f"{labels.get(o, o)}, each seed" if len(group) > 1 else "each seed")
                ax.plot(xs, mean, "-", color=c, lw=1.4, label=f"{labels.get(o, o)}, mean" if len(group) > 1 else "mean")
            ax.set_ylabel(" / ".join(labels.get(o, o) for o in group) if len(group) > 1 else labels.get(group[0], group[0]))
            if group[0] in ("polarization", "rotation"):
                ax.set_ylim(-0.02, 1.2 if len(group) > 1 else 1.05)   # room for the state names
            ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
        if panels and panels[0] == ["polarization", "rotation"]:
            _states(axes[0], x, xs, col("polarization"), col("rotation"))
        axes[0].set_title(f"{Path(path).parent.name or Path(path).name}: {stat} over each run", loc="left")
        axes[-1].set_xlabel(key)
        if not numeric:
            axes[-1].set_xticks(xs, [str(u) for u in uniq])
        return fig


def _states(ax, x, xs, pol, rot) -> None:
    """The Tunstrøm state of the seeds' mean O_p and O_r at each swept value, above the panel."""
    from ..analysis.frame import classify

    for v in xs:
        m = x == v
        p, r = np.nanmean(pol[m]), np.nanmean(rot[m])
        if math.isfinite(p) and math.isfinite(r):
            ax.text(v, 1.1, STATE_NAMES[classify(p, r)], ha="center", va="center", fontsize=6.5, color="0.25")


def _heat(path, keys, rows, obs, col, labels, stat):
    x, ux, nx = _axis(rows, keys[0])
    y, uy, ny = _axis(rows, keys[1])
    xs = np.array(ux, float) if nx else np.arange(len(ux), dtype=float)
    ys = np.array(uy, float) if ny else np.arange(len(uy), dtype=float)
    ncol = min(2, len(obs))
    nrow = int(math.ceil(len(obs) / ncol))
    with style.paper():
        fig = style.figure(style.WIDTH, 2.6 * nrow + 0.3)
        axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
        for ax, o in zip(axes, obs):
            v = col(o)
            grid = np.full((ys.size, xs.size), np.nan)
            for j, yv in enumerate(ys):
                for i, xv in enumerate(xs):
                    m = (x == xv) & (y == yv) & np.isfinite(v)
                    if m.any():
                        grid[j, i] = v[m].mean()
            img = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis",
                            vmin=0.0 if o in ("polarization", "rotation") else None,
                            vmax=1.0 if o in ("polarization", "rotation") else None)
            ax.set_xticks(range(xs.size), [f"{u:g}" if nx else str(u) for u in ux])
            ax.set_yticks(range(ys.size), [f"{u:g}" if ny else str(u) for u in uy])
            ax.set_xlabel(keys[0])
            ax.set_ylabel(keys[1])
            ax.set_title(f"{labels.get(o, o)}, {stat} over seeds")
            fig.colorbar(img, ax=ax, shrink=0.9)
        for ax in axes[len(obs):]:
            ax.set_visible(False)
        return fig


__all__ = ["plot_summary", "summary_figure", "read"]
