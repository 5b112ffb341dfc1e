"""Seconds per off-screen frame of `school render` at 1k and 10k fish.

Writes a synthetic run file per fish count (the real recorder, a prescribed
swimming wave; see school/viz/synthetic.py), builds the scene once, then
times whole frames: reading the frame from the file, the numba surface
kernel, VTK rendering and the read-back of the image.

    python scripts/bench_render.py                      # 1k and 10k fish, 1280x720
    python scripts/bench_render.py --fish 1000 --frames 10 --out bench-results/render.json

Targets (issue 5): <= 0.2 s at 1k fish and <= 1.5 s at 10k fish per 1280x720 frame.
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

TARGETS = {1000: 0.2, 10000: 1.5}


def bench(n_fish: int, frames: int, size: tuple[int, int], camera: str, workdir: Path) -> dict:
    import numpy as np

    from school.viz.scene import Scene
    from school.viz.synthetic import write_synthetic_run

    path = write_synthetic_run(workdir / f"bench_{n_fish}.h5", n_fish=n_fish, frames=frames + 1)
    t0 = time.perf_counter()
    with Scene(path, size=size, camera=camera) as scene:
        scene.render(0)                           # first frame: shader compile, numba cache load
        setup = time.perf_counter() - t0
        times, parts = [], {"update": [], "draw": []}
        for i in range(1, frames + 1):
            a = time.perf_counter()
            scene.update(i)
            b = time.perf_counter()
            img = scene.render()
            c = time.perf_counter()
            parts["update"].append(b - a)
            parts["draw"].append(c - b)
            times.append(c - a)
        assert img.shape == (size[1], size[0], 3)
        n_tri = int(scene.mesh.n_cells)
        n_pts = int(scene.mesh.n_points)
    t = np.asarray(times)
    return {
        "fish": n_fish, "frames_timed": frames, "size": f"{size[0]}x{size[1]}", "camera": camera,
        "triangles": n_tri, "points": n_pts,
        "seconds_per_frame_median": float(np.median(t)), "seconds_per_frame_mean": float(t.mean()),
        "seconds_per_frame_min": float(t.min()),
        "update_median": float(np.median(parts["update"])), "draw_median": float(np.median(parts["draw"])),
        "setup_seconds": setup,
        "target_seconds": TARGETS.get(n_fish), "meets_target": (bool(np.median(t) <= TARGETS[n_fish])
                                                               if n_fish in TARGETS else None),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fish", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--frames", type=int, default=8, help="frames timed per count")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--camera", default="follow")
    ap.add_argument("--out", default="bench-results/render.json")
    args = ap.parse_args(argv)

    import pyvista as pv

    from school.viz.scene import parse_size

    size = parse_size(args.size)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.fish:
            r = bench(n, args.frames, size, args.camera, Path(tmp))
            results.append(r)
            tgt = f" (target <= {r['target_seconds']} s: {'met' if r['meets_target'] else 'MISSED'})" \
                if r["target_seconds"] else ""
            print(f"{n:6d} fish  {r['size']}  {r['triangles']:9d} triangles  "
                  f"{r['seconds_per_frame_median']:.3f} s/frame median (update {r['update_median']:.3f}, "
                  f"draw {r['draw_median']:.3f}){tgt}", flush=True)
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    out = {"benchmark": "render", "results": results, "cpus": os.cpu_count(), "load_average": load,
           "python": sys.version.split()[0], "pyvista": pv.__version__, "platform": platform.platform(),
           "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
