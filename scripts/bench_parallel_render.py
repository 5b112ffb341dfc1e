"""Speed-up of `school render --workers N` (frame chunks on a local Dask cluster) over a serial render.

Writes a synthetic run (the real recorder, a prescribed swimming wave; school/viz/synthetic.py),
renders it to an mp4 serially and then on N local worker processes, checks that the two movies
are frame-for-frame identical, and prints the wall times and the speed-up. The cluster's start is
reported apart; the parallel render is timed on fresh workers (cold: their first VTK and numba
set-up included) and again on the same workers (warm).

    python scripts/bench_parallel_render.py                       # 1000 fish, 60 frames, 1280x720, 2 workers
    python scripts/bench_parallel_render.py --fish 200 --frames 30 --size 640x360 --out bench-results/parallel_render.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(__file__).resolve().parents[1] / ".numba_cache"))


def frames_of(path):
    import imageio.v2 as iio
    import numpy as np

    with iio.get_reader(path, format="FFMPEG") as r:
        return [np.asarray(f) for f in r]


def bench(fish: int, frames: int, size: str, workers: int, camera: str, workdir: Path) -> dict:
    import numpy as np

    from school.distributed.cluster import connect, cpus
    from school.distributed.render import render_parallel
    from school.viz.render import render
    from school.viz.synthetic import write_synthetic_run

    run = write_synthetic_run(workdir / "bench.h5", n_fish=fish, frames=frames)
    t0 = time.perf_counter()
    render(run, workdir / "serial.mp4", camera=camera, size=size, progress=False)
    serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    with connect(None, workers) as client:
        start = time.perf_counter() - t0
        t0 = time.perf_counter()
        render_parallel(run, workdir / "cold.mp4", client, camera=camera, size=size, progress=False)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        render_parallel(run, workdir / "warm.mp4", client, camera=camera, size=size, progress=False)
        warm = time.perf_counter() - t0
    a, b, c = frames_of(workdir / "serial.mp4"), frames_of(workdir / "cold.mp4"), frames_of(workdir / "warm.mp4")
    same = len(a) == len(b) == len(c) == frames and all(np.array_equal(x, y) and np.array_equal(x, z)
                                                       for x, y, z in zip(a, b, c))
    return {"fish": fish, "frames": frames, "size": size, "camera": camera, "workers": workers, "cores": cpus(),
            "serial_s": serial, "cluster_start_s": start, "parallel_cold_s": cold, "parallel_warm_s": warm,
            "speedup_cold": serial / cold, "speedup_warm": serial / warm, "identical_frames": bool(same),
            "load_average": os.getloadavg()[0]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fish", type=int, default=1000)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--camera", default="follow")
    ap.add_argument("--out", type=Path, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        res = bench(args.fish, args.frames, args.size, args.workers, args.camera, Path(tmp))
    res["python"] = platform.python_version()
    print(f"{res['fish']} fish, {res['frames']} frames at {res['size']}, {res['workers']} workers on "
          f"{res['cores']} cores (load {res['load_average']:.1f}):")
    print(f"  serial            {res['serial_s']:7.2f} s")
    print(f"  cluster start     {res['cluster_start_s']:7.2f} s")
    print(f"  parallel (cold)   {res['parallel_cold_s']:7.2f} s   speed-up {res['speedup_cold']:.2f}x")
    print(f"  parallel (warm)   {res['parallel_warm_s']:7.2f} s   speed-up {res['speedup_warm']:.2f}x")
    print(f"  frames identical to the serial movie: {res['identical_frames']}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(res, indent=2) + "\n")
    return 0 if res["identical_frames"] else 1


if __name__ == "__main__":
    sys.exit(main())
