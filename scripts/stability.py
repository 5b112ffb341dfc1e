"""Measure the largest stable physics step and compare it with ``max_dt``.

For each body length, bisect dt for the worst motion we make: steady
swimming at the species' largest tail-beat frequency, then a 180° rapid
start. A step is stable when the state stays finite and the speed bounded.

    python scripts/stability.py [--json bench-results/stability.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from school import simulation as sim_mod
from school.commands import RAPID_START, STEADY
from school.errors import NonFiniteStateError
from school.species import Body


def stable(length: float, dt: float) -> bool:
    body = Body(length=length)
    sim = sim_mod.Simulation(dt=dt)
    g = sim_mod.Group(sim, 0, "probe", body, 1, None, None, None, None, length, None, "prey")
    sim.groups.append(g)  # bypass add_group's own dt check: that is what we measure
    g.commands.frequency[:] = body.gait.max_frequency
    try:
        for _ in range(int(1.5 / dt)):
            sim.step()
        g.commands.mode[:], g.commands.escape[:] = RAPID_START, np.pi
        sim.step()
        g.commands.mode[:] = STEADY
        for _ in range(int(0.5 / dt)):
            sim.step()
    except NonFiniteStateError:
        return False
    return bool(abs(g.surge[0]) < 50 * length)


def largest_stable(length: float, lo: float = 1e-4, hi: float = 0.05, steps: int = 10) -> float:
    for _ in range(steps):
        mid = (lo * hi) ** 0.5
        lo, hi = (mid, hi) if stable(length, mid) else (lo, mid)
    return lo


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", type=float, nargs="+", default=[0.03, 0.1, 0.3, 1.0])
    ap.add_argument("--json", type=Path, default=Path("bench-results/stability.json"))
    args = ap.parse_args()
    rows = []
    for L in args.lengths:
        measured = largest_stable(L)
        allowed = sim_mod.max_dt(Body(length=L), L)
        rows.append({"length_m": L, "largest_stable_dt_s": measured, "max_dt_s": allowed,
                     "margin": measured / allowed})
        print(f"L = {L:5.2f} m   stable up to dt = {measured * 1e3:6.3f} ms   "
              f"max_dt allows {allowed * 1e3:6.3f} ms   margin {measured / allowed:4.1f}×", flush=True)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(rows, indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
