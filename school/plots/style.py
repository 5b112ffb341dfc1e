"""The look of every figure: a paper style (labelled axes with units, light frames, one colour per
species), output files by extension, and the checks of ``-o``."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from ..errors import SchoolError

EXTENSIONS = (".png", ".pdf", ".svg")
DPI = 150            # PNG resolution; a figure of W × H inches is W·DPI × H·DPI pixels
WIDTH = 7.0          # in: a two-column figure
SPECIES_COLORS = ("#1f5f8b", "#c8553d", "#2a9d8f", "#8d6a9f", "#e9a23b", "#5c6b73")
DATA_COLOR, MODEL_COLOR = "#1b1b1b", "#c8553d"
PASS_COLOR = "#d62828"

RC = {
    "font.family": "DejaVu Sans",
    "font.size": 8.0,
    "axes.labelsize": 8.0,
    "axes.titlesize": 8.5,
    "legend.fontsize": 7.0,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.linewidth": 0.6,
    "lines.linewidth": 1.0,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "legend.frameon": False,
    "svg.hashsalt": "school",     # reproducible SVG ids
    "pdf.fonttype": 42,           # editable text in PDF
}


@contextmanager
def paper():
    """matplotlib's settings for the block: the paper style on the Agg canvas (no display)."""
    import matplotlib

    with matplotlib.rc_context(RC):
        yield


def figure(width: float, height: float):
    """A :class:`matplotlib.figure.Figure` of ``width`` × ``height`` inches, drawn without pyplot."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def check_output(out) -> Path:
    """``-o FIG`` with an extension :data:`EXTENSIONS` allows."""
    p = Path(str(out))
    if p.suffix.lower() not in EXTENSIONS:
        raise SchoolError(f"-o {out}: unknown figure type {p.suffix or '(no extension)'!r} "
                          f"(allowed: {', '.join(EXTENSIONS)})")
    return p


def save(fig, out) -> Path:
    """Write ``fig`` to ``out`` (its extension picks the format), without a timestamp, so the same
    figure gives the same file."""
    p = check_output(out)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SchoolError(f"-o {out}: cannot create the folder {p.parent} ({exc.strerror})") from None
    meta = {"png": {"Software": None}, "pdf": {"CreationDate": None, "Producer": None, "Creator": None},
            "svg": {"Date": None, "Creator": None}}[p.suffix.lower()[1:]]
    try:
        fig.savefig(p, dpi=DPI, metadata=meta)
    except OSError as exc:
        raise SchoolError(f"-o {out}: cannot write ({exc.strerror or exc})") from None
    return p


def color(i: int) -> str:
    """Colour of the i-th species."""
    return SPECIES_COLORS[i % len(SPECIES_COLORS)]


__all__ = ["paper", "figure", "save", "check_output", "color", "EXTENSIONS", "DPI", "WIDTH", "DATA_COLOR",
           "MODEL_COLOR", "PASS_COLOR"]
