"""Full double-precision checkpoints inside the run file.

``/checkpoint`` holds two slots, ``slot0`` and ``slot1``, written in turn
(double buffering), so a writer killed while writing one slot still leaves
the other intact. Each slot holds one dataset per state array (float64 for
floating state, other dtypes kept) and a ``meta`` int64 (4,) dataset
``[sequence, frames, step, events]``, written last: the slot is valid when
``sequence >= 0``. ``frames`` is how many frames were on disk when the
checkpoint was taken, ``step`` the physics step of the state, ``events`` the
number of events on disk.

All datasets exist before the file switches to SWMR (no object may be created
after that); a checkpoint rewrites them in place.
"""

from __future__ import annotations

import numpy as np

SLOTS = ("slot0", "slot1")
META = "meta"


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


def _stored(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype.kind == "f":
        return a.astype(np.float64)
    return a


def create_slots(f, template: dict[str, np.ndarray]) -> None:
    """Create ``/checkpoint/slot{0,1}`` with one dataset per key of ``template``."""
    root = f.create_group("checkpoint")
    root.attrs["keys"] = np.array([k.encode() for k in sorted(template)] or [b""], dtype="S")
    for name in SLOTS:
        g = root.create_group(name)
        for k in sorted(template):
            a = _stored(template[k])
            g.create_dataset(k, shape=a.shape, dtype=a.dtype)
        g.create_dataset(META, data=np.full(4, -1, np.int64))


def write_slot(f, seq: int, state: dict[str, np.ndarray], frames: int, step: int, events: int) -> None:
    """Write ``state`` into slot ``seq % 2`` and then its meta (flushing in between)."""
    g = f["checkpoint"][SLOTS[seq % 2]]
    g[META][...] = np.full(4, -1, np.int64)
    f.flush()
    for k, v in state.items():
        ds = g[k]
        a = _stored(v)
        if ds.shape != a.shape:
            raise ValueError(f"checkpoint: {k} changed shape from {ds.shape} to {a.shape}")
        if a.size:
            ds[...] = a
    f.flush()
    g[META][...] = np.array([seq, frames, step, events], np.int64)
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
        if g is None or META not in g:
            continue
        meta = np.asarray(g[META][...], np.int64)
        if meta[0] < 0 or (max_frames is not None and meta[1] > max_frames):
            continue
        if best is None or meta[0] > best[1][0]:
            best = (g, meta)
    return best


def read_slot(g) -> dict[str, np.ndarray]:
    """All arrays of a slot group (keys as written, with ``/`` for nesting)."""
    out: dict[str, np.ndarray] = {}

    def visit(name, obj):
        if hasattr(obj, "shape") and name != META:
            out[name] = obj[()] if obj.shape == () else obj[...]

    g.visititems(visit)
    return out
