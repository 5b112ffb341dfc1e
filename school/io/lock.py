"""The writer's lock on a run file: one writer at a time, and readers can tell a live file.

A run file being written holds an exclusive OS lock on the whole file for as
long as its writer has it open (``school run``, ``school drive -o``, a resume).
A second writer is refused at once; ``school info`` tells a live file from one
whose writer died (the kernel drops the lock of a dead process, even after
SIGKILL).

Which lock, and why. On Linux it is an *open file description* (OFD) record
lock (``fcntl(F_OFD_SETLK)``):

* it belongs to the open file, not to the process, so two writers in one
  process conflict too, and closing some other descriptor of the same file
  (the reader, HDF5 reopening it to mark it closed) does not drop it, as it
  would drop a classic POSIX ``lockf`` lock;
* it is independent of ``flock``, which HDF5 uses for its own file locking,
  so HDF5's locking stays on (it guards the file while it is created, until the
  switch to SWMR mode, where HDF5 drops it) and other programs reading the file
  with HDF5's default locking are not blocked.

Where OFD locks do not exist (macOS), ``flock`` is used instead; HDF5's own
locking, which would then conflict with it in the same process, is turned off
for the writer (:data:`HDF5_LOCKING`). On NFS, ``flock`` and record locks may be
emulated by one another; the lock still excludes a second writer.
"""

from __future__ import annotations

import errno
import fcntl
import os
import struct
from pathlib import Path

from ..errors import SchoolError, os_message

_OFD = hasattr(fcntl, "F_OFD_SETLK")
# struct flock: l_type, l_whence, l_start, l_len, l_pid (+ padding); l_len 0 covers the whole file
_FLOCK = "hhqqi4x"
HDF5_LOCKING = _OFD
"""Whether the writer may keep HDF5's own (flock) file locking on beside this lock."""


_MINE: set[tuple[int, int]] = set()  # (device, inode) of the files this process holds locked


def _request(kind: int) -> bytes:
    return struct.pack(_FLOCK, kind, os.SEEK_SET, 0, 0, 0)


def _key(fd: int) -> tuple[int, int]:
    st = os.fstat(fd)
    return st.st_dev, st.st_ino


def _try_lock(fd: int) -> bool:
    """Take the exclusive lock on ``fd``; False if another open file holds it."""
    try:
        if _OFD:
            fcntl.fcntl(fd, fcntl.F_OFD_SETLK, _request(fcntl.F_WRLCK))
        else:  # pragma: no cover - not Linux
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
            return False
        raise
    return True


def held(path: str | Path) -> bool:
    """True when a live writer in another process holds the lock of ``path`` (False for a missing or
    unreadable file, and for a lock of this process: a resume reads the file it holds)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        if _key(fd) in _MINE:
            return False
        if _OFD:
            got = fcntl.fcntl(fd, fcntl.F_OFD_GETLK, _request(fcntl.F_RDLCK))
            return struct.unpack(_FLOCK, got)[0] != fcntl.F_UNLCK
        try:  # pragma: no cover - not Linux
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return True
        return False
    except OSError:
        return False
    finally:
        os.close(fd)


def busy_message(path) -> str:
    return (f"{path}: is being written by another process (a running `school run`, `school drive -o` or resume) "
            "(allowed: wait for it to finish, stop it, or write to another path)")


class WriterLock:
    """The exclusive lock of one run file, held through an open descriptor until :meth:`release`.

    Use :meth:`create` for a new output and :meth:`existing` for a file to continue.

    Attributes
    ----------
    path : Path
    created : bool
        This lock created the file (so a failed start removes it).
    """

    def __init__(self, path: Path, fd: int, created: bool):
        self.path, self._fd, self.created = path, fd, created

    @classmethod
    def create(cls, path: str | Path, overwrite: bool) -> "WriterLock":
        """Create ``path`` (empty) and lock it; with ``overwrite`` an existing file is locked instead.

        The existing file is not truncated here: a start that fails before writing leaves it as it was.

        Raises
        ------
        SchoolError
            The file exists (without ``overwrite``), another writer holds it, it is a directory, or the
            OS refuses (read-only file system, no permission, missing folder ...).
        """
        path = Path(path)
        flags = os.O_RDWR | os.O_CREAT | (0 if overwrite else os.O_EXCL)
        existed = path.exists()
        try:
            fd = os.open(path, flags, 0o666)
        except FileExistsError:
            if held(path):
                raise SchoolError(busy_message(path)) from None
            raise SchoolError(f"{path}: exists (allowed: another output path, or --overwrite to replace it)") \
                from None
        except OSError as exc:
            raise SchoolError(os_message(path, exc, "cannot create the output")) from None
        lock = cls(path, fd, created=not existed)
        try:
            lock._take()
        except OSError as exc:
            lock.release(remove=True)
            raise SchoolError(os_message(path, exc, "cannot lock the output")) from None
        except SchoolError:
            lock.release(remove=True)
            raise
        return lock

    @classmethod
    def existing(cls, path: str | Path) -> "WriterLock":
        """Lock an existing file to continue writing it (``--resume``).

        Raises
        ------
        SchoolError
            Missing, a directory, not writable, or held by another writer.
        """
        path = Path(path)
        if not path.exists():
            raise SchoolError(f"{path}: no such file (allowed: a run file written by `school run`)")
        try:
            fd = os.open(path, os.O_RDWR)
        except OSError as exc:
            raise SchoolError(os_message(path, exc, "cannot open the run file for writing")) from None
        lock = cls(path, fd, created=False)
        try:
            lock._take()
        except BaseException:
            lock.release()
            raise
        return lock

    def _take(self) -> None:
        if not _try_lock(self._fd):
            raise SchoolError(busy_message(self.path))
        self._key = _key(self._fd)
        _MINE.add(self._key)

    def release(self, remove: bool = False) -> None:
        """Drop the lock; with ``remove``, delete the file if this lock created it."""
        if self._fd is None:
            return
        if remove and self.created:
            try:
                self.path.unlink()
            except OSError:
                pass
        _MINE.discard(getattr(self, "_key", None))
        os.close(self._fd)
        self._fd = None

    def __del__(self):
        if getattr(self, "_fd", None) is not None:
            self.release()


__all__ = ["WriterLock", "held", "busy_message", "HDF5_LOCKING"]
