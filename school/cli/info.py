"""`school info`: what a run file holds and whether it was closed cleanly."""

from __future__ import annotations

import numpy as np

from . import options


def add_parser(sub):
    p = sub.add_parser("info", help="show species, frames, events and status of a run file")
    options.run_file(p)
    return p


def run(args) -> int:
    from ..io import open_run

    with open_run(args.run) as r:
        st = r.status
        print(f"{r.path}")
        print(f"  written by school {r.software_version}, seed {r.seed}, dt {r.dt:g} s")
        t = r.times
        fr = f"{(r.n_frames - 1) / r.duration:.4g} frames/s" if r.n_frames > 1 and r.duration > 0 else ""
        print(f"  frames {r.n_frames}, duration {r.duration:.6g} s {fr}".rstrip())
        if t.size:
            print(f"  first frame t = {t[0]:g} s, last frame t = {t[-1]:g} s")
        if st["closed_cleanly"]:
            clean = "yes"
        elif r.live:
            clean = "no: being written now (its writer holds the file; these are the frames flushed so far)"
        else:
            clean = "no (the writer was killed or crashed; every flushed frame is kept)"
        print(f"  closed cleanly: {clean}")
        print(f"  stop reason: {st['stop_reason'] if st['closed_cleanly'] or r.live else 'unknown'}")
        obs = r.observables
        print("  species:")
        for name in r.species:
            sp = r[name]
            print(f"    {name}: {sp.count} {sp.body} {sp.role} ({sp.propulsion}, {sp.segments} segments, "
                  f"length {float(np.mean(sp.length)) if sp.count else 0:.3g} m)")
            for oname, v in obs.get(name, {}).items():
                v = np.asarray(v, np.float64)
                fin = v[np.isfinite(v)]
                if fin.size:
                    print(f"      {oname}: final {v[-1]:.4g}, mean {fin.mean():.4g}")
        capped = {name: r.f["particles"][name].attrs.get("capped_steps") for name in r.species}
        capped = {k: int(v) for k, v in capped.items() if v is not None}  # none in files from before the guard
        if capped and not st["closed_cleanly"]:
            print("  impulse guard: unknown (counted when the run closes)")
        elif capped:
            acted = [f"{name} {c} fish·steps" for name, c in capped.items() if c]
            print("  impulse guard: " + (f"acted ({', '.join(acted)}): fluid impulses were capped, "
                                         "the step is too large for these fish" if acted else "never acted"))
        counts = r.event_counts()
        ev = ", ".join(f"{k} {v}" for k, v in counts.items())
        print(f"  events: {sum(counts.values())} ({ev})")
    return 0
