"""A run as pose tracks for the animal-behaviour tools: files that ``movement.io.load_dataset``
(and DeepLabCut or SLEAP themselves) load.

Individuals are the fish (``<species>_<index>``, every species in file order), keypoints the
backbone nodes head first (``node_00`` …), positions in metres, confidence 1 (NaN where a fish is
dead: it has no pose). Written through ``movement.io.save_poses``:

* ``POSES.dlc.h5`` / ``POSES.dlc.csv``: a multi-animal DeepLabCut file, in 3D (x, y, z);
* ``POSES.analysis.h5``: a SLEAP analysis file, in 2D (x, y: SLEAP tracks image points).

Species whose backbones have fewer nodes are resampled along the body (linearly between nodes) to
the most nodes any species has, so that every individual has the same keypoints.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import SchoolError
from .source import Source

# extension → (movement saver, dimensions, movement source_software for reading back)
POSE_FORMATS = {".dlc.h5": ("dlc", 3, "DeepLabCut"), ".dlc.csv": ("dlc", 3, "DeepLabCut"),
                ".analysis.h5": ("sleap", 2, "SLEAP")}


def pose_format(name: str) -> str | None:
    """The pose extension ``name`` ends with, or None."""
    low = name.lower()
    return next((ext for ext in POSE_FORMATS if low.endswith(ext)), None)


def _resample(bb: np.ndarray, k: int) -> np.ndarray:
    """Backbones (F, N, P, 3) → (F, N, k, 3), linear in the node index (nodes are evenly spaced along the body)."""
    P = bb.shape[2]
    if P == k:
        return bb
    s = np.linspace(0.0, P - 1, k)
    i0 = np.minimum(np.floor(s).astype(int), P - 2)
    w = (s - i0)[None, None, :, None]
    return bb[:, :, i0] * (1 - w) + bb[:, :, i0 + 1] * w


def dataset(src: Source):
    """The run's frames as a ``movement`` poses dataset (time, space, keypoints, individuals)."""
    from ..tracks.pose import movement_io

    movement_io()
    from movement.io import load_poses

    idx = np.arange(src.frames.start, src.frames.stop, src.frames.step)
    k = max(int(sp.backbone.shape[2]) for sp in src.species)
    parts, names = [], []
    for sp in src.species:
        bb = np.empty((idx.size, sp.count, k, 3), np.float64)
        for k0, block in src.blocks():
            b = _resample(np.asarray(src.read(sp, "backbone", block), np.float64), k)
            alive = np.asarray(src.read(sp, "alive", block), bool)
            b[~alive] = np.nan
            bb[k0:k0 + block.size] = b
        parts.append(bb)
        names += [f"{sp.name}_{i}" for i in range(sp.count)]
    if not names:
        raise SchoolError(f"{src.path}: no fish to export (allowed: a run with at least one fish)")
    pos = np.concatenate(parts, axis=1).transpose(0, 3, 2, 1)          # (F, 3, k, N)
    conf = np.where(np.isfinite(pos).all(axis=1), 1.0, np.nan)         # (F, k, N)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_poses.from_numpy(position_array=pos, confidence_array=conf, individual_names=names,
                                     keypoint_names=[f"node_{j:02d}" for j in range(k)], fps=src.rate,
                                     source_software="school")


def write_poses(src: Source, tmp, ext: str) -> int:
    """Write the pose file of extension ``ext`` to the path ``tmp``; return the number of individuals."""
    from movement.io import save_poses

    saver, dims, _ = POSE_FORMATS[ext]
    ds = dataset(src)
    if dims == 2:
        ds = ds.sel(space=["x", "y"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if saver == "dlc":
            save_poses.to_dlc_file(ds, tmp, split_individuals=False)
        else:
            save_poses.to_sleap_analysis_file(ds, tmp)
    return int(ds.sizes["individuals"])


__all__ = ["POSE_FORMATS", "pose_format", "dataset", "write_poses"]
