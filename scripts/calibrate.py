"""Calibrate the free fluid constant once, on one declared case, and print it.

    python scripts/calibrate.py

Case: carangiform, L = 0.3 m, 5 Hz tail beat, from rest, 8 s (the last second
averaged). Target: Bainbridge 1958 (J Exp Biol 35:109), U = ¼·L·(3f − 4) =
2.75 BL/s at 5 Hz. One case fixes one constant: the fin coefficient c of
Gates' fin term L = c·ρ·|v_n|v_n·A (``hydro.fin``), found by a secant search
in log space, for the flat-plate skin friction (``hydro.friction_law =
"flat_plate"``, Schlichting; factor 1), the cross-flow C_d of a cylinder (1)
and a tail half-amplitude of 0.055 L (Jayne & Lauder 1995, JEB 198:585:
0.053–0.066 L). That law is not yet the species default (see
school/species.py: Hydro); the fitted c is what a body using it should take.
"""

from __future__ import annotations

import numpy as np

from school import measure
from school.species import Body, Gait, Hydro

LENGTH = 0.3        # m
FREQUENCY = 5.0     # Hz
AMPLITUDE = 0.055   # L, tail half-amplitude
TARGET = 0.25 * (3.0 * FREQUENCY - 4.0)  # BL/s (U/L of Bainbridge 1958): 2.75


def speed(fin: float) -> float:
    """Terminal speed (BL/s) of the calibration case with fin coefficient ``fin``."""
    body = Body(length=LENGTH, gait=Gait(amplitude=AMPLITUDE), hydro=Hydro(friction_law="flat_plate", fin=fin))
    r = measure.steady_swim([FREQUENCY], length=LENGTH, duration=8.0, body=body)
    return float(r.speed[0] / LENGTH)


def main() -> None:
    print(f"case: carangiform, L = {LENGTH} m, f = {FREQUENCY} Hz; target U = {TARGET:.3f} BL/s (Bainbridge 1958)")
    h = Hydro(friction_law="flat_plate")
    print(f"held: tail half-amplitude {AMPLITUDE} L, flat-plate friction × {h.friction_factor}"
          f", cross-flow C_d = {h.cross_flow}, added mass β = {h.added_mass}")
    x0, x1 = np.log(0.7), np.log(1.2)
    e0, e1 = speed(np.exp(x0)) - TARGET, speed(np.exp(x1)) - TARGET
    for _ in range(8):
        x0, x1, e0 = x1, x1 - e1 * (x1 - x0) / (e1 - e0), e1
        e1 = speed(np.exp(x1)) - TARGET
        print(f"  fin = {np.exp(x1):.4f}: U = {e1 + TARGET:.4f} BL/s")
        if abs(e1) < 1e-3:
            break
    print(f"fitted: hydro.fin = {np.exp(x1):.3f} (U = {e1 + TARGET:.3f} BL/s against {TARGET:.3f})")


if __name__ == "__main__":
    main()
