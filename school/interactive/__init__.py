"""The interactive modes of Gates (2001) §5, drawn with the same scene code as ``school render``.

:class:`Modeller` (``school model``)
    One fish swimming in place in its body frame; sliders edit its species, keys preview turns and
    rapid starts, and the edit is saved as a TOML species block.
:class:`Driver` (``school drive``)
    A fish (or a config's school) swimming in the world, steered with the mouse and keys, optionally
    recorded to a run file.

Every interaction is a plain method, so both run off screen (``off_screen=True``) from scripts and tests.
Controls: docs/interactive.md.
"""

from .drive import Driver
from .model import Modeller

__all__ = ["Modeller", "Driver"]
