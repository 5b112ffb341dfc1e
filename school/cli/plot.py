"""`school plot`: a run file, imported tracks or a sweep summary as a figure for a paper."""

from __future__ import annotations


def _list(text: str | None) -> list[str] | None:
    return [x.strip() for x in text.split(",") if x.strip()] if text else None


def add_parser(sub):
    p = sub.add_parser("plot", help="draw a run's observables over time, or a sweep summary as a phase diagram",
                       description="RUN.h5 or TRACKS.h5: one panel per observable over time (polarization, rotation, "
                                   "nearest-neighbour distance in BL, speed in BL/s, alive, and any other recorded), "
                                   "a raster of events below, predator passes shaded, a legend per species. "
                                   "OUT_DIR/summary.csv: the final or mean observables against the swept key, seeds as "
                                   "points and their mean as a line (two swept keys: heat maps). See docs/analysis.md.")
    p.add_argument("source", metavar="RUN.h5|TRACKS.h5|summary.csv", help="run file, tracks file or sweep summary")
    p.add_argument("-o", "--output", metavar="FIG", help="FIG.png, .pdf or .svg (default: the input's name, .png)")
    p.add_argument("--species", metavar="A,B", help="run files: species to draw (default all)")
    p.add_argument("--observables", metavar="a,b", help="panels, in order (default every recorded observable)")
    p.add_argument("--stat", choices=("mean", "final"), default="mean",
                   help="summaries: each run's mean (default) or final value")
    return p


def run(args) -> int:
    from pathlib import Path

    from ..plots import plot

    out = args.output or str(Path(args.source).with_suffix(".png"))
    path = plot(args.source, out, species=_list(args.species), observables=_list(args.observables), stat=args.stat)
    print(f"wrote {path}")
    return 0
