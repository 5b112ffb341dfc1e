"""`school serve`: playback, the modelling mode or the animation mode as a web page (trame)."""

from __future__ import annotations


from . import options

QUICK = ("azimuth", "elevation", "distance", "fov", "target")   # options.shot's quick-shot flags


def add_parser(sub):
    p = sub.add_parser("serve", help="serve playback (or --model / --drive) as a web page, no display needed",
                       description="Serve RUN.h5 as a web page: the 3D view drawn on this machine, the time slider, "
                                   "play/pause, speed, cameras and the run's observables. With --model or --drive, "
                                   "the modelling or animation mode with the windows' controls. Listens on "
                                   "127.0.0.1 only unless --host says otherwise; from another machine use an SSH "
                                   "tunnel: ssh -N -L P:127.0.0.1:P USER@HOST, then open http://127.0.0.1:P/. "
                                   "Ctrl-C stops it. Controls: docs/interactive.md.")
    p.add_argument("file", nargs="?", metavar="RUN.h5|CONFIG",   # not "target": --target is the quick shot's
                   help="run file to play; with --model or --drive, the scenario TOML (optional)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--model", action="store_true", help="the modelling mode (school model) on CONFIG")
    mode.add_argument("--drive", action="store_true", help="the animation mode (school drive) on CONFIG")
    p.add_argument("--port", type=int, default=8080, metavar="P", help="port to listen on (default 8080; 0: any free)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 opens it to the network)")
    p.add_argument("--species", metavar="NAME", help="--model/--drive: the species to edit or drive")
    p.add_argument("--fish", type=int, default=0, metavar="K", help="--drive: index of the driven fish (default 0)")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="--model: where s saves (OUT.toml); --drive: record the session to this run file (RUN.h5)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="--drive: override a config key (repeatable)")
    options.shot(p, "starting camera: fixed | follow | orbit | top, or (playback) the name of a [[camera]] of the "
                    "run's config, as school render --camera (default follow)")
    p.add_argument("--size", default="960x540", metavar="WxH", help="size of the 3D view (default 960x540)")
    return p


def run(args) -> int:
    from ..errors import SchoolError
    from ..viz.scene import parse_size

    try:
        from .. import web
    except ImportError as exc:
        raise SchoolError(f"school serve needs trame ({exc.name} is missing) (allowed: pip install -e \".[web]\")") \
            from None
    from ..viz.camera import CAMERA_MODES

    size = parse_size(args.size)
    shot = options.make_shot(args, args.camera)   # the quick-shot flags checked before any file is read
    if not (0 <= args.port <= 65535):
        raise SchoolError(f"--port {args.port} is out of range (allowed: 0..65535)")
    if args.model:
        page = web.model_page(args.file, args.species, out=args.output, size=size)
        what = "the modelling mode"
    elif args.drive:
        quick = [f"--{k}" for k in QUICK if getattr(args, k) is not None]
        if args.camera not in CAMERA_MODES or quick:
            raise SchoolError(f"--drive: --camera {' '.join([args.camera, *quick])} is not a camera mode "
                              f"(allowed: --camera {' | '.join(CAMERA_MODES)}, without quick-shot flags)")
        page = web.drive_page(args.file, species=args.species, fish=args.fish, record=args.output,
                              overrides=args.overrides, size=size, camera=args.camera)
        what = "the animation mode"
    else:
        if args.file is None:
            raise SchoolError("serve: RUN.h5 is missing (allowed: school serve RUN.h5, school serve --model [CONFIG], "
                              "school serve --drive [CONFIG])")
        for flag in ("species", "output"):
            if getattr(args, flag) is not None:
                raise SchoolError(f"--{flag}: only with --model or --drive (allowed: school serve RUN.h5 [--port P] "
                                  "[--host H] [--camera C] [--size WxH])")
        page = web.run_page(args.file, size=size, camera=shot)   # an unknown name: the line render gives
        what = f"playback of {args.file} (camera {args.camera})"

    def announce(url: str) -> None:
        port = url.rsplit(":", 1)[1].strip("/")
        print(f"school serve: {what} at {url}", flush=True)
        if args.host in ("127.0.0.1", "localhost", "::1"):
            print(f"  this machine only; from another one: ssh -N -L {port}:127.0.0.1:{port} USER@THIS-HOST, "
                  f"then open http://127.0.0.1:{port}/", flush=True)

    with page.session:
        page.serve(host=args.host, port=args.port, announce=announce)
        rec = getattr(page.session, "recording", None)
        if rec is not None:
            print(f"recording {rec.path}: t = {page.session.time:.4g} s", flush=True)
    return 0
