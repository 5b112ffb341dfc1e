"""Seconds to export a 1000-fish × 300-frame run with `school export` (issue 8: USD in under 30 s).

Writes a synthetic run file (the real recorder, a prescribed swimming wave; see
school/viz/synthetic.py), then times whole exports through the Python API, each into a
fresh file: the USD representations (the default merged mesh first) and the CSV table.

    python scripts/bench_export.py                                   # 1000 fish, 300 frames
    python scripts/bench_export.py --fish 1000 --frames 300 --as mesh instancer --out bench-results/export.json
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

TARGET_S = 30.0      # USD, 1000 fish × 300 frames
CASES = {"mesh": ("shot.usdc", {}), "mesh-per-fish": ("shot_pf.usdc", {"per_fish": True}),
         "curves": ("curves.usdc", {"as_": "curves"}), "instancer": ("crowd.usdc", {"as_": "instancer"}),
         "csv": ("tracks.csv", {})}


def bench(n_fish: int, frames: int, cases: list[str], workdir: Path) -> dict:
    from school.export import export
    from school.viz.synthetic import write_synthetic_run

    t0 = time.perf_counter()
    run = write_synthetic_run(workdir / "bench.h5", n_fish=n_fish, frames=frames)
    results = {"fish": n_fish, "frames": frames, "run_file_bytes": run.stat().st_size,
               "write_run_seconds": time.perf_counter() - t0, "exports": {}}
    export(run, workdir / "warm.usda", frames="0:1")          # numba cache load and pxr import, not timed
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
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fish", type=int, default=1000)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--as", dest="cases", nargs="+", default=["mesh", "curves", "instancer", "csv"],
                    choices=list(CASES))
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        res = bench(args.fish, args.frames, args.cases, Path(d))
    res["machine"] = {"python": sys.version.split()[0], "platform": platform.platform(), "cpus": os.cpu_count()}
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    misses = [c for c, r in res["exports"].items() if r.get("meets_target") is False]
    if misses:
        print(f"over the {TARGET_S:g} s target: {', '.join(misses)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
