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

from matplotlib import colormaps, rc_context
from matplotlib.figure import Figure

#: A column of a two-column paper (IEEE, Elsevier, Springer: 3.3-3.5 in) [in].
ONE_COLUMN_IN = 3.5
#: The full text width of a two-column paper (6.9-7.2 in) [in].
TWO_COLUMNS_IN = 7.0
#: The resolution every figure is saved at [dots per inch]: what journals ask for line art with photos.
DPI = 300

#: The sizes of text set apart from the rc defaults below [pt]: an obstacle's ``#id`` and a
#: contact's text; the robot's time marks and an obstacle's (smaller: they name a place,
#: not a thing); a small panel's title (the contact zoom, a sweep's axis).
ID_LABEL_PT = 6.0
TIME_MARK_PT = 5.5
OBSTACLE_TIME_MARK_PT = 5.0
PANEL_TITLE_PT = 7.0

#: The colours every figure shares: the robot; collisions and contacts; the goal; close
#: approaches (< d_safe/3, < 2 d_safe/3, < d_safe); successes and timeouts (trials.png).
ROBOT_COLOUR = "black"
COLLISION_COLOUR = "#d62728"
GOAL_COLOUR = "tab:green"
CLOSE_COLOURS = ("#d62728", "#ff7f0e", "#e8c500")
#: Greys: the arena's wall, static geometry's fill and edge (and the zoom's outline), an
#: obstacle's time mark, the outline of an obstacle's disc in the animation.
WALL_COLOUR = "0.3"
GEOMETRY_FILL_COLOUR = "0.8"
GEOMETRY_EDGE_COLOUR = "0.4"
OBSTACLE_TIME_MARK_COLOUR = "0.3"
OBSTACLE_EDGE_COLOUR = "0.2"
#: The robot's disc and its chosen rollout in the animation.
ANIMATION_ROBOT_COLOUR = "tab:blue"
SUCCESS_COLOUR = "#4d9221"
TIMEOUT_COLOUR = "0.55"
#: The planners' colours in trials.png: tab10 without its red (collisions) and green (successes).
PLANNER_COLOURS = ("tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")
# tab20's families but orange and red, which mark close approaches and collisions: dark shades, then light.
_OBSTACLE_FAMILIES = (0, 2, 4, 5, 6, 7, 8, 9)
#: The obstacles' colours, in trace order, cycled (navkit.experiments.figures.obstacle_colours).
OBSTACLE_PALETTE = tuple(colormaps["tab20"].colors[2 * f + shade] for shade in (0, 1) for f in _OBSTACLE_FAMILIES)
#: summary.png: the mean arrival time's colour (left scale), the collision rate's (right scale),
#: the planners' line styles and markers, in order; the base point's value is a wide pale
#: solid line, unlike any planner's.
ARRIVAL_COLOUR = "tab:blue"
COLLISION_RATE_COLOUR = "tab:red"
PLANNER_LINE_STYLES = ("-o", "--s", ":^", "-.D")
BASE_LINE: dict[str, Any] = {"ls": "-", "lw": 3.0, "alpha": 0.25}
#: The base line's legend entry (both scales' base lines share it).
BASE_LEGEND_COLOUR = "0.45"

#: The episode animation (trajectory.gif), seen on a screen, not printed: its size [in] and
#: text [pt] (an obstacle's #id, a predicted track's end, the outcome, the title and clock).
ANIMATION_SIZE_IN = (5.5, 6.9)
ANIMATION_ID_PT = 7.0
ANIMATION_TRACK_END_PT = 6.0
ANIMATION_LEGEND_PT = 7.0
ANIMATION_VERDICT_PT = 9.0
ANIMATION_TITLE_PT = 10.0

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
