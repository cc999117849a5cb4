"""The look of every figure navkit saves as PNG (trials.png, trajectories, summary.png):
one matplotlib style, the two widths a journal page gives a figure, and the resolution.

A figure is drawn at the width it will be printed at, so that its 6-8 pt text is read
at 6-8 pt: :data:`ONE_COLUMN_IN` (3.5 in, a column of a two-column paper) or
:data:`TWO_COLUMNS_IN` (7 in, the full text width), saved at :data:`DPI` (300): a file
of ``width_in * DPI`` by ``height_in * DPI`` pixels, never cropped
(:func:`save_figure`). Drawing and saving happen inside :func:`paper_style`, which holds
:data:`STYLE`, because matplotlib reads some settings (tick labels) only when it draws.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from matplotlib import rc_context
from matplotlib.figure import Figure

#: A column of a two-column paper (IEEE, Elsevier, Springer: 3.3-3.5 in) [in].
ONE_COLUMN_IN = 3.5
#: The full text width of a two-column paper (6.9-7.2 in) [in].
TWO_COLUMNS_IN = 7.0
#: The resolution every figure is saved at [dots per inch]: what journals ask for line art with photos.
DPI = 300

#: The rc settings of every figure: text 6-8 pt at print size, thin lines, no legend frames.
STYLE: dict[str, Any] = {
    "font.family": "DejaVu Sans",
    "font.size": 7.0,
    "axes.titlesize": 7.5,
    "axes.labelsize": 7.0,
    "xtick.labelsize": 6.0,
    "ytick.labelsize": 6.0,
    "legend.fontsize": 6.0,
    "figure.titlesize": 8.0,
    "axes.linewidth": 0.6,
    "lines.linewidth": 1.0,
    "lines.markersize": 4.0,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "xtick.major.size": 2.5,
    "ytick.major.size": 2.5,
    "legend.frameon": False,
    "legend.handlelength": 1.8,
    "figure.dpi": DPI,
    "savefig.dpi": DPI,
    "figure.constrained_layout.h_pad": 0.02,
    "figure.constrained_layout.w_pad": 0.02,
}


@contextmanager
def paper_style() -> Iterator[None]:
    """:data:`STYLE` in force for the block: draw and save a figure inside it."""
    with rc_context(STYLE):
        yield


def paper_figure(width_in: float, height_in: float) -> Figure:
    """A figure of ``width_in`` x ``height_in`` [in] with constrained layout; call it, draw
    on it and :func:`save_figure` it inside :func:`paper_style`."""
    return Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")


def save_figure(fig: Figure, path: Path) -> Path:
    """``fig`` as a PNG of exactly its size times :data:`DPI` pixels (laid out, not cropped)."""
    fig.savefig(path, dpi=DPI)
    return path
