"""`school run`: simulate a scenario and write its run file, or resume a stopped run."""

from __future__ import annotations

from ..errors import SchoolError
from . import options


def add_parser(sub):
    p = sub.add_parser("run", help="simulate a scenario and write an H5MD run file",
                       description="Simulate CONFIG and write OUT.h5 (default runs/<config name>.h5), "
                                   "or continue a stopped, killed or truncated run with --resume RUN.h5 "
                                   "(or CONFIG --resume -o RUN.h5, which also checks CONFIG is the run's). "
                                   "An existing output is refused unless --overwrite is given.")
    p.add_argument("config", nargs="?", help="scenario TOML file")
    options.output(p, "OUT.h5", "run file to write (default runs/<config name>.h5)")
    options.overrides(p, "override a config key, e.g. simulation.duration=5 or species.0.count=50 (repeatable)")
    options.seed(p)
    p.add_argument("--resume", metavar="RUN.h5", nargs="?", const=True,
                   help="continue RUN.h5 (or the -o file) from its newest intact checkpoint")
    options.overwrite(p, "replace an existing output (never the config itself, nor a file being written)")
    p.add_argument("--stop-at", type=float, metavar="T", help="stop cleanly at T s of simulated time (resume later)")
    p.add_argument("--max-wall", type=float, metavar="S", help="stop cleanly after S s of wall time (resume later)")
    options.no_progress(p)
    p.add_argument("--flush", type=float, default=0.5, metavar="S", help="longest wall time between flushes, s")
    return p


def _resumed_file(args):
    """The run file --resume continues: its argument, or -o, or CONFIG's default output."""
    from pathlib import Path

    named = args.resume if isinstance(args.resume, str) else None
    if named is not None and args.output is not None and Path(named) != Path(args.output):
        raise SchoolError(f"--resume {named} and -o {args.output} name two files (allowed: one run file to "
                          "continue: --resume RUN.h5, or CONFIG --resume -o RUN.h5)")
    path = named or args.output
    if path is None and args.config:
        path = Path("runs") / f"{Path(args.config).stem}.h5"
    if path is None:
        raise SchoolError("--resume: give the run file to continue (allowed: school run --resume RUN.h5)")
    return path


def run(args) -> int:
    from ..runner import run as run_scenario

    if args.resume:
        if args.overrides or args.seed is not None:
            raise SchoolError("--resume: a resumed run keeps its own config (allowed: school run --resume RUN.h5)")
        if args.overwrite:
            raise SchoolError("--resume continues its run file and --overwrite replaces one (allowed: one of them)")
        summary = run_scenario(args.config, _resumed_file(args), resume=True, progress=not args.no_progress,
                               flush_seconds=args.flush, max_wall=args.max_wall, stop_at=args.stop_at)
    else:
        if not args.config:
            raise SchoolError("run: give a config file (allowed: school run CONFIG [-o OUT.h5] or --resume RUN.h5)")
        summary = run_scenario(args.config, args.output, progress=not args.no_progress, overrides=args.overrides,
                               seed=args.seed, flush_seconds=args.flush, max_wall=args.max_wall,
                               stop_at=args.stop_at, overwrite=args.overwrite)
    print(summary.text())
    return 130 if summary.interrupted else 0
