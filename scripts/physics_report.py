"""Every figure of the swimming-body acceptance (issue 2), measured and printed.

    python scripts/physics_report.py [--json bench-results/physics.json]

Steady swimming at L = 0.1, 0.3, 1 m and 2–6 Hz, anguilliform slip, head
recoil, turns of 30/90/150°, the fast-turn radius, and rapid starts, next to
the published ranges (Bainbridge 1958, Taylor et al. 2003, Webb 1978, ...) that tests/ holds them to.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from school import measure

FREQS = [2.0, 3.0, 4.0, 5.0, 6.0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, default=Path("bench-results/physics.json"))
    args = ap.parse_args()
    out: dict = {"steady": {}, "turns": {}, "rapid_starts": {}}

    print("steady swimming, carangiform, from rest (10 s)")
    for L, dt in ((0.1, 0.0005), (0.3, 0.002), (1.0, 0.002)):
        r = measure.steady_swim(FREQS, length=L, dt=dt, duration=10.0)
        fifth = r.surge[int(4.0 / dt):int(5.0 / dt)].mean(axis=0)
        row = {"speed_bl_s": (r.speed / L).tolist(), "strouhal": r.strouhal.tolist(),
               "pearson_r": float(np.corrcoef(r.frequency, r.speed)[0, 1]),
               "head_recoil_L": (r.head_excursion / L).tolist(), "fifth_second_over_terminal": (fifth / r.speed).tolist()}
        out["steady"][f"L={L}"] = row
        print(f"  L = {L:4} m  U = {np.round(r.speed / L, 2)} BL/s  St = {np.round(r.strouhal, 3)}  "
              f"r = {row['pearson_r']:.4f}  recoil = {np.round(r.head_excursion / L, 4)} L  "
              f"U(4–5 s)/U = {np.round(fifth / r.speed, 3)}")
    a = measure.steady_swim([2.0, 4.0, 6.0], propulsion="anguilliform", duration=6.0)
    out["anguilliform_slip"] = a.slip.tolist()
    print(f"  anguilliform slip U/V = {np.round(a.slip, 2)} (0.5–0.9; Carling 1998: 0.77)")

    print("turns from 4 Hz cruising")
    for angle in (30, 90, 150):
        t = measure.turn(np.radians(angle))
        out["turns"][angle] = {"heading_change_deg": float(np.degrees(t.heading_change)), "duration_s": t.duration,
                               "min_radius_L": t.min_radius / 0.3}
        print(f"  {angle:4d}°: ends at {np.degrees(t.heading_change):6.1f}° after {t.duration:.2f} s, "
              f"min radius {t.min_radius / 0.3:.2f} L")
    fast = measure.turn(np.radians(90), frequency=6.0)
    out["fast_turn_min_radius_L"] = fast.min_radius / 0.3
    print(f"  fast 90° turn (6 Hz): min radius {fast.min_radius / 0.3:.2f} L (0.1–1; Webb 1983: 0.11–0.18)")

    print("rapid starts from 3 Hz cruising, L = 0.3 m")
    for angle in (30, 90, 150, -120, 180):
        r = measure.rapid_start(np.radians(angle))
        out["rapid_starts"][angle] = {"peak_acceleration": r.peak_acceleration, "speed_0_2s_bl_s": r.speed_at / 0.3,
                                      "stages_ms": r.stage_time * 1e3,
                                      "heading_change_deg": float(np.degrees(r.heading_change)),
                                      "peak_turn_rate_deg_s": float(np.degrees(r.peak_turn_rate))}
        print(f"  {angle:4d}°: peak accel {r.peak_acceleration:6.1f} m/s², {r.speed_at / 0.3:4.1f} BL/s at 0.2 s, "
              f"stages 1+2 {r.stage_time * 1e3:5.1f} ms, heading {np.degrees(r.heading_change):7.1f}°, "
              f"peak turn rate {np.degrees(r.peak_turn_rate):5.0f}°/s")
    small = measure.rapid_start(np.radians(90), length=0.15, dt=0.001, settle=0.5)
    out["stages_ms_L0.15"] = small.stage_time * 1e3
    print(f"  L = 0.15 m: stages 1+2 {small.stage_time * 1e3:.1f} ms (scales with L)")

    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
