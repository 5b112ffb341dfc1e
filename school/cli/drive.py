"""`school drive`: the animation mode, a fish steered through the water with the mouse and keys."""

from __future__ import annotations

from . import options

DESCRIPTION = """Open a window with a fish swimming under live propulsion dynamics. Click or drag on
the water to set the direction to swim toward; Up/Down change speed, Left/Right turn, space makes a
rapid start; the camera follows. With -o the session is recorded to a run file for `school info`,
`school render` and `school play`. Controls: docs/interactive.md."""


def add_parser(sub):
    p = sub.add_parser("drive", help="steer a fish (or lead a config's school) with the mouse and keys (animation mode)",
                       description=DESCRIPTION)
    options.config(p, "scenario TOML (default one fish of the default species)")
    options.output(p, "RUN.h5", "record the session to this run file")
    options.overwrite(p, "replace an existing -o file (never CONFIG)")
    options.species(p, "species of the driven fish (default the first swimmer species)")
    p.add_argument("--fish", type=int, default=0, metavar="K", help="index of the driven fish in its species (default 0)")
    options.overrides(p, "override a config key (repeatable)")
    options.camera(p)
    options.size(p)
    return p


def run(args) -> int:
    from ..interactive.drive import Driver
    from ..interactive.window import require_display

    if args.output is not None:
        from ..io.outputs import check_output

        check_output(args.output, inputs=[args.config], overwrite=args.overwrite)
    require_display("drive")
    with Driver(args.config, species=args.species, fish=args.fish, record=args.output, overrides=args.overrides,
                camera=args.camera, size=args.size) as d:
        d.show()
        if d.recording is not None:
            print(f"recording {d.recording.path}: t = {d.time:.4g} s")
    return 0
