"""Wall time per named phase of a step, for benchmarks and profiles.

Code marks its phases with ``with timer("name"):``. The default timer does
nothing (one shared null context, no clock read), so marked code costs
nothing when nobody measures.
"""

from __future__ import annotations

import time
from contextlib import nullcontext

_NULL = nullcontext()


class NullTimer:
    def __call__(self, name: str):
        return _NULL


class PhaseTimer:
    """Accumulates seconds per phase name; ``shares()`` gives fractions of the total."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._name = None

    def __call__(self, name: str):
        self._name = name
        return self

    def __enter__(self):
        self._stack = getattr(self, "_stack", [])
        self._stack.append((self._name, time.perf_counter()))
        return self

    def __exit__(self, *exc):
        name, t0 = self._stack.pop()
        dt = time.perf_counter() - t0
        self.seconds[name] = self.seconds.get(name, 0.0) + dt
        # nested phases are not double counted in their parent
        for i, (parent, pt0) in enumerate(self._stack):
            self._stack[i] = (parent, pt0 + dt)
        return False

    def reset(self) -> None:
        self.seconds.clear()

    def total(self) -> float:
        return sum(self.seconds.values())

    def shares(self) -> dict[str, float]:
        tot = self.total() or 1.0
        return {k: v / tot for k, v in self.seconds.items()}


NULL_TIMER = NullTimer()
