"""Calibrate the free fluid constant once, on one declared case, and print it.

    python scripts/calibrate.py

Case: carangiform, L = 0.3 m, 5 Hz tail beat, from rest, 20 s (the last second
averaged: the terminal speed; from rest it settles with a time constant of
seconds, so the first pass's 8 s measured a transient). Target: Bainbridge
1958 (J Exp Biol 35:109), U = ¼·L·(3f − 4) = 2.75 BL/s at 5 Hz.

The body is :func:`case_body`, the Lighthill body (docs/physics.md): the
caudal fin sheds by Lighthill's large-amplitude trailing-edge term (no free
constant: m = ¼πρ·span²), skin friction from the turbulent flat plate times
a boundary-layer thinning factor, a carangiform envelope with no prescribed
snout motion, and a tail half-amplitude of 0.055 L (Jayne & Lauder 1995, JEB
198:585: 0.053–0.066 L) full from 5 Hz and at 0.3 m, growing with frequency
and with size (school.species.Gait); its rapid-start bends ramp by a
smootherstep (school.species.RapidStartShape.profile), which the steady case
does not use. One case fixes one constant: the
thinning factor (``hydro.friction_factor``), found by a secant search in log
space. It is a check as well as a fit: Webb, Kostecki & Stevens 1984 (JEB
109:77) measure a swimming trout's drag power at 2–3 times the turbulent
plate's, and Bone & Lighthill predicted 3–5. The result is declared as
``school.species.FRICTION_CALIBRATED``; the script says whether that constant
still matches the fit.
"""

from __future__ import annotations

import numpy as np

from school import measure
from school.species import FRICTION_CALIBRATED, Body, lighthill_body

LENGTH = 0.3        # m
FREQUENCY = 5.0     # Hz
DURATION = 20.0     # s from rest; the last second is averaged (settled within 0.5 %)
TARGET = 0.25 * (3.0 * FREQUENCY - 4.0)  # BL/s (U/L of Bainbridge 1958): 2.75
WEBB_1984 = (2.0, 3.0)  # drag power of swimming trout over the turbulent plate's


def case_body(length: float = LENGTH, friction: float = FRICTION_CALIBRATED, **fields) -> Body:
    """The Lighthill body at ``length`` m (:func:`school.species.lighthill_body`, module docstring)."""
    return lighthill_body(length, friction=friction, **fields)


def speed(friction: float) -> float:
    """Terminal speed (BL/s) of the calibration case with thinning factor ``friction``."""
    r = measure.steady_swim([FREQUENCY], length=LENGTH, duration=DURATION, body=case_body(friction=friction))
    return float(r.speed[0] / LENGTH)


def main() -> None:
    print(f"case: carangiform, L = {LENGTH} m, f = {FREQUENCY} Hz; target U = {TARGET:.3f} BL/s (Bainbridge 1958)")
    b = case_body()
    h = b.hydro
    print(f"held: tail half-amplitude {b.tail_amplitude():.3f} L, caudal fin {h.caudal} (span {b.fins.caudal.span} L)"
          f", {h.friction_law} friction, cross-flow C_d = {h.cross_flow}, added mass β = {h.added_mass}")
    x0, x1 = np.log(2.0), np.log(4.0)
    e0, e1 = speed(np.exp(x0)) - TARGET, speed(np.exp(x1)) - TARGET
    for _ in range(8):
        x0, x1, e0 = x1, x1 - e1 * (x1 - x0) / (e1 - e0), e1
        e1 = speed(np.exp(x1)) - TARGET
        print(f"  friction_factor = {np.exp(x1):.4f}: U = {e1 + TARGET:.4f} BL/s")
        if abs(e1) < 1e-3:
            break
    fit = float(np.exp(x1))
    print(f"fitted: hydro.friction_factor = {fit:.3f} (U = {e1 + TARGET:.3f} BL/s against {TARGET:.3f}); "
          f"Webb et al. 1984 measure {WEBB_1984[0]:g}–{WEBB_1984[1]:g}: "
          + ("inside" if WEBB_1984[0] <= fit <= WEBB_1984[1] else "OUTSIDE"))
    same = abs(fit - FRICTION_CALIBRATED) < 5e-3
    print(f"declared school.species.FRICTION_CALIBRATED = {FRICTION_CALIBRATED}: "
          + ("matches" if same else "OUT OF DATE, set it to the fitted value"))


if __name__ == "__main__":
    main()
