"""How large a physics step may be: stability and accuracy next to ``max_dt``.

For each body length: (1) bisect the largest dt that stays finite through the
worst motion we make (steady swimming at the species' largest tail-beat
frequency, then a 180° rapid start); (2) at dt = max_dt, compare the speed at
5 Hz and a 150° rapid start with a run at max_dt / 8.

    python scripts/stability.py [--lengths 0.1 0.3 1] [--json bench-results/stability.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from school import measure
from school import simulation as sim_mod
from school.commands import RAPID_START, STEADY
from school.errors import NonFiniteStateError
from school.species import Body


def _unchecked(dt: float, body: Body, length: float):
    sim = sim_mod.Simulation(dt=dt)
    g = sim.add(sim_mod.Group("probe", body, 1, length=length))  # add_group would refuse the dt we measure
    return sim, g


def stable(length: float, dt: float) -> bool:
    body = Body(length=length)
    sim, g = _unchecked(dt, body, length)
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
    if stable(length, hi):
        return hi
    for _ in range(steps):
        mid = (lo * hi) ** 0.5
        lo, hi = (mid, hi) if stable(length, mid) else (lo, mid)
    return lo


def figures(length: float, dt: float) -> tuple[float, float]:
    """Speed at 5 Hz (BL/s) and peak acceleration of a 150° rapid start (m/s²) at ``dt``."""
    with _no_dt_check():
        u = measure.steady_swim(5.0, length=length, dt=dt, duration=6.0).speed[0] / length
        a = measure.rapid_start(np.radians(150), length=length, dt=dt, settle=0.5).peak_acceleration
    return float(u), float(a)


class _no_dt_check:
    def __enter__(self):
        self.saved = sim_mod.Simulation.max_dt
        sim_mod.Simulation.max_dt = lambda self, body, length=None: np.inf

    def __exit__(self, *exc):
        sim_mod.Simulation.max_dt = self.saved


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", type=float, nargs="+", default=[0.1, 0.3, 1.0])
    ap.add_argument("--json", type=Path, default=Path("bench-results/stability.json"))
    args = ap.parse_args()
    rows = []
    for L in args.lengths:
        allowed = sim_mod.max_dt(Body(length=L), L)
        measured = largest_stable(L)
        u, a = figures(L, allowed)
        u_ref, a_ref = figures(L, allowed / 8)
        rows.append({"length_m": L, "max_dt_s": allowed, "largest_stable_dt_s": measured,
                     "speed_error": u / u_ref - 1, "rapid_start_acceleration_error": a / a_ref - 1})
        print(f"L = {L:5.2f} m   max_dt {allowed * 1e3:6.3f} ms   stable up to {measured * 1e3:6.2f} ms"
              f"{' (the largest tried)' if measured >= 0.05 else ''}   at max_dt vs max_dt/8: speed "
              f"{100 * (u / u_ref - 1):+5.1f} %, rapid-start accel {100 * (a / a_ref - 1):+5.1f} %", flush=True)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(rows, indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
