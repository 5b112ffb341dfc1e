"""What recording at 30 frames/s adds to the step time: 1000 fish, 20 segments.

Runs the same stage twice from the same state, once stepping only and once
stepping and recording (the runner's recorder: float32 buffers, gzip+shuffle,
SWMR, flushes every 0.5 s, checkpoints every simulated second), and also
times the recorder's calls alone. The overhead is

    (wall time with recording − wall time without) / wall time without

and, less sensitive to a busy machine, the recorder's own time (frames,
observables, events, flushes, plus one checkpoint per simulated second) over
the step time; that one must stay at or below 15 %. The observables are the
run's own (``Stage.observables``: mean speed and the school measures).
Frames are gzip-compressed on a worker thread, so the script also reports
the process CPU time with and without recording, which counts that thread.

Usage::

    NUMBA_CACHE_DIR=.numba_cache python scripts/bench_recording.py [--fish 1000] [--seconds 1.0]

Writes ``bench-results/recording.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fish", type=int, default=1000)
    ap.add_argument("--segments", type=int, default=20)
    ap.add_argument("--frame-rate", type=float, default=30.0)
    ap.add_argument("--seconds", type=float, default=None, help="simulated seconds per measurement")
    ap.add_argument("--dt", type=float, default=None, help="physics step, s (default: the stable limit, at most 0.002)")
    ap.add_argument("--out", default="bench-results/recording.json")
    args = ap.parse_args(argv)

    from school.config import parse_config
    from school.scenario import build
    from school.simulation import max_dt
    from school.species import Body
    from school import threads
    from school.timing import PhaseTimer

    body = Body(segments=args.segments)
    limit = min(max_dt(body, 0.3 * 0.9), max_dt(body, 0.3 * 1.1))
    dt = args.dt or min(0.002, float(f"{0.95 * limit:.2g}"))
    radius = 0.5 * 0.3 * (args.fish ** (1 / 3)) * 1.6 + 0.5
    data = {
        "simulation": {"duration": 60.0, "dt": dt, "frame_rate": args.frame_rate, "seed": 1},
        "species": [{"name": "mackerel", "count": args.fish, "segments": args.segments, "length": 0.3,
                     "length_jitter": 0.1, "initial": {"layout": "sphere", "radius": radius, "speed": 0.5}}],
        "script": [{"time": 0.0, "species": "mackerel", "command": "steady", "frequency": 4.0}],
    }
    cfg = parse_config(data, "bench")
    spf = 1.0 / (args.frame_rate * dt)
    frames = 30 if args.seconds is None else max(3, int(args.seconds * args.frame_rate))
    n_steps = int(round(frames * spf))

    stage = build(cfg)
    sim = stage.sim
    for _ in range(20):  # compile and settle
        stage.step()
    state = stage.state_dict()

    def loop(recording=None):
        """n_steps of the run loop (stage.step, then recording.after_step); the recorder's own time."""
        stage.load_state(state)
        sim.timer = PhaseTimer()  # times the "recording" phase of after_step
        t0 = time.perf_counter()
        c0 = time.process_time()
        for _ in range(n_steps):
            ev = stage.step()
            if recording is not None:
                recording.after_step(ev)
        if recording is not None:
            with sim.timer("recording"):
                recording.recorder.flush()  # the worker thread's pending gzip counts too
        return time.perf_counter() - t0, sim.timer.seconds.get("recording", 0.0), time.process_time() - c0

    results = {"plain": [], "recorded": [], "recorder_only": [], "cpu_plain": [], "cpu_recorded": []}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(2):
            wall, _, cpu = loop()
            results["plain"].append(wall)
            results["cpu_plain"].append(cpu)
            path = Path(tmp) / f"bench{rep}.h5"
            stage.load_state(state)
            recording = stage.recording(path, flush_seconds=0.5, checkpoints=False)  # one timed apart below
            recording.start()
            recording.record_initial()
            wall, rt, cpu = loop(recording)
            results["cpu_recorded"].append(cpu)
            c0 = time.perf_counter()
            recording.checkpoint()
            ck = time.perf_counter() - c0
            recording.close("bench")
            size = path.stat().st_size
            results["recorded"].append(wall)
            results["recorder_only"].append(rt)
    plain = min(results["plain"])
    recorded = min(results["recorded"])
    rec_only = min(results["recorder_only"])
    step_ms = plain / n_steps * 1e3
    overhead_wall = (recorded - plain) / plain
    overhead_own = rec_only / plain
    overhead_cpu = (min(results["cpu_recorded"]) - min(results["cpu_plain"])) / min(results["cpu_plain"])
    ck_per_step = ck / (1.0 / dt) / (plain / n_steps)  # one checkpoint per simulated second
    out = {
        "fish": args.fish, "segments": args.segments, "frame_rate": args.frame_rate, "dt": dt,
        "steps": n_steps, "frames": frames, "steps_per_frame": spf,
        "step_ms": step_ms, "plain_s": results["plain"], "recorded_s": results["recorded"],
        "recorder_s": results["recorder_only"],
        "record_ms_per_frame": rec_only / frames * 1e3,
        "checkpoint_ms": ck * 1e3, "checkpoint_share": ck_per_step,
        "overhead_wall": overhead_wall, "overhead_recorder": overhead_own, "overhead_cpu": overhead_cpu,
        "bytes_per_frame": size / (frames + 1), "limit": 0.15,
        "pass": bool(overhead_own + ck_per_step <= 0.15),
        "machine": {"python": platform.python_version(), "cpus": threads.cores(), "numba_threads": threads.current()},
    }
    print(f"{args.fish} fish × {args.segments} segments, dt {dt:g} s, {args.frame_rate:g} frames/s "
          f"({spf:.3g} steps/frame), {n_steps} steps")
    print(f"  step                      {step_ms:8.3f} ms")
    print(f"  recorder per frame        {out['record_ms_per_frame']:8.3f} ms  ({out['bytes_per_frame'] / 1e3:.0f} kB/frame on disk)")
    print(f"  checkpoint                {ck * 1e3:8.3f} ms once per simulated second ({ck_per_step:.2%} of step time)")
    print(f"  overhead, recorder time   {overhead_own:8.2%}")
    print(f"  overhead, process CPU     {overhead_cpu:8.2%}  (includes the gzip worker thread)")
    print(f"  overhead, wall clock      {overhead_wall:8.2%}  (noisy on a shared machine)")
    print(f"  limit 15 %: {'PASS' if out['pass'] else 'FAIL'}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0 if out["pass"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
