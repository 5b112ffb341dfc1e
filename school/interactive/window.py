"""What the interactive modes need before a window opens: a display, and the HUD's text slot.

The window loop itself (keys, timer, resize, SIGTERM, state lines) is :func:`school.viz.controls.run_window`,
shared with ``school play``.
"""

from __future__ import annotations

from ..errors import SchoolError
from ..viz.play import have_display

UPPER_LEFT = 2  # vtkCornerAnnotation slot of the upper-left corner (what add_text("upper_left") returns)


def require_display(command: str) -> None:
    """A clear error when no window can open (no X or Wayland display)."""
    if not have_display():
        raise SchoolError(f"school {command} needs a display (DISPLAY is not set) "
                          "(allowed: run it on a desktop, use `school serve` for a web page, or the Python API "
                          "off screen, see docs/interactive.md)")


__all__ = ["require_display", "UPPER_LEFT"]
