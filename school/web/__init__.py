"""``school serve``: playback and the two interactive modes as a web page (trame, PyVista's web backend).

The scene is drawn off screen on the server (no display needed) and streamed to the browser by
trame's remote view; the page's controls and keys are the windows' (docs/interactive.md).
Needs the ``web`` extra: ``pip install -e ".[web]"``.
"""

from .app import drive_page, model_page, run_page
from .page import Page

__all__ = ["Page", "run_page", "model_page", "drive_page"]
