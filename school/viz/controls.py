"""What every interactive session shares: keys bound to plain methods, ``with``, and the window loop.

A session lists its bindings in ``keys`` (VTK key symbols → methods), so a window and an off-screen
test drive it the same way, and closes itself in ``close()``. :func:`run_window` wires those methods to
a real window: keys, a timer that ticks, a resize, SIGTERM, and (with ``SCHOOL_WINDOW_STATE=1``) one
JSON line of the session's :meth:`Controls.state` on stdout after each input and a few times a second,
so a test driving the window from outside knows what it did beyond its pixels.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time

TICK_MS = 33            # timer period of a window, ms (about 30 redraws a second)
STATE_ENV = "SCHOOL_WINDOW_STATE"
STATE_EVERY = 0.2       # s of wall time between two periodic state lines


class Controls:
    """Mixin for :class:`school.viz.Player` and the interactive modes."""

    keys: dict
    title = "school"      # window title (what ``xdotool search --name`` finds)
    window_open = False   # between the window's first draw and its close

    def on_key(self, key: str) -> bool:
        """Dispatch a key symbol (VTK names: 'space', 'plus', 'Up', 'c', ...); False if unbound."""
        fn = self.keys.get(key)
        if fn is None:
            return False
        fn()
        return True

    def state(self) -> dict:
        """What the session shows, as plain numbers and strings (the state lines of a window)."""
        return {}

    def on_resize(self, width: int, height: int) -> None:
        """The window is now ``width`` × ``height`` pixels: the camera reframes for the new aspect."""
        scene = self.scene
        if tuple(scene.size) != (width, height):
            scene.size = (int(width), int(height))
            scene.set_camera(scene.camera_mode)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def reporting() -> bool:
    """Whether windows print state lines (``SCHOOL_WINDOW_STATE`` set, and not to 0)."""
    return os.environ.get(STATE_ENV, "") not in ("", "0")


def report(session, event: str, state: dict | None = None) -> dict | None:
    """Print ``state {json}`` for ``session`` (or the given ``state``) after ``event`` when reporting.

    Returns the line's state (None when reporting is off).
    """
    if not reporting():
        return None
    state = session.state() if state is None else state
    sys.stdout.write("state " + json.dumps({"event": event, **state}, default=float) + "\n")
    sys.stdout.flush()
    return state


def answered(session, event: str) -> None:
    """After a window input: draw its effect now, then report it (the state line matches the screen).

    Nothing before the window is shown: a widget calls back once when it is made, and a render then
    would open the window before PyVista's ``show``.
    """
    if not session.window_open:
        return
    session.scene.plotter.render()
    report(session, event)


def run_window(session, plotter, tick, setup=None) -> None:
    """Open ``plotter``'s window on ``session`` and run until it is closed (``q``, the window's close
    button, or SIGTERM).

    Binds ``session.keys`` (and ``q``), calls ``tick(wall_seconds)`` every timer event, redraws after
    each key and after each tick that does not return False, and calls ``setup(interactor)`` once the
    window exists (mouse observers, an interactor style). VTK's own one-letter keys (``3`` stereo,
    ``w`` wireframe, ``s`` surface, ``r`` reset the camera, ``e`` exit...) and PyVista's (``v``,
    Up/Down zoom, +/− point size) are removed: they would fight the session's bindings.
    """
    iren = plotter.iren
    iren.clear_key_event_callbacks()

    def quit_window():
        iren.terminate_app()

    def bind(key, fn):
        def handler():
            fn()
            answered(session, f"key {key}")
        plotter.add_key_event(key, handler)

    for key, fn in session.keys.items():
        bind(key, fn)
    plotter.add_key_event("q", quit_window)
    last = [time.perf_counter(), 0.0, None]   # previous tick, previous periodic line and its state

    def on_timer(*_):
        now = time.perf_counter()
        changed = tick(now - last[0])
        last[0] = now
        if changed is not False:     # a paused player draws nothing new
            plotter.render()
        if now - last[1] >= STATE_EVERY and reporting():
            last[1] = now
            state = session.state()
            if state != last[2]:          # a paused window prints nothing new
                last[2] = report(session, "tick", state)

    def on_resize(*_):
        w, h = plotter.ren_win.GetSize()
        session.on_resize(w, h)
        answered(session, "resize")

    def on_term(*_):          # a Python handler runs at the next timer callback, inside the loop
        quit_window()

    plotter.show(title=session.title, interactive_update=True, auto_close=False)
    session.window_open = True
    inner = iren.interactor
    if setup is not None:
        setup(inner)
    inner.RemoveObservers("CharEvent")   # after the style is set: its OnChar is a CharEvent observer
    iren.add_observer("TimerEvent", on_timer)
    plotter.ren_win.AddObserver("WindowResizeEvent", on_resize)
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, on_term) if main else None
    iren.create_timer(TICK_MS, repeating=True)
    report(session, "shown")
    try:
        iren.start()
    finally:
        session.window_open = False
        if main:
            signal.signal(signal.SIGTERM, old)
    report(session, "closed")


__all__ = ["Controls", "run_window", "report", "answered", "TICK_MS", "STATE_ENV"]
