"""`school info`: what a run file holds and whether it was closed cleanly (as text, or JSON)."""

from __future__ import annotations

import json

import numpy as np

from . import options


def add_parser(sub):
    p = sub.add_parser("info", help="show species, frames, events and status of a run file")
    options.run_file(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON (observables' final and mean values)")
    return p


def summary(r) -> dict:
    """What ``school info`` reports about an open run, as plain JSON-ready values."""
    from ..tracks.runfile import is_tracked

    st = r.status
    if st["closed_cleanly"]:
        state = "closed cleanly"
    elif r.live:
        state = "being written"
    else:
        state = "not closed (the writer was killed or crashed; every flushed frame is kept)"
    t = r.times
    obs = r.observables
    species = {}
    for name in r.species:
        sp = r[name]
        measures = {}
        for oname, v in obs.get(name, {}).items():
            v = np.asarray(v, np.float64)
            fin = v[np.isfinite(v)]
            if fin.size:
                measures[oname] = {"final": float(v[-1]), "mean": float(fin.mean())}
        species[name] = {"count": int(sp.count), "body": sp.body, "role": sp.role, "propulsion": sp.propulsion,
                         "segments": int(sp.segments),
                         "mean_length_m": float(np.mean(sp.length)) if sp.count else 0.0, "observables": measures}
    capped = {name: r.f["particles"][name].attrs.get("capped_steps") for name in r.species}
    capped = {k: int(v) for k, v in capped.items() if v is not None}  # none in files from before the guard
    return {"path": str(r.path), "software_version": r.software_version, "seed": int(r.seed), "dt": float(r.dt),
            "tracked": is_tracked(r), "frames": int(r.n_frames), "duration": float(r.duration),
            "first_time": float(t[0]) if t.size else None, "last_time": float(t[-1]) if t.size else None,
            "state": state, "closed_cleanly": bool(st["closed_cleanly"]), "live": bool(r.live),
            "stop_reason": st["stop_reason"] if st["closed_cleanly"] or r.live else "unknown",
            "species": species, "events": {k: int(v) for k, v in r.event_counts().items()},
            "impulse_guard": capped or None}


def run(args) -> int:
    from ..io import open_run

    with open_run(args.run) as r:
        s = summary(r)
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    print(s["path"])
    print(f"  written by school {s['software_version']}, seed {s['seed']}, dt {s['dt']:g} s"
          + ("; tracked data (imported, lengths in BL)" if s["tracked"] else ""))
    n, dur = s["frames"], s["duration"]
    fr = f"{(n - 1) / dur:.4g} frames/s" if n > 1 and dur > 0 else ""
    print(f"  frames {n}, duration {dur:.6g} s {fr}".rstrip())
    if s["first_time"] is not None:
        print(f"  first frame t = {s['first_time']:g} s, last frame t = {s['last_time']:g} s")
    clean = {"closed cleanly": "yes",
             "being written": "no: being written now (its writer holds the file; these are the frames flushed so far)",
             }.get(s["state"], "no (the writer was killed or crashed; every flushed frame is kept)")
    print(f"  closed cleanly: {clean}")
    print(f"  stop reason: {s['stop_reason']}")
    print("  species:")
    for name, sp in s["species"].items():
        print(f"    {name}: {sp['count']} {sp['body']} {sp['role']} ({sp['propulsion']}, {sp['segments']} segments, "
              f"length {sp['mean_length_m']:.3g} m)")
        for oname, v in sp["observables"].items():
            print(f"      {oname}: final {v['final']:.4g}, mean {v['mean']:.4g}")
    guard = s["impulse_guard"]
    if guard is not None:
        acted = [f"{name} {c} fish·steps" for name, c in guard.items() if c]
        print("  impulse guard: " + ("unknown (counted when the run closes)" if not s["closed_cleanly"] else
                                     f"acted ({', '.join(acted)}): fluid impulses were capped, the step is too large "
                                     "for these fish" if acted else "never acted"))
    ev = ", ".join(f"{k} {v}" for k, v in s["events"].items())
    print(f"  events: {sum(s['events'].values())} ({ev})")
    return 0
