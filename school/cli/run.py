"""`school run`: simulate a scenario and write its run file, or resume a stopped run."""

from __future__ import annotations

import sys

from ..errors import SchoolError
from . import options


def add_parser(sub):
    p = sub.add_parser("run", help="simulate a scenario and write an H5MD run file",
                       description="Simulate CONFIG and write OUT.h5 (default runs/<config name>.h5), "
                                   "or continue a stopped run with --resume RUN.h5.")
    p.add_argument("config", nargs="?", help="scenario TOML file")
    options.output(p, "OUT.h5", "run file to write (default runs/<config name>.h5)")
    options.overrides(p, "override a config key, e.g. simulation.duration=5 or species.0.count=50 (repeatable)")
    options.seed(p)
    p.add_argument("--resume", metavar="RUN.h5", help="continue RUN.h5 from its last checkpoint")
    p.add_argument("--stop-at", type=float, metavar="T", help="stop cleanly at T s of simulated time (resume later)")
    p.add_argument("--max-wall", type=float, metavar="S", help="stop cleanly after S s of wall time (resume later)")
    options.no_progress(p)
    p.add_argument("--flush", type=float, default=0.5, metavar="S", help="longest wall time between flushes, s")
    return p


def run(args) -> int:
    from ..runner import run as run_scenario

    if args.resume:
        if args.config or args.overrides or args.seed is not None:
            raise SchoolError("--resume: a resumed run keeps its own config (allowed: school run --resume RUN.h5)")
        summary = run_scenario(None, args.resume, resume=True, progress=not args.no_progress,
                               flush_seconds=args.flush, max_wall=args.max_wall, stop_at=args.stop_at)
    else:
        if not args.config:
            raise SchoolError("run: give a config file (allowed: school run CONFIG [-o OUT.h5] or --resume RUN.h5)")
        summary = run_scenario(args.config, args.output, progress=not args.no_progress, overrides=args.overrides,
                               seed=args.seed, flush_seconds=args.flush, max_wall=args.max_wall,
                               stop_at=args.stop_at)
    print(summary.text())
    return 130 if summary.interrupted else 0
