"""Image and movie outputs: what ``-o OUT`` means, and one writer per kind.

=====================  ==========================================================
``OUT``                output
=====================  ==========================================================
``shot.mp4``           H.264 movie (imageio-ffmpeg), even width and height
``shot.gif``           looping GIF
``dir/`` or a dir      PNG sequence ``dir/frame_%04d.png``
``dir/f_%04d.png``     PNG sequence with that pattern
``still.png`` (.jpg)   one still; needs ``--frame K``
=====================  ==========================================================

Sequence files are numbered by run frame index, so ``--frames 100:200``
writes ``frame_0100.png`` .. ``frame_0199.png``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SchoolError

MOVIE_EXT = (".mp4",)
GIF_EXT = (".gif",)
STILL_EXT = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
DEFAULT_PATTERN = "frame_%04d.png"
ALLOWED = "OUT.mp4, OUT.gif, a directory or a pattern such as frames/frame_%04d.png, or OUT.png with --frame K"


@dataclass(frozen=True)
class Output:
    """``kind`` is 'mp4', 'gif', 'sequence' or 'still'; ``path`` the file, or the pattern of a sequence."""

    kind: str
    path: str


def output_for(out, still: bool) -> Output:
    """Decide what ``-o OUT`` asks for. ``still`` is True when one frame (``--frame K``) is rendered."""
    text = str(out)
    p = Path(text)
    ext = p.suffix.lower()
    if "%" in p.name:
        try:
            p.name % 0
        except (TypeError, ValueError):
            raise SchoolError(f"{text}: not a frame pattern (allowed: e.g. frames/frame_%04d.png)") from None
        if ext not in STILL_EXT:
            raise SchoolError(f"{text}: a frame pattern must end in an image type (allowed: {', '.join(STILL_EXT)})")
        return Output("sequence", text)
    if text.endswith(("/", "\\")) or p.is_dir() or ext == "":
        return Output("sequence", str(p / DEFAULT_PATTERN))
    if ext in MOVIE_EXT + GIF_EXT:
        if still:
            raise SchoolError(f"{text}: --frame K renders one still, which needs an image file "
                              f"(allowed: {', '.join(STILL_EXT)})")
        return Output("mp4" if ext in MOVIE_EXT else "gif", text)
    if ext in STILL_EXT:
        if not still:
            raise SchoolError(f"{text}: one image needs --frame K (allowed: {ALLOWED})")
        return Output("still", text)
    raise SchoolError(f"{text}: unknown output type {ext!r} (allowed: {ALLOWED})")


class FrameWriter:
    """Writes rendered frames (H, W, 3) uint8 to one :class:`Output`. Use as a context manager.

    Parameters
    ----------
    output : Output
    fps : float
        Frames per second of a movie or GIF.
    size : (W, H)
    quality : int
        0..10, H.264 quality of an mp4 (imageio-ffmpeg's scale).
    """

    def __init__(self, output: Output, fps: float, size: tuple[int, int], quality: int = 8):
        import imageio.v2 as iio

        self.output, self.fps, self.count = output, float(fps), 0
        if not (0.1 <= self.fps <= 240.0):
            raise SchoolError(f"--fps {fps:g} is out of range (allowed: 0.1..240)")
        w, h = size
        path = Path(output.path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._w = None
        if output.kind == "mp4":
            if w % 2 or h % 2:
                raise SchoolError(f"{output.path}: --size {w}x{h}: H.264 needs even sizes (allowed: e.g. 1280x720)")
            self._w = iio.get_writer(output.path, format="FFMPEG", fps=self.fps, codec="libx264", quality=quality,
                                     macro_block_size=2, pixelformat="yuv420p", ffmpeg_log_level="error")
        elif output.kind == "gif":
            # Pillow keeps durations in whole ms; GIF players round to 10 ms.
            self._w = iio.get_writer(output.path, mode="I", duration=1000.0 / self.fps, loop=0)

    def write(self, img: np.ndarray, index: int) -> None:
        """Append frame ``img``; ``index`` is its run frame (names the files of a sequence)."""
        import imageio.v2 as iio

        if self.output.kind in ("mp4", "gif"):
            self._w.append_data(img)
        elif self.output.kind == "sequence":
            iio.imwrite(self.output.path % index, img)
        else:
            iio.imwrite(self.output.path, img)
        self.count += 1

    def close(self) -> None:
        if self._w is not None:
            self._w.close()
            self._w = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


__all__ = ["Output", "output_for", "FrameWriter", "DEFAULT_PATTERN"]
