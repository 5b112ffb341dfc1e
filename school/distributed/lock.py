"""One sweep at a time per OUT_DIR: an exclusive OS lock on ``OUT_DIR/.sweep.lock``.

Two sweeps writing one directory would run the same variants twice, each
resuming or replacing the other's files. The lock is ``flock`` on a file in
the directory, held by the sweep's client process for the whole sweep and
released by the OS when that process ends, however it ends (a crash or a
kill leaves no stale lock). The file itself stays; it names its last holder.

>>> with sweep_lock(out_dir):                     # doctest: +SKIP
...     ...                                        # the sweep
"""

from __future__ import annotations

import fcntl
import os
import socket
import time
from contextlib import contextmanager
from pathlib import Path

from ..errors import SchoolError

LOCK_NAME = ".sweep.lock"


@contextmanager
def sweep_lock(out_dir: str | Path):
    """Hold the sweep lock of the existing directory ``out_dir`` for the block.

    Raises
    ------
    SchoolError
        At once, without waiting, if another sweep holds it (naming that sweep's process and
        host), or if the lock file cannot be opened.
    """
    path = Path(out_dir) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise SchoolError(f"-o {out_dir}: cannot open the sweep lock {path} ({exc.strerror}) "
                          "(allowed: a writable directory)") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip() or "a process"
            raise SchoolError(f"-o {out_dir}: another sweep is writing into this directory ({holder}) "
                              "(allowed: wait for it to end, or sweep into another -o directory)") from None
        text = f"sweep pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
        os.ftruncate(fd, 0)
        os.pwrite(fd, text.encode(), 0)
        yield path
    finally:
        os.close(fd)  # closing the descriptor releases the lock


__all__ = ["sweep_lock", "LOCK_NAME"]
