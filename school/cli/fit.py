"""`school fit`: sweep model parameters on Dask and rank the variants by their distance to tracked data."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("fit", help="fit config keys to tracked data with a Dask sweep ranked by distance",
                       description="Run every combination of --values of --keys from BASE.toml (the existing Dask "
                                   "sweep, written as OUT_DIR/fit_sweep.toml), measure each run like TRACKS.h5 "
                                   "(school compare's measures) and rank the variants by their summed distance. "
                                   "Writes OUT_DIR/summary.csv (the sweep's columns plus distance, rank and "
                                   "distance_<measure>) and OUT_DIR/best.toml. Example: --keys "
                                   "behaviour.couzin.orientation_width --values 0,2,4,8. See docs/analysis.md.")
    p.add_argument("tracks", metavar="TRACKS.h5", help="tracked data (school tracks import) or a run file")
    p.add_argument("--config", required=True, metavar="BASE.toml", help="the scenario whose keys are fitted")
    p.add_argument("--keys", required=True, metavar="KEY,KEY", help="dotted config keys to sweep, comma-separated")
    p.add_argument("--values", action="append", required=True, metavar="V,V,...",
                   help="grid values of one key as comma-separated TOML values; one --values per key, in the "
                        "order of --keys")
    p.add_argument("--seeds", metavar="S,S", help="seeds of each combination (default the config's seed)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key in every variant, e.g. simulation.duration=60 (repeatable)")
    p.add_argument("--from", dest="t_from", type=float, default=0.0, metavar="T",
                   help="leave out each variant's frames before T s (its transient)")
    p.add_argument("--species", metavar="NAME", help="the model's species (default its first prey)")
    p.add_argument("--tracks-species", metavar="NAME", help="the data's species (default its first prey)")
    p.add_argument("-o", "--output", metavar="OUT_DIR", help="directory of the runs (default runs/fit_<tracks name>)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="tcp://host:port of a running Dask scheduler")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default min(cores, variants))")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def run(args) -> int:
    from ..analysis.fit import fit, parse_set, parse_values
    from ..errors import SchoolError

    keys = [k.strip() for k in args.keys.split(",") if k.strip()]
    values = [parse_values(v, k) for v, k in zip(args.values, keys + [""] * len(args.values))]
    seeds = None
    if args.seeds:
        try:
            seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
        except ValueError:
            raise SchoolError(f"--seeds {args.seeds!r} (allowed: comma-separated integers)") from None
    res = fit(args.tracks, args.config, keys, values, out_dir=args.output, seeds=seeds, fixed=parse_set(args.set),
              species=args.species, tracks_species=args.tracks_species, t_from=args.t_from,
              scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress)
    print(res.text())
    return 0 if res.best is not None else 1
