"""Run files: the recorder, checkpoints and the lazy reader (``docs/run-file.md``)."""

from .reader import Element, Run, SpeciesData, open_run

__all__ = ["open_run", "Run", "SpeciesData", "Element"]
