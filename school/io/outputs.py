"""Output paths of every command (``school run``, ``drive -o``, ``render -o``, ``export -o``).

An output is never an input of the same command (``--overwrite`` does not
change that), never a directory, and never an existing file unless
``--overwrite`` is given; a file that a live writer holds is never replaced.
Its folder is made and proven writable before any work starts, so a read-only
folder or a full disk is one line up front, not a traceback after the work.
"""

from __future__ import annotations

import glob
import os
import re
import tempfile
from pathlib import Path

from ..errors import SchoolError, os_reason
from .lock import busy_message, held

EXISTS = "exists (allowed: another output path, or --overwrite to replace it)"


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


def writable_folder(folder: str | Path, for_path, create: bool = False) -> None:
    """Prove a file can be created in ``folder`` (made first with ``create``; else its nearest existing
    ancestor is probed, and the command's writer makes the rest).

    Raises
    ------
    SchoolError
        ``FOR_PATH: cannot write in FOLDER: reason (ERRNO)``: read-only, no permission, no space for a file ...
    """
    folder = Path(folder) if str(folder) else Path(".")
    where = folder
    try:
        if create:
            folder.mkdir(parents=True, exist_ok=True)
        while not where.exists() and where != where.parent:
            where = where.parent
        fd, probe = tempfile.mkstemp(dir=where, prefix=".school-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise SchoolError(f"{for_path}: cannot write in {where}: {os_reason(exc)} (allowed: a writable "
                          "folder)") from None


def check_output(path: str | Path, inputs=(), overwrite: bool = False, create: bool = False) -> Path:
    """Refuse an output that would replace an input, a directory, a live run file, or (without
    ``overwrite``) any existing file; prove its folder writable (``create``: make it). Returns the path.

    Parameters
    ----------
    path : str or Path
    inputs : iterable of str or Path
        The command's input files (None entries are skipped).
    overwrite : bool
        ``--overwrite``: an existing output (not an input) may be replaced.
    create : bool
        Make the output's folder now.

    Raises
    ------
    SchoolError
        One line naming the path.
    """
    p = Path(path)
    for src in inputs:
        if src is not None and Path(src).exists() and p.exists() and _same(p, Path(src)):
            raise SchoolError(f"{p}: is also an input of this command; writing it would destroy that input "
                              "(allowed: another output path; --overwrite never replaces an input)")
    if p.is_dir():
        raise SchoolError(f"{p}: is a directory (allowed: a file path)")
    if p.exists():
        if held(p):
            raise SchoolError(busy_message(p))
        if not overwrite:
            raise SchoolError(f"{p}: {EXISTS}")
    writable_folder(p.parent, p, create)
    return p


def check_pattern(pattern: str, inputs=(), overwrite: bool = False) -> None:
    """:func:`check_output` for a numbered sequence ``DIR/frame_%04d.png``: refuse a folder that already
    holds files of the pattern (without ``overwrite``) and make the folder."""
    p = Path(pattern)
    pat = glob.escape(p.name)
    pat = re.sub(r"%0?\d*d", "*", pat)
    found = sorted(glob.glob(os.path.join(glob.escape(str(p.parent)), pat)))
    for src in inputs:
        for f in found:
            if src is not None and Path(src).exists() and _same(Path(f), Path(src)):
                raise SchoolError(f"{f}: is also an input of this command (allowed: another output folder)")
    if found and not overwrite:
        raise SchoolError(f"{p.parent}: holds {len(found)} files of {p.name} ({Path(found[0]).name} ...) "
                          "(allowed: another folder, or --overwrite to replace them)")
    writable_folder(p.parent, pattern)


__all__ = ["check_output", "check_pattern", "writable_folder", "EXISTS"]
