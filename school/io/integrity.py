"""Is an HDF5 file whole? Its size against the end address its superblock stores, and whether
the chunks a reader needs lie inside it.

A copy cut short, or a disk that filled up, leaves a file shorter than the
end-of-file address HDF5 stored in the superblock. HDF5 checks this itself on
a normal open, but not in SWMR-read mode, which the reader needs for files
whose writer is alive or was killed: data past the end then reads as zeros,
and metadata past the end fails its checksum, which SWMR readers retry with
ever longer sleeps. So the reader first compares the two here
(:func:`extent`); for a short file it opens HDF5 with one metadata read
attempt (:func:`open_fail_fast`), so metadata past the end fails at once, and
checks that every chunk it will read lies inside the file (:func:`past_end`).

Superblock layouts (HDF5 File Format Specification 3.0, §II.A): versions 0 and
1 store the base address, the free-space address, then the end-of-file address
after a fixed header (24 bytes for v0, 28 for v1); versions 2 and 3 (h5py's
``libver="v110"``) store the base address at byte 12, then the superblock
extension address and the end-of-file address. The superblock sits at byte 0
or after a user block of 512, 1024, 2048 ... bytes. The stored end-of-file
address counts from the start of the file, user block included: HDF5's own
check (``H5F__super_read``) refuses a file when ``(size - base) + base <
stored end``, i.e. ``size < stored end``.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from dataclasses import dataclass
from pathlib import Path

import h5py

SIGNATURE = b"\x89HDF\r\n\x1a\n"


@dataclass(frozen=True)
class Extent:
    """Where an HDF5 file should end and where it does.

    Attributes
    ----------
    version : int
        Superblock version, 0..3.
    base : int
        Byte address of the superblock (the user block's size).
    end : int
        The stored end-of-file address, bytes from the start of the file.
    size : int
        Bytes on disk.
    """

    version: int
    base: int
    end: int
    size: int

    @property
    def short(self) -> bool:
        """The file ends before the address its superblock stores."""
        return self.size < self.end


def _uint(b: bytes) -> int | None:
    v = int.from_bytes(b, "little")
    return None if v == (1 << (8 * len(b))) - 1 else v


def _parse(head: bytes, at: int, size: int) -> Extent | None:
    """The extent from the superblock bytes ``head`` found at byte ``at``, or None if they make no sense."""
    if len(head) < 9:
        return None
    v = head[8]
    if v in (0, 1):
        if len(head) < 16:
            return None
        o = head[13]
        first = 24 if v == 0 else 28
        fields = [head[first + i * o:first + (i + 1) * o] for i in range(3)]  # base, free space, end of file
    elif v in (2, 3):
        o = head[9]
        fields = [head[12 + i * o:12 + (i + 1) * o] for i in range(3)]      # base, extension, end of file
    else:
        return None
    if o not in (2, 4, 8, 16, 32) or any(len(f) != o for f in fields):
        return None
    base, eof = _uint(fields[0]), _uint(fields[2])
    if eof is None:
        return None
    return Extent(version=v, base=at if base is None else base, end=eof, size=size)


def extent(path: str | Path) -> Extent | None:
    """The :class:`Extent` of an HDF5 file, or None when no superblock is found (not HDF5, or empty).

    Reads at most a few hundred bytes at each place a superblock may sit.
    """
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        at = 0
        while at + len(SIGNATURE) <= size:
            fh.seek(at)
            head = fh.read(256)
            if head[:8] == SIGNATURE:
                return _parse(head, at, size)
            at = 512 if at == 0 else 2 * at
    return None


# -- opening a short file without HDF5's retries ---------------------------------------------------
_lib = None


def _hdf5_library():
    """The HDF5 C library h5py itself loaded (a second copy would not know h5py's property lists), or None."""
    global _lib
    if _lib is not None:
        return _lib or None
    paths = []
    try:
        with open("/proc/self/maps") as fh:
            paths = [ln.split()[-1] for ln in fh if "libhdf5" in ln and "_hl" not in ln and "/" in ln]
    except OSError:  # pragma: no cover - not Linux
        pass
    pkg = os.path.dirname(os.path.dirname(h5py.__file__))
    paths += glob.glob(os.path.join(pkg, "h5py.libs", "libhdf5-*")) + \
        glob.glob(os.path.join(os.path.dirname(h5py.__file__), ".dylibs", "libhdf5.*"))
    for p in dict.fromkeys(paths):
        if "_hl" in os.path.basename(p):
            continue
        try:
            lib = ctypes.CDLL(p)
            fn = lib.H5Pset_metadata_read_attempts
        except (OSError, AttributeError):
            continue
        fn.argtypes, fn.restype = (ctypes.c_int64, ctypes.c_uint), ctypes.c_int
        _lib = lib
        return lib
    _lib = False
    return None


def can_fail_fast() -> bool:
    """Whether :func:`open_fail_fast` is available (the HDF5 library h5py uses was found)."""
    return _hdf5_library() is not None


def open_fail_fast(path: str | Path) -> h5py.File:
    """Open read-only in SWMR-read mode with a single metadata read attempt.

    Metadata that lies past the end of a short file then fails its checksum at
    once (``OSError``/``RuntimeError``) instead of being retried for minutes.

    Raises
    ------
    RuntimeError
        When the HDF5 library cannot be reached (see :func:`can_fail_fast`).
    """
    lib = _hdf5_library()
    if lib is None:
        raise RuntimeError("the HDF5 library of h5py was not found")
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_fclose_degree(h5py.h5f.CLOSE_STRONG)
    fapl.set_file_locking(False, True)
    if lib.H5Pset_metadata_read_attempts(fapl.id, 1) < 0:
        raise RuntimeError("H5Pset_metadata_read_attempts failed")
    fid = h5py.h5f.open(os.fsencode(str(path)), h5py.h5f.ACC_RDONLY | h5py.h5f.ACC_SWMR_READ, fapl)
    return h5py.File(fid)


# -- chunks inside the file ------------------------------------------------------------------------
def _rows_past_end(ds: h5py.Dataset, rows: int, size: int) -> int | None:
    """The first row of ``ds[:rows]`` not stored inside ``size`` bytes (or never stored), or None."""
    if rows <= 0 or ds.size == 0:
        return None
    dcpl = ds.id.get_create_plist()
    layout = dcpl.get_layout()
    if layout == h5py.h5d.COMPACT:  # inside its object header, which was read to get here
        return None
    if layout == h5py.h5d.CONTIGUOUS:
        off = ds.id.get_offset()
        return 0 if off is None or off + ds.id.get_storage_size() > size else None
    chunks = ds.chunks
    per_row = math.prod(math.ceil(s / c) for s, c in zip(ds.shape[1:], chunks[1:]))
    inside: dict[int, int] = {}  # first row of a chunk → its chunks stored inside the file

    def visit(info):
        row = info.chunk_offset[0]
        if row < rows and info.byte_offset is not None and info.byte_offset + info.size <= size:
            inside[row] = inside.get(row, 0) + 1

    if hasattr(ds.id, "chunk_iter"):
        ds.id.chunk_iter(visit)
    else:  # pragma: no cover - HDF5 < 1.12.3
        for i in range(ds.id.get_num_chunks()):
            visit(ds.id.get_chunk_info(i))
    # a chunk past the end, or never written (which reads as fill values), leaves its rows uncovered
    return next((r for r in range(0, rows, chunks[0]) if inside.get(r, 0) < per_row), None)


def past_end(f: h5py.File, size: int, needs: dict[str, int] | None = None) -> str | None:
    """What a reader would read past the end of a short file, or None when everything lies inside.

    Parameters
    ----------
    f : h5py.File
        Opened with :func:`open_fail_fast` (metadata past the end then fails at once).
    size : int
        Bytes on disk.
    needs : dict of str to int, optional
        Dataset path → rows (along axis 0) that will be read; datasets not named are not read.
        Default: every row of every dataset.

    Returns
    -------
    str or None
        ``"DATASET from row K"``, or ``"the file's structure"`` when metadata itself lies past the end.
    """
    names: list[str] = []
    try:
        if needs is None:
            f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
        else:
            names = list(needs)
        for name in names:
            ds = f[name]
            rows = ds.shape[0] if needs is None and ds.ndim else (needs or {}).get(name, 1)
            row = _rows_past_end(ds, int(rows) if ds.ndim else 1, size)
            if row is not None:
                return f"{name} from row {row}"
    except (OSError, RuntimeError, KeyError, ValueError):
        return "the file's structure"
    return None


__all__ = ["Extent", "extent", "open_fail_fast", "can_fail_fast", "past_end", "SIGNATURE"]
