"""Figures for papers: ``school plot`` on a run file, imported tracks or a sweep summary, and the
comparison figure of ``school compare``.

>>> from school.plots import plot
>>> plot("runs/school.h5", "school.png")                              # doctest: +SKIP
>>> plot("runs/sweep_couzin/summary.csv", "phase.png")                # doctest: +SKIP

* :mod:`.timeline`: a run's observables over time, its events and predator passes;
* :mod:`.phase`: a sweep's phase diagram or heat maps;
* :mod:`.compare`: histograms and neighbour maps of two runs, and the HTML report;
* :mod:`.style`: the paper style and output files.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import SchoolError


def plot(source, out, species: list[str] | None = None, observables: list[str] | None = None,
         stat: str = "mean") -> Path:
    """Draw ``source``: a run file (simulated or tracks) over time, or a ``summary.csv`` as a
    phase diagram.

    Parameters
    ----------
    source : str or Path
        RUN.h5, TRACKS.h5 or OUT_DIR/summary.csv.
    out : str or Path
        FIG.png, .pdf or .svg.
    species : list of str, optional
        Run files: the species drawn (default all).
    observables : list of str, optional
        The panels (default every recorded observable; for a summary polarization, rotation, nnd, speed).
    stat : {'mean', 'final'}
        Summaries: which value of each run.

    Returns
    -------
    Path
    """
    p = Path(str(source))
    if p.suffix.lower() == ".csv":
        if species:
            raise SchoolError(f"{p}: --species is for run files (allowed: a summary's species is set by its sweep)")
        from .phase import plot_summary

        return plot_summary(p, out, stat, observables)
    from .timeline import plot_run

    return plot_run(p, out, species, observables)


__all__ = ["plot"]
