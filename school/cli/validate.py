"""`school validate`: check a scenario file, print its memory estimate, and run nothing."""

from __future__ import annotations

from . import options


def add_parser(sub):
    p = sub.add_parser("validate", help="check a scenario config and run nothing")
    p.add_argument("config", help="scenario TOML file")
    options.overrides(p, "override a config key before checking (repeatable)")
    options.seed(p)
    p.add_argument("--print", dest="show", action="store_true", help="print the fully resolved config as TOML")
    return p


def run(args) -> int:
    from ..config import load_config
    from ..memory import available, estimate, size_text

    cfg = load_config(args.config, args.overrides, args.seed)  # refuses a run this machine cannot hold
    if args.show:
        print(cfg.to_toml(), end="")
    s = cfg.simulation
    species = ", ".join(f"{sp.name} ×{sp.count}" for sp in cfg.species)
    frames = int(s.duration * s.frame_rate) + 1
    have, what = available()
    print(f"{args.config}: ok: {species}; {s.duration:g} s at dt {s.dt:g} s, ~{frames} frames, seed {s.seed}, "
          f"behaviour {getattr(cfg.behaviour, 'model', 'none')}, {len(cfg.script)} script entries; "
          f"memory {estimate(cfg).text()} of {size_text(have)} ({what})")
    return 0
