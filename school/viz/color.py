"""Per-vertex fish colours: a per-fish tint and countershading, computed once.

Countershading: the back is a darker, bluer version of the fish's colour,
the belly a pale silver, and the flank the colour itself, with a fairly
sharp change near the lateral midline as in real pelagic fish. Fins are a
darker, slightly greyer shade of the back; eyes are near black.
"""

from __future__ import annotations

import numpy as np

from .mesh import EYE, FIN, FishTemplate

BACK_TINT = np.array([0.04, 0.13, 0.20])   # blue-green of a pelagic back
BELLY = np.array([0.90, 0.92, 0.94])       # silver-white
EYE_COLOR = np.array([0.04, 0.04, 0.05])


def _smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def fish_tints(base: np.ndarray, seed: int, jitter: float = 0.12) -> np.ndarray:
    """Per-fish colour (N, 3) 0..1: the base colour with a small deterministic change of brightness and hue.

    Parameters
    ----------
    base : array (N, 3)
        Base colour per fish, 0..1 (``/particles/<species>/color``).
    seed : int
        Fixes the variation, so every frame and every render of a run agree.
    jitter : float
        Relative spread of brightness (hue varies by a third of it).
    """
    base = np.asarray(base, np.float64).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    n = base.shape[0]
    bright = 1.0 + jitter * rng.uniform(-1.0, 1.0, (n, 1))
    hue = (jitter / 3.0) * rng.uniform(-1.0, 1.0, (n, 3))
    return np.clip(base * bright + hue, 0.0, 1.0)


def vertex_colors(template: FishTemplate, tints: np.ndarray, back_darkness: float = 0.55) -> np.ndarray:
    """RGB uint8 (N·V, 3) for N fish of one template, fish-major like the points.

    Parameters
    ----------
    template : FishTemplate
    tints : array (N, 3)
        Colour of each fish's flank, 0..1.
    back_darkness : float
        0 = no countershading, 1 = a back of pure blue-green.
    """
    tints = np.asarray(tints, np.float64).reshape(-1, 3)
    c = template.shade[None, :, None]                       # (1, V, 1), +1 back .. −1 belly
    flank = tints[:, None, :]
    back = (1.0 - back_darkness) * flank + back_darkness * BACK_TINT
    belly = 0.35 * flank + 0.65 * BELLY
    up = _smoothstep(0.05, 0.55, c)
    down = _smoothstep(0.05, 0.6, -c)
    col = flank + up * (back - flank) + down * (belly - flank)
    part = template.part[None, :, None]
    fin = 0.8 * back + 0.2 * np.array([0.35, 0.38, 0.40])
    col = np.where(part == FIN, fin, col)
    col = np.where(part == EYE, EYE_COLOR, col)
    return np.clip(np.rint(col * 255.0), 0, 255).astype(np.uint8).reshape(-1, 3)


__all__ = ["fish_tints", "vertex_colors"]
