"""Camera paths: where the camera is at every frame of a run, for each mode.

A path is computed for the whole run at once, so frame K looks the same in a
still, in a movie of any frame range and in the player.

Modes
-----
fixed
    Never moves: frames everything the school does over the selected frames.
follow
    Tracks the school centre, smoothed without lag (time constant
    ``follow_time``), at a distance that frames the school's smoothed spread.
orbit
    As follow, circling the school once every ``orbit_period`` seconds of run time.
top
    Looks straight down on the smoothed centre, +x to the right.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SchoolError

CAMERA_MODES = ("fixed", "follow", "orbit", "top")


@dataclass(frozen=True)
class CameraStyle:
    """How the camera frames the school (angles in degrees, times in seconds of run time)."""

    view_angle: float = 30.0        # vertical field of view
    azimuth: float = -65.0          # seen from the side, a little ahead of a school swimming +x
    elevation: float = 18.0         # looking slightly down, so the seabed shows below
    margin: float = 1.05            # > 1 leaves room around the school
    follow_time: float = 1.0
    orbit_period: float = 20.0
    min_distance: float = 0.5       # m


@dataclass
class CameraPath:
    """Per-frame camera: ``position``, ``focal`` (T, 3) m, ``up`` (T, 3) unit, ``distance`` (T,) m."""

    mode: str
    position: np.ndarray
    focal: np.ndarray
    up: np.ndarray
    distance: np.ndarray

    def at(self, i: int) -> tuple[tuple, tuple, tuple]:
        """``(position, focal point, view up)`` for a PyVista ``camera_position``."""
        return tuple(self.position[i]), tuple(self.focal[i]), tuple(self.up[i])


def _direction(az_deg, el_deg):
    az, el = np.radians(az_deg), np.radians(el_deg)
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.broadcast_to(np.sin(el), np.shape(az))],
                    axis=-1)


def camera_path(view, mode: str, frames: range | None = None, style: CameraStyle = CameraStyle(),
                aspect: float = 16 / 9) -> CameraPath:
    """The camera at every frame of a run.

    Parameters
    ----------
    view : RunView
    mode : {'fixed', 'follow', 'orbit', 'top'}
    frames : range, optional
        Frames the fixed camera must frame (default all).
    style : CameraStyle
    aspect : float
        Width / height of the image (a narrow image needs more distance).

    Returns
    -------
    CameraPath
    """
    if mode not in CAMERA_MODES:
        raise SchoolError(f"camera {mode!r} is unknown (allowed: {', '.join(CAMERA_MODES)})")
    T = view.n_frames
    half = np.radians(style.view_angle) / 2.0
    fit = style.margin / np.tan(half) / min(1.0, aspect)   # distance per metre of radius
    centre, radius = view.smoothed(style.follow_time)
    if mode == "fixed":
        sel = np.asarray(frames if frames is not None else range(T))
        c, r = centre[sel], radius[sel]
        lo = (c - r[:, None]).min(axis=0)
        hi = (c + r[:, None]).max(axis=0)
        mid = (lo + hi) / 2.0
        reach = float(np.max(np.linalg.norm(c - mid, axis=1) + r))   # a sphere holding the school at every frame
        focal = np.broadcast_to(mid, (T, 3)).copy()
        dist = np.full(T, max(reach * fit, style.min_distance))
        d = np.broadcast_to(_direction(style.azimuth, style.elevation), (T, 3))
        up = np.broadcast_to([0.0, 0.0, 1.0], (T, 3)).copy()
    else:
        focal = centre
        dist = np.maximum(radius * fit, style.min_distance)
        if mode == "orbit":
            az = style.azimuth + 360.0 * view.times / style.orbit_period
            d = _direction(az, np.full(T, style.elevation))
            up = np.broadcast_to([0.0, 0.0, 1.0], (T, 3)).copy()
        elif mode == "top":
            d = np.broadcast_to([0.0, 0.0, 1.0], (T, 3))
            up = np.broadcast_to([0.0, 1.0, 0.0], (T, 3)).copy()
        else:
            d = np.broadcast_to(_direction(style.azimuth, style.elevation), (T, 3))
            up = np.broadcast_to([0.0, 0.0, 1.0], (T, 3)).copy()
    position = focal + dist[:, None] * d
    return CameraPath(mode, position, np.asarray(focal, float), up, dist)


__all__ = ["CAMERA_MODES", "CameraStyle", "CameraPath", "camera_path"]
