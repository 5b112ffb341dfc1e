"""The window loop shared by the interactive modes: keys bound to plain methods, a timer that ticks.

Everything a window does goes through methods the modes also expose for scripts and tests; this
module only wires them to VTK events.
"""

from __future__ import annotations

import time

from ..errors import SchoolError
from ..viz.play import have_display

TICK_MS = 33  # timer period of the window, ms (about 30 redraws a second)
UPPER_LEFT = 2  # vtkCornerAnnotation slot of the upper-left corner (what add_text("upper_left") returns)


def require_display(command: str) -> None:
    """A clear error when no window can open (no X or Wayland display)."""
    if not have_display():
        raise SchoolError(f"school {command} needs a display (DISPLAY is not set) "
                          "(allowed: run it on a desktop, or use the Python API off screen, see docs/interactive.md)")


def run_window(plotter, keys: dict, tick) -> None:
    """Bind ``keys`` (VTK key symbol → callable), call ``tick(wall_seconds)`` every timer event, run until closed."""
    for key, fn in keys.items():
        plotter.add_key_event(key, fn)
    last = [time.perf_counter()]

    def on_timer(*_):
        now = time.perf_counter()
        tick(now - last[0])
        last[0] = now
        plotter.render()

    plotter.show(interactive_update=True, auto_close=False)
    plotter.iren.add_observer("TimerEvent", on_timer)
    plotter.iren.create_timer(TICK_MS, repeating=True)
    plotter.iren.start()


__all__ = ["run_window", "require_display", "TICK_MS"]
