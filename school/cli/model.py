"""`school model`: the modelling mode, one fish swimming in place while its species is edited."""

from __future__ import annotations


from . import options

DESCRIPTION = """Open a window with one fish swimming in place in its body frame. Sliders set the
propulsion mode, tail amplitude, wavelength, frequency, flexibility limit, body length and profile
width/depth; t and r preview a turn and a rapid start (their max-bend sliders too); s saves the
species as a TOML block that `school run` accepts. Controls: docs/interactive.md."""


def add_parser(sub):
    p = sub.add_parser("model", help="edit a species on one fish swimming in place (modelling mode)",
                       description=DESCRIPTION)
    options.config(p, "scenario TOML to take the species from (and save into)")
    options.species(p, "species to edit (default the config's first swimmer)")
    options.output(p, "OUT.toml", "save here instead of into CONFIG: a new scenario file, or an existing one whose "
                   "species of the same name is replaced (default CONFIG, or NAME.toml without a config)")
    options.size(p)
    return p


def run(args) -> int:
    from ..errors import SchoolError
    from ..interactive.model import Modeller
    from ..interactive.window import require_display

    require_display("model")
    if args.config is None and args.species is not None:
        raise SchoolError("--species: needs a CONFIG to take the species from (allowed: school model CONFIG "
                          "--species NAME)")
    if args.config is not None:
        m = Modeller.from_config(args.config, args.species, out=args.output, size=args.size)
    else:
        m = Modeller(out=args.output, size=args.size)
    with m:
        m.show()
    return 0
