"""What every interactive session shares: keys bound to plain methods, and ``with``.

A session lists its bindings in ``keys`` (VTK key symbols → methods), so a window
and an off-screen test drive it the same way, and closes itself in ``close()``.
"""

from __future__ import annotations


class Controls:
    """Mixin for :class:`school.viz.Player` and the interactive modes."""

    keys: dict

    def on_key(self, key: str) -> bool:
        """Dispatch a key symbol (VTK names: 'space', 'plus', 'Up', 'c', ...); False if unbound."""
        fn = self.keys.get(key)
        if fn is None:
            return False
        fn()
        return True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
