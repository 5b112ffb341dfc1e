"""Errors a user can act on. The CLI prints their message alone and exits 2."""

from __future__ import annotations

import errno
import os
import re


class SchoolError(Exception):
    """A problem with the user's input: config, run file or settings.

    The message names the file, the key and the allowed values, in the form
    ``FILE: key: problem (allowed: ...)``.
    """


class UnstableSettingError(SchoolError):
    """A setting (such as dt) that would make the integration unstable."""


class NonFiniteStateError(SchoolError):
    """The state of a fish became NaN or infinite."""

    def __init__(self, species: str, fish: int, time: float, what: str = "state"):
        self.species, self.fish, self.time = species, fish, time
        super().__init__(f"non-finite {what}: species {species!r}, fish {fish}, at t = {time:.6g} s")


class TruncatedFileError(SchoolError):
    """A run file shorter than its HDF5 superblock says, with data past its end."""


class WriteError(SchoolError):
    """The OS refused to write an output: a full disk, a file too large, a read-only folder ..."""


def os_reason(exc: BaseException) -> str:
    """The system's words for an OS error and its errno name, e.g. ``No space left on device (ENOSPC)``.

    h5py raises some OS failures as ``RuntimeError`` with the errno only in its text; it is read from there.
    """
    code = getattr(exc, "errno", None)
    if not code:
        m = re.search(r"errno = (\d+)", str(exc))
        code = int(m.group(1)) if m else None
    if code:
        return f"{os.strerror(code)} ({errno.errorcode.get(code, code)})"
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def os_message(path, exc: BaseException, doing: str) -> str:
    """One line for an OS error on ``path``: ``PATH: doing: reason (ERRNO)``."""
    return f"{path}: {doing}: {os_reason(exc)}"
