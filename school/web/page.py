"""One interactive session served as a web page with trame: the remote 3D view, a status line, keys, a clock.

The session (a :class:`~school.viz.Player`, :class:`~school.interactive.Modeller` or
:class:`~school.interactive.Driver`) draws off screen on the server, exactly as in a window; trame's
remote view streams its images to the page and sends the page's mouse events back to a VTK interactor
on the server's render window, where the session's own mouse handlers (the drive mode's click to steer)
answer them. Keys pressed on the page go to the session's key bindings, as in a window. The page's
controls for each mode are in :mod:`school.web.controls`.
"""

from __future__ import annotations

import asyncio
import base64
import sys
import time

TICK_S = 0.1      # the page's clock: up to 10 new images a second while something moves
# KeyboardEvent.key → the VTK key symbols the sessions bind
KEYS = {" ": "space", "+": "plus", "=": "equal", "-": "minus", "ArrowUp": "Up", "ArrowDown": "Down",
        "ArrowLeft": "Left", "ArrowRight": "Right", "Home": "Home", "End": "End"}
CSS = """
body { margin: 0; font-family: sans-serif; background: #0f2630; color: #e8eef0; }
.school { padding: 10px; outline: none; }
.school h1 { font-size: 16px; font-weight: normal; margin: 0 0 8px 0; }
.school .view { position: relative; border: 1px solid #345; }
.school .status { font-family: monospace; font-size: 12px; white-space: pre-wrap; margin: 6px 0; }
.school .bar { display: flex; flex-wrap: wrap; gap: 6px; align-items: center; margin: 6px 0; }
.school button { font-size: 13px; padding: 3px 10px; }
.school .sliders { display: grid; grid-template-columns: 260px 1fr; gap: 2px 10px; align-items: center; }
.school .plot { position: relative; background: #fff; margin-top: 8px; }
.school .plot img { display: block; width: 100%; }
.school .marker { position: absolute; top: 0; bottom: 0; width: 2px; background: #d04020; }
.school .error { color: #ff9a80; }
"""


class Page:
    """A session served as a page.

    Parameters
    ----------
    session : Controls
        Player, Modeller or Driver, drawing off screen; its ``hud_text()`` is the status line.
    title : str
        The page's heading.
    mouse : callable, optional
        ``mouse(interactor)`` attaches the session's mouse handlers to the server-side interactor,
        whose style is first a trackball camera (a drag orbits).

    Attributes
    ----------
    server : trame_server.Server
    state : trame state
        ``status`` (str), ``error`` (str) and whatever the controls add.
    """

    _count = 0

    def __init__(self, session, title: str, mouse=None):
        import vtk
        from trame.app import get_server

        Page._count += 1
        self.session = session
        self.title = title
        self.server = get_server(f"school-{Page._count}", client_type="vue3")
        self.state, self.ctrl = self.server.state, self.server.controller
        self.state.status = session.hud_text()
        self.state.error = ""
        self.state.trame__title = title
        self._hooks = []
        self.window = session.scene.plotter.ren_win
        self.iren = vtk.vtkGenericRenderWindowInteractor()   # needs no display: events come from the page
        self.iren.SetRenderWindow(self.window)
        self.iren.SetInteractorStyle(vtk.vtkInteractorStyleTrackballCamera())
        if mouse is not None:
            mouse(self.iren)
        self.iren.Initialize()
        self.ctrl.on_server_ready.add(self._start_clock)
        # a <style> in a Vue template is dropped: the page's style sheet goes in as a data: URL
        css = "data:text/css;base64," + base64.b64encode(CSS.encode()).decode()
        self.server.enable_module({"styles": [css]})

    # -- what the controls use ---------------------------------------------
    def after_tick(self, fn) -> None:
        """Call ``fn()`` after every tick and input (the controls copy the session's state to the page)."""
        self._hooks.append(fn)

    def act(self, fn, *args) -> None:
        """Run an input ``fn(*args)``; a SchoolError is shown on the page instead of stopping the server."""
        from ..errors import SchoolError

        try:
            fn(*args)
            self.state.error = ""
        except SchoolError as exc:
            self.state.error = str(exc)
        self.refresh()

    def on_key(self, key: str) -> None:
        """A key pressed on the page (``KeyboardEvent.key``)."""
        name = KEYS.get(key, key)
        if name in self.session.keys:
            self.act(self.session.on_key, name)

    def refresh(self) -> None:
        """Send the current image and state to the page."""
        for fn in self._hooks:
            fn()
        self.state.status = self.session.hud_text()
        self.view.update()

    # -- layout and serving ------------------------------------------------
    def build(self, controls) -> None:
        """Lay out the page: heading, view, status line, then ``controls(page)`` (mode-specific widgets)."""
        from trame.ui.html import DivLayout
        from trame.widgets import html
        from trame.widgets import vtk as vtk_widgets

        w, h = self.session.scene.size
        with DivLayout(self.server):
            with html.Div(classes="school", tabindex="0", keydown=(self.on_key, "[$event.key]"), id="page"):
                html.H1(self.title)
                with html.Div(classes="view", id="view", style=f"width: {w}px; height: {h}px;"):
                    self.view = vtk_widgets.VtkRemoteView(self.window, interactive_ratio=1, still_quality=95,
                                                          interactive_quality=80)
                html.Div("{{ status }}", classes="status", id="status")
                html.Div("{{ error }}", classes="status error", id="error")
                controls(self)

    def serve(self, host: str = "127.0.0.1", port: int = 8080, announce=None) -> None:
        """Serve until interrupted (Ctrl-C, SIGTERM). ``announce(url)`` is called once the page is up."""
        if announce is not None:
            self.ctrl.on_server_ready.add(lambda **_: announce(f"http://{host}:{self.server.port}/"))
        argv = sys.argv
        sys.argv = argv[:1]   # trame reads its own options from the command line; ours are parsed already
        try:
            self.server.start(host=host, port=port, open_browser=False, show_connection_info=False, timeout=0)
        finally:
            sys.argv = argv

    # -- the clock ---------------------------------------------------------
    def _start_clock(self, **_):
        asyncio.ensure_future(self._clock())

    async def _clock(self) -> None:
        last = time.perf_counter()
        while True:
            await asyncio.sleep(TICK_S)
            now = time.perf_counter()
            changed = self.session.tick(now - last)
            last = now
            if changed is not False:     # a paused player: nothing new to send
                with self.state:
                    self.refresh()


__all__ = ["Page", "KEYS", "TICK_S"]
