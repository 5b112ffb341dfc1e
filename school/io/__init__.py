"""Run files: the recorder, checkpoints and the lazy reader (``docs/run-file.md``); the writer's lock,
the truncation check and the output checks every command applies (``docs/reliability.md``)."""

from .reader import Element, Run, SpeciesData, open_run

__all__ = ["open_run", "Run", "SpeciesData", "Element"]
