"""`school compare`: a model run against tracked data (or any two runs), measure by measure."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("compare", help="distances between two runs' distributions (a model and tracked data)",
                       description="Measure both files the same way (school.analysis: polarization, rotation, "
                                   "nearest-neighbour distance, speed, turning rate, group spread, neighbour distance "
                                   "and bearing, the neighbour density map, speed-polarization correlation), in 2D "
                                   "when either is planar tracking data, and print per measure a distance "
                                   "(Kolmogorov-Smirnov D, 0..1) and the Wasserstein distance in the measure's unit. "
                                   "-o writes the overlaid histograms and neighbour maps. See docs/analysis.md.")
    p.add_argument("run", metavar="RUN.h5", help="the model's run file")
    p.add_argument("tracks", metavar="TRACKS.h5", help="tracked data (school tracks import), or another run")
    p.add_argument("-o", "--output", metavar="REPORT", help="report.html (figure and table) or .png, .pdf, .svg")
    p.add_argument("--species", metavar="NAME", help="species of RUN.h5 (default its first prey)")
    p.add_argument("--tracks-species", metavar="NAME", help="species of TRACKS.h5 (default its first prey)")
    p.add_argument("--from", dest="t_from", type=float, default=0.0, metavar="T",
                   help="leave out RUN.h5's frames before T s (its transient)")
    return p


def run(args) -> int:
    from ..analysis.distance import compare_runs, total
    from ..plots.compare import REPORT_EXT, table, write_report

    if args.output:
        from pathlib import Path

        from ..errors import SchoolError

        if Path(args.output).suffix.lower() not in REPORT_EXT:
            raise SchoolError(f"-o {args.output}: unknown report type (allowed: {', '.join(REPORT_EXT)})")
    a, b, ds = compare_runs(args.run, args.tracks, args.species, args.tracks_species, args.t_from)
    print(f"{a.label} ({a.frames} frames) vs {b.label} ({b.frames} frames), {min(a.dims, b.dims)}D")
    print(f"  {'measure':<20} {'distance':>9} {'Wasserstein':>12}  {'unit':<6} median (or r): model / data")
    for name, d, w, unit, med in table(ds):
        print(f"  {name:<20} {d:>9} {w:>12}  {unit:<6} {med}")
    print(f"  summed distance {total(ds):.4f}")
    if args.output:
        print(f"wrote {write_report(a, b, ds, args.output)}")
    return 0
