"""The three pages of ``school serve``: playback of a run, the modelling mode, the animation mode.

Each function opens its session off screen (the server needs no display) and returns the
:class:`~school.web.page.Page` to serve; the caller closes the session when serving ends.

>>> page = run_page("runs/school.h5")                         # doctest: +SKIP
>>> page.serve(port=8080)                                     # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

from . import controls
from .page import Page

SIZE = (960, 540)


def run_page(run, size=SIZE, camera="follow") -> Page:
    """Playback of the run file ``run``: view, time slider, play / pause, speed, cameras, observables.
    ``camera``: a mode, a ``[[camera]]`` name of the run or a :class:`~school.viz.camera.Shot`."""
    from ..viz.play import Player

    player = Player(run, size=size, camera=camera, off_screen=True)
    page = Page(player, f"school play {Path(str(run)).name}")
    page.build(controls.playback)
    return page


def model_page(config=None, species: str | None = None, out=None, size=SIZE) -> Page:
    """The modelling mode on species ``species`` of ``config`` (default the generic fish)."""
    from ..interactive.model import Modeller

    if config is not None:
        m = Modeller.from_config(config, species, out=out, size=size, off_screen=True)
    else:
        m = Modeller(out=out, size=size, off_screen=True)
    page = Page(m, m.title, mouse=m.attach_mouse)
    page.build(controls.modelling)
    return page


def drive_page(config=None, species: str | None = None, fish: int = 0, record=None, overrides=(), size=SIZE,
               camera: str = "follow") -> Page:
    """The animation mode on ``config`` (default one fish), recorded to ``record`` when given."""
    from ..interactive.drive import Driver

    d = Driver(config, species=species, fish=fish, record=record, overrides=overrides, size=size, camera=camera,
               off_screen=True)
    page = Page(d, d.title, mouse=d.attach_mouse)
    page.build(controls.driving)
    return page


__all__ = ["run_page", "model_page", "drive_page", "SIZE"]
