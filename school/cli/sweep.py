"""`school sweep`: many variants of a scenario (a grid or random samples, times seeds) on Dask."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("sweep", help="run the variants of a sweep file on a Dask cluster",
                       description="Run every variant of SWEEP.toml (a base config, a [sweep] grid or samples, "
                                   "and seeds; see docs/sweep.md) as one Dask task each, writing OUT_DIR/<variant>.h5 "
                                   "and OUT_DIR/summary.csv. Rerunning skips complete variants and resumes partial "
                                   "ones.")
    p.add_argument("sweep", metavar="SWEEP.toml", help="sweep file")
    p.add_argument("-o", "--output", metavar="OUT_DIR", help="directory of the run files (default runs/<sweep name>)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="tcp://host:port of a running Dask scheduler (default: start a local cluster)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default min(cores, variants)); with --scheduler, wait for N workers")
    p.add_argument("--dry-run", action="store_true", help="validate the sweep and list its variants; run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def run(args) -> int:
    from ..distributed.sweep import run_sweep
    from ..distributed.sweep_config import load_sweep

    sw = load_sweep(args.sweep)
    if args.dry_run:
        for v in sw.variants:
            print(v.name, " ".join(f"{k}={val!r}" for k, val in v.overrides.items()))
        print(f"{len(sw.variants)} variants of {sw.base} ({sw.mode}); nothing run")
        return 0
    res = run_sweep(sw, args.output, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress)
    print(res.text())
    return 1 if res.failed else 0
