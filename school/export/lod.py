"""Level of detail for ``--lod-distance D``: which fish are near the camera at each exported frame.

The distance is measured from the camera of the shot. No camera is exported yet, so it is the
camera ``school render`` uses by default: the ``follow`` path of :mod:`school.viz.camera` for a
1280×720 image with the renderer's :class:`~school.viz.camera.CameraStyle`, computed over the
whole run (a path does not depend on the frames exported). A fish is near at a frame when its
centre of mass lies within D of that frame's camera position.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SchoolError
from .motion import read_at

CAMERA = "follow"            # school render's default --camera
ASPECT = 1280 / 720          # school render's default --size


def check_distance(distance) -> float:
    """D as a float; a SchoolError unless it is a positive finite number of metres."""
    try:
        d = float(distance)
    except (TypeError, ValueError):
        d = math.nan
    if not (math.isfinite(d) and d > 0.0):
        raise SchoolError(f"--lod-distance {distance!r} (allowed: a positive distance in metres)")
    return d


def camera_positions(src) -> np.ndarray:
    """Camera position (T, 3) m at every run frame: the renderer's default camera path for the shot."""
    from ..viz.camera import CameraStyle, camera_path
    from ..viz.data import RunView

    with RunView(src.run) as view:         # the open run is shared, not closed
        return camera_path(view, CAMERA, src.frames, CameraStyle(), ASPECT).position


def near_masks(src, distance: float) -> list[np.ndarray]:
    """Per species of ``src``: (F, N) bool, fish within ``distance`` m of the camera at each exported frame."""
    cam = camera_positions(src)
    out = []
    for sp in src.species:
        near = np.zeros((len(src.frames), sp.count), bool)
        for k0, idx in src.blocks():
            pos = np.asarray(read_at(sp, "position", idx), np.float64)
            d = np.linalg.norm(pos - cam[idx][:, None, :], axis=2)
            near[k0:k0 + idx.size] = d <= distance
        out.append(near)
    return out


__all__ = ["near_masks", "camera_positions", "check_distance", "CAMERA", "ASPECT"]
