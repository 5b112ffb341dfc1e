"""Full double-precision checkpoints inside the run file.

``/checkpoint`` holds two slots, ``slot0`` and ``slot1``, written in turn
(double buffering), so a writer killed while writing one slot still leaves
the other intact. Each slot holds

* ``state``: uint8 (B,), resizable: the whole state as an uncompressed
  ``.npz`` archive (one float64 array per floating state entry, other dtypes
  kept; keys as the scene names them, ``sim/<species>/position`` ...);
* ``meta``: int64 (5,) ``[sequence, frames, step, events, nbytes]``, written
  last. The slot is valid when ``sequence >= 0``. ``frames`` is how many
  frames were on disk when the checkpoint was taken, ``step`` the physics
  step of the state, ``events`` the events on disk, ``nbytes`` the length of
  the archive in ``state``.

Why one archive and not one dataset per array: in SWMR mode no dataset can be
created after the switch, and the set of state arrays can change during a
run (the behaviour engine creates its per-species state on its first
update). A resizable byte dataset holds any state.
"""

from __future__ import annotations

import io

import numpy as np

SLOTS = ("slot0", "slot1")
META = "meta"
STATE = "state"
META_LEN = 5


def rng_state(rng: np.random.Generator) -> np.ndarray:
    """The state of a PCG64 generator as uint64 (6,): state hi/lo, inc hi/lo, has_uint32, uinteger."""
    st = rng.bit_generator.state
    if st["bit_generator"] != "PCG64":
        raise ValueError(f"cannot checkpoint a {st['bit_generator']} generator (allowed: PCG64)")
    m = (1 << 64) - 1
    s, inc = st["state"]["state"], st["state"]["inc"]
    return np.array([s >> 64, s & m, inc >> 64, inc & m, st["has_uint32"], st["uinteger"]], np.uint64)


def set_rng_state(rng: np.random.Generator, a: np.ndarray) -> None:
    """Restore a state written by :func:`rng_state`."""
    a = [int(x) for x in np.asarray(a, np.uint64)]
    rng.bit_generator.state = {
        "bit_generator": "PCG64",
        "state": {"state": (a[0] << 64) | a[1], "inc": (a[2] << 64) | a[3]},
        "has_uint32": a[4],
        "uinteger": a[5],
    }


def pack(state: dict[str, np.ndarray]) -> np.ndarray:
    """The state as npz bytes (uint8 array); floating arrays stored as float64."""
    buf = io.BytesIO()
    arrays = {}
    for k, v in state.items():
        a = np.asarray(v)
        arrays[k] = a.astype(np.float64) if a.dtype.kind == "f" else a
    np.savez(buf, **arrays)
    return np.frombuffer(buf.getvalue(), np.uint8)


def unpack(data: np.ndarray) -> dict[str, np.ndarray]:
    """Inverse of :func:`pack`."""
    with np.load(io.BytesIO(np.asarray(data, np.uint8).tobytes()), allow_pickle=False) as z:
        return {k: (z[k][()] if z[k].shape == () else z[k]) for k in z.files}


def create_slots(f, size_hint: int = 1 << 16) -> None:
    """Create ``/checkpoint/slot{0,1}`` (before the file switches to SWMR)."""
    root = f.create_group("checkpoint")
    root.attrs["format"] = np.bytes_(b"npz")
    chunk = int(min(max(size_hint, 4096), 1 << 20))
    for name in SLOTS:
        g = root.create_group(name)
        g.create_dataset(STATE, shape=(0,), maxshape=(None,), dtype=np.uint8, chunks=(chunk,))
        g.create_dataset(META, data=np.full(META_LEN, -1, np.int64))


def write_slot(f, seq: int, state: dict[str, np.ndarray], frames: int, step: int, events: int) -> None:
    """Write ``state`` into slot ``seq % 2``: invalidate its meta, write the archive, then the meta (flushing in between)."""
    g = f["checkpoint"][SLOTS[seq % 2]]
    data = pack(state)
    g[META][...] = np.full(META_LEN, -1, np.int64)
    f.flush()
    ds = g[STATE]
    if ds.shape[0] < data.size:  # only grows: SWMR readers may not see a dataset shrink
        ds.resize(data.size, axis=0)
    ds[: data.size] = data
    f.flush()
    g[META][...] = np.array([seq, frames, step, events, data.size], np.int64)
    f.flush()


def latest_slot(f, max_frames: int | None = None):
    """The newest valid slot: (group, meta) or None.

    Parameters
    ----------
    f : h5py.File
    max_frames : int, optional
        Ignore checkpoints that refer to more frames than the file holds.
    """
    if "checkpoint" not in f:
        return None
    best = None
    for name in SLOTS:
        g = f["checkpoint"].get(name)
        if g is None or META not in g or STATE not in g:
            continue
        meta = np.asarray(g[META][...], np.int64)
        if meta.shape != (META_LEN,) or meta[0] < 0 or meta[4] > g[STATE].shape[0]:
            continue
        if max_frames is not None and meta[1] > max_frames:
            continue
        if best is None or meta[0] > best[1][0]:
            best = (g, meta)
    return best


def read_slot(g, meta: np.ndarray) -> dict[str, np.ndarray]:
    """The state stored in slot group ``g`` with its ``meta``."""
    return unpack(g[STATE][: int(meta[4])])
