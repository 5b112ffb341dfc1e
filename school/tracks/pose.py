"""Pose-estimation files through the ``movement`` package's own loaders (Sirmpilatze et al.,
neuroinformatics-unit/movement): DeepLabCut, SLEAP, LightningPose, Anipose and NWB.

Each animal's centre is the mean of its tracked keypoints in a frame; its heading, where the head
and tail keypoints are both tracked, points from the last keypoint to the first (``--head`` and
``--tail`` pick others). 2D files are in image pixels (y down) and are flipped to y up; 3D files
(Anipose, 3D DeepLabCut) keep their axes and unit.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import SchoolError
from .source import Tracks, check_fps, image_plane

# format name → movement's source_software
SOFTWARE = {"deeplabcut": "DeepLabCut", "sleap": "SLEAP", "lightningpose": "LightningPose", "anipose": "Anipose",
            "nwb": "NWB"}


def movement_io():
    """``movement.io``, or one line on how to install it."""
    try:
        import movement.io  # noqa: F401 - the loaders register on import
    except ImportError:
        raise SchoolError("the movement package is not installed (allowed: pip install 'school[analysis]')") from None
    import movement.io as mio

    return mio


def _order(names: list[str], head: str | None, tail: str | None, path) -> list[int]:
    """Keypoint indices, head first and tail last."""
    idx = list(range(len(names)))
    for which, name in (("head", head), ("tail", tail)):
        if name is not None and name not in names:
            raise SchoolError(f"{path}: --{which} {name!r}: no such keypoint (allowed: {', '.join(names)})")
    if head is not None:
        idx.remove(names.index(head))
        idx.insert(0, names.index(head))
    if tail is not None:
        idx.remove(names.index(tail))
        idx.append(names.index(tail))
    return idx


def read_pose(path: Path, fmt: str, fps: float | None = None, head: str | None = None,
              tail: str | None = None) -> Tracks:
    """A pose file read by ``movement.io.load_dataset``.

    Parameters
    ----------
    path : Path
    fmt : str
        A key of :data:`SOFTWARE`.
    fps : float, optional
        Frames per second (DeepLabCut, LightningPose and Anipose files do not store it; SLEAP and
        NWB files may).
    head, tail : str, optional
        Keypoints that define the heading (default the first and the last).

    Returns
    -------
    Tracks
    """
    mio = movement_io()
    kw = {} if fmt == "nwb" else {"fps": fps}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = mio.load_dataset(path, SOFTWARE[fmt], **kw)
    except SchoolError:
        raise
    except Exception as exc:  # noqa: BLE001 - movement raises ValueError, OSError, KeyError, ... per format
        why = " ".join(str(exc).split())[:300] or type(exc).__name__
        raise SchoolError(f"{path}: movement cannot load it as {SOFTWARE[fmt]} ({why})") from None
    if "position" not in ds or "keypoints" not in ds.position.dims:
        raise SchoolError(f"{path}: not a poses dataset (allowed: pose tracks of {', '.join(SOFTWARE.values())})")
    pos = ds.position.transpose("time", "individuals", "keypoints", "space").values.astype(np.float64)
    space = [str(s) for s in ds.space.values]
    rate = fps if fps is not None else ds.attrs.get("fps")
    rate = check_fps(rate, path, f"{SOFTWARE[fmt]} fps")
    names = [str(k) for k in ds.keypoints.values]
    order = _order(names, head, tail, path)
    pos = pos[:, :, order]
    if len(space) == 2:
        kp, dims, unit = image_plane(pos), 2, "px"
    else:
        kp, dims, unit = pos[..., :3], 3, "file unit"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # all keypoints missing: the centre is NaN
        centre = np.nanmean(kp, axis=2)
    return Tracks(position=centre, times=np.arange(pos.shape[0]) / rate, fps=rate, format=fmt, path=path,
                  unit=unit, dims=dims, keypoints=kp if kp.shape[2] >= 2 else None,
                  keypoint_names=tuple(names[i] for i in order),
                  individuals=tuple(str(i) for i in ds.individuals.values))


__all__ = ["read_pose", "SOFTWARE", "movement_io"]
