"""Rendering and playback of run files with PyVista (reads only the run file).

Python API
----------
Fish surfaces (:mod:`school.viz.mesh`)
    :func:`fish_template`, :func:`template_for_species`, :func:`fill_surface`,
    :func:`surface_faces`, :func:`fish_polydata`, :func:`straight_backbone`.
Scenes and frames
    :class:`Scene` (``render(frame) -> (H, W, 3) uint8``), :func:`render_frame`,
    :func:`render` (mp4 / gif / PNG sequence / still), :class:`Player`.
Options
    :class:`Look`, :class:`CameraStyle`, ``CAMERA_MODES``.

>>> from school.viz import render_frame
>>> img = render_frame("runs/school.h5", frame=-1, camera="follow", size=(960, 540))   # doctest: +SKIP
"""

import os

# Without a display, go straight to VTK's EGL path: trying X first prints a warning per process.
if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

from .camera import CAMERA_MODES, CameraPath, CameraStyle, camera_path
from .color import fish_tints, vertex_colors
from .data import RunView, parse_frames
from .mesh import (FishTemplate, fill_surface, fish_polydata, fish_template, straight_backbone, surface_faces,
                   template_for_species)
from .play import Player
from .render import RenderResult, render, render_frame
from .scene import Look, Scene, parse_size

__all__ = [
    "CAMERA_MODES", "CameraPath", "CameraStyle", "camera_path", "fish_tints", "vertex_colors", "RunView",
    "parse_frames", "FishTemplate", "fill_surface", "fish_polydata", "fish_template", "straight_backbone",
    "surface_faces", "template_for_species", "Player", "RenderResult", "render", "render_frame", "Look", "Scene",
    "parse_size",
]
