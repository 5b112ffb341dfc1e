"""Seconds and bytes to export a 1000-fish × 300-frame run with `school export` (issue 8: USD in under 30 s;
issue 17: `--as skel` at least 10× smaller than `--as mesh` for the same shot).

Writes a synthetic run file (the real recorder, a prescribed swimming wave; see
school/viz/synthetic.py), then times whole exports through the Python API, each into a
fresh file: the USD representations (the default merged mesh first), the skeletal stage with
and without level of detail, and the CSV table. The synthetic wave adds its lateral
displacement to a straight line, so its backbones stretch (up to 10 %); a simulated body keeps
its length. The run's backbones are therefore first redrawn at their own chord directions with
every segment L/n long, as the simulator's are (`--stretched` keeps them as written: the
skeletal file then also samples its joint translations and tail scale every frame).

    python scripts/bench_export.py                                   # 1000 fish, 300 frames → bench-results/export.json
    python scripts/bench_export.py --fish 1000 --frames 300 --as mesh skel --out bench-results/export.json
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

import numpy as np

os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(__file__).resolve().parents[1] / ".numba_cache"))

TARGET_S = 30.0      # USD, 1000 fish × 300 frames
TARGET_RATIO = 10.0  # --as mesh bytes / --as skel bytes
LOD_DISTANCE = 16.0  # m, the `lod` case: about the nearest quarter of the school from the follow camera
CASES = {"mesh": ("shot.usdc", {}), "mesh-per-fish": ("shot_pf.usdc", {"per_fish": True}),
         "skel": ("shot_skel.usdc", {"as_": "skel"}),
         "lod": ("shot_lod.usdc", {"as_": "skel", "lod_distance": LOD_DISTANCE}),
         "curves": ("curves.usdc", {"as_": "curves"}), "instancer": ("crowd.usdc", {"as_": "instancer"}),
         "csv": ("tracks.csv", {})}


def keep_lengths(run: Path) -> None:
    """Redraw every backbone of the run file from its head along its own chord directions with segments of
    L/n (whole arrays), and the centres of mass as the backbone means the synthetic writer takes."""
    import h5py

    with h5py.File(run, "r+") as f:
        for g in f["particles"].values():
            L = np.asarray(g["length"][()], np.float64)
            bb = g["backbone/value"]
            a = np.asarray(bb[()], np.float64)                      # (T, N, n+1, 3)
            n = a.shape[2] - 1
            c = np.diff(a, axis=2)
            c *= (L[None, :, None, None] / n) / np.maximum(np.linalg.norm(c, axis=3, keepdims=True), 1e-12)
            a[:, :, 1:] = a[:, :, :1] + np.cumsum(c, axis=2)
            bb[...] = a.astype(np.float32)
            g["position/value"][...] = a.mean(axis=2).astype(np.float32)


def bench(n_fish: int, frames: int, cases: list[str], workdir: Path, stretched: bool = False) -> dict:
    from school.export import export
    from school.viz.synthetic import write_synthetic_run

    t0 = time.perf_counter()
    run = write_synthetic_run(workdir / "bench.h5", n_fish=n_fish, frames=frames)
    if not stretched:
        keep_lengths(run)
    results = {"fish": n_fish, "frames": frames, "run_file_bytes": run.stat().st_size,
               "write_run_seconds": time.perf_counter() - t0, "backbones": "stretched" if stretched else
               "segments of L/n", "lod_distance_m": LOD_DISTANCE, "exports": {}}
    export(run, workdir / "warm.usda", frames="0:1")          # numba cache load and pxr import, not timed
    export(run, workdir / "warm.usda", as_="skel", frames="0:1")
    for case in cases:
        name, kw = CASES[case]
        res = export(run, workdir / name, **kw)
        results["exports"][case] = {"seconds": res.seconds, "bytes": sum(Path(f).stat().st_size for f in res.files),
                                    "seconds_per_frame": res.seconds / len(res.frames)}
        if res.kind == "usd" and n_fish == 1000 and frames == 300:
            results["exports"][case]["target_seconds"] = TARGET_S
            results["exports"][case]["meets_target"] = res.seconds < TARGET_S
        for f in res.files:
            Path(f).unlink()
        print(f"{case:14s} {res.seconds:7.2f} s  {results['exports'][case]['bytes'] / 1e6:9.1f} MB", flush=True)
    ex = results["exports"]
    if "mesh" in ex and "skel" in ex:
        ratio = ex["mesh"]["bytes"] / ex["skel"]["bytes"]
        results["mesh_over_skel_bytes"] = {"ratio": ratio, "target": TARGET_RATIO, "meets_target": ratio >= TARGET_RATIO}
        print(f"--as mesh / --as skel: {ratio:.1f}x smaller (target {TARGET_RATIO:g}x)", flush=True)
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fish", type=int, default=1000)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--as", dest="cases", nargs="+", default=["mesh", "skel", "lod", "curves", "instancer", "csv"],
                    choices=list(CASES))
    ap.add_argument("--stretched", action="store_true", help="keep the synthetic wave's stretching backbones")
    ap.add_argument("--out", default="bench-results/export.json", help="write the results as JSON here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        res = bench(args.fish, args.frames, args.cases, Path(d), args.stretched)
    res["machine"] = {"python": sys.version.split()[0], "platform": platform.platform(), "cpus": os.cpu_count(),
                      "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {args.out}")
    misses = [c for c, r in res["exports"].items() if r.get("meets_target") is False]
    if res.get("mesh_over_skel_bytes", {}).get("meets_target") is False and not args.stretched:
        misses.append("skel size")
    if misses:
        print(f"over target: {', '.join(misses)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
