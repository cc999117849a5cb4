"""Figures: trajectory plots in the style of Hahn 2025's Fig. 7, 8 and 10, the per-trial
comparison chart, and an episode animation (GIF).

Every function draws with matplotlib's object API, the ``save_*`` functions on a figure
they create and save, the ``draw_*`` functions and :func:`episode_frames` on an axes they
are given; none touches pyplot's global state, so they work under any backend. Each
obstacle keeps one colour (:func:`obstacle_colours`) and its ``#id`` in every figure.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import patheffects
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from numpy.typing import NDArray

from navkit.experiments.figure_style import (
    ANIMATION_ID_PT,
    ANIMATION_LEGEND_PT,
    ANIMATION_ROBOT_COLOUR,
    ANIMATION_SIZE_IN,
    ANIMATION_TITLE_PT,
    ANIMATION_TRACK_END_PT,
    ANIMATION_VERDICT_PT,
    ARRIVAL_COLOUR,
    BASE_LEGEND_COLOUR,
    BASE_LINE,
    CLOSE_COLOURS,
    COLLISION_COLOUR,
    COLLISION_RATE_COLOUR,
    GEOMETRY_EDGE_COLOUR,
    GEOMETRY_FILL_COLOUR,
    GOAL_COLOUR,
    ID_LABEL_PT,
    OBSTACLE_EDGE_COLOUR,
    OBSTACLE_PALETTE,
    OBSTACLE_TIME_MARK_COLOUR,
    OBSTACLE_TIME_MARK_PT,
    ONE_COLUMN_IN,
    PANEL_TITLE_PT,
    PLANNER_COLOURS,
    PLANNER_LINE_STYLES,
    ROBOT_COLOUR,
    STYLE,
    SUCCESS_COLOUR,
    TIME_MARK_PT,
    TIMEOUT_COLOUR,
    TWO_COLUMNS_IN,
    WALL_COLOUR,
    paper_figure,
    paper_style,
    save_figure,
)
from navkit.plugin.robot import RobotState
from navkit.plugin.rollout import rollout
from navkit.sim.scenario import Scenario


def obstacle_colours(count: int) -> list[tuple[float, float, float]]:
    """One RGB colour per obstacle, in trace order: 16 distinct colours of matplotlib's
    qualitative tab20 (without its reds and oranges), cycled beyond 16 obstacles."""
    return [OBSTACLE_PALETTE[m % len(OBSTACLE_PALETTE)] for m in range(count)]


def describe_contact(contact: Mapping[str, Any]) -> str:
    """``"collision with #3 at 12.4 s"``, or ``"... with static geometry ..."`` when the
    contact's ``obstacle_id`` is None (the contact records of docs/formats.md)."""
    obstacle_id = contact.get("obstacle_id")
    touched = "static geometry" if obstacle_id is None else f"#{obstacle_id}"
    return f"collision with {touched} at {float(contact['time_s']):.1f} s"


def _tick_grid(
    trace: Mapping[str, NDArray[Any]], period_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The trace's instants with the end of the last tick appended, (T + 1,) [s]; the robot's
    centre at each, (T + 1, 2) [m] (``final_robot`` last); the obstacles' centres at each,
    (T + 1, M, 2) [m], NaN where absent, the last row the last tick held at its predecessor's
    velocity (the trace has no obstacle sample after its last tick)."""
    time_s = np.asarray(trace["time_s"], dtype=float)
    times = np.append(time_s, time_s[-1] + period_s)
    robot = np.vstack([trace["robot"][:, :2], np.asarray(trace["final_robot"])[None, :2]])
    truth = np.asarray(trace["true_positions"], dtype=float)
    step = truth[-1] - truth[-2] if len(truth) > 1 else np.zeros_like(truth[-1])
    return times, robot, np.concatenate([truth, (truth[-1] + step)[None]])


def contact_positions(
    trace: Mapping[str, NDArray[Any]],
    contacts: Sequence[Mapping[str, Any]],
    period_s: float,
    robot_radius_m: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Where the robot and the obstacle touched, at each contact's ``time_s``.

    The robot drives straight within a tick, so its centre is interpolated linearly between
    the trace's rows (``final_robot`` ends the last tick): exact. So is the obstacle's within
    any tick but the last; in the last (where a stopping collision falls) the trace has no
    later sample, and the obstacle is put where the contact's ``bearing_rad`` says, at the
    sum of the radii from the robot (centres are that far apart when the surfaces meet),
    or, for a contact without ``bearing_rad``, held at its previous tick's velocity.

    period_s: the control period [s]. robot_radius_m: [m].

    Returns robot (N, 2) [m]; obstacle (N, 2) [m], NaN for static geometry or an id not in
    ``obstacle_ids``; row (N,) the obstacle's index in the trace's M, -1 for those.
    """
    n = len(contacts)
    if n == 0:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    times, robot_xy, truth = _tick_grid(trace, period_s)
    when = np.array([float(c["time_s"]) for c in contacts])
    tick = np.clip(np.searchsorted(times, when, side="right") - 1, 0, len(times) - 2)  # (N,)
    fraction = ((when - times[tick]) / (times[tick + 1] - times[tick]))[:, None]
    robot = robot_xy[tick] + fraction * (robot_xy[tick + 1] - robot_xy[tick])
    ids = list(np.asarray(trace["obstacle_ids"]).tolist())
    row = np.array(
        [ids.index(c["obstacle_id"]) if c.get("obstacle_id") in ids else -1 for c in contacts], dtype=np.int64
    )
    safe_row = np.maximum(row, 0)
    obstacle = truth[tick, safe_row] + fraction * (truth[tick + 1, safe_row] - truth[tick, safe_row])
    bearing = np.array([float(c.get("bearing_rad", np.nan)) for c in contacts])
    by_bearing = (tick == len(times) - 2) & np.isfinite(bearing) & (row >= 0)
    if by_bearing.any():
        heading = np.asarray(trace["robot"])[tick[by_bearing], 2] + bearing[by_bearing]
        reach = robot_radius_m + np.asarray(trace["obstacle_radii"], dtype=float)[row[by_bearing]]
        obstacle[by_bearing] = robot[by_bearing] + reach[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    obstacle[row < 0] = np.nan
    return robot, obstacle, row


def _marker_ticks(
    trace: Mapping[str, NDArray[Any]], period_s: float, marker_interval_s: float
) -> tuple[NDArray[np.int64], float]:
    """The ticks the time marks stand at, (N,), mark k at tick k * every (0, every, ...), and
    their spacing in time, ``every`` ticks [s] (``marker_interval_s`` rounded to whole ticks)."""
    every = max(1, int(round(marker_interval_s / period_s)))
    return np.arange(0, len(trace["time_s"]), every), every * period_s


#: At each time mark the obstacle nearest the robot has its disc labelled with the time too,
#: if its surface is at most this far from the robot's centre then [m]: there the reader
#: asks "where was it when the robot was here"; the labels of every obstacle, or of every
#: near one in a cluster, would bury the paths.
TIME_LABEL_NEAR_M = 2.0


def time_mark_text(time_s: float) -> str:
    """A time mark's label, ``"t=5 s"``: a time with its name and unit, never read as an ``#id``."""
    return f"t={round(time_s, 2):g} s"


def marker_legend_text(trace: Mapping[str, NDArray[Any]], period_s: float, marker_interval_s: float) -> str:
    """What the time marks mean, e.g. ``"t=k s: robot (and nearest obstacle, if within 2 m) then, every 5 s"``."""
    _, spacing = _marker_ticks(trace, period_s, marker_interval_s)
    return f"t=k s: robot (and nearest obstacle, if within {TIME_LABEL_NEAR_M:g} m) then, every {spacing:g} s"


def _robot_mark_offset(ax: Any, at: NDArray[np.float64], id_anchors: NDArray[np.float64]) -> dict[str, Any]:
    """Where the robot's time mark at ``at`` (2,) [m] goes: below right of it, or above left
    when that would cover an ``#id`` label (each hangs about 5-14 pt below its anchor,
    ``id_anchors`` (K, 2) [m], 16 pt wide); the panel's scale [m/pt] from its size as laid out."""
    x0, x1 = ax.get_xlim()
    metres_per_pt = (x1 - x0) / max(1.0, ax.bbox.width / ax.figure.dpi * 72)
    dx, dy = ((id_anchors - at) / metres_per_pt).T if len(id_anchors) else (np.zeros(0), np.zeros(0))
    # The mark spans 3-22 pt right and 3-10 pt below; an id label 8 pt either side of its anchor, 5-14 pt below.
    covers = (dx - 8 < 22) & (dx + 8 > 3) & (dy - 14 < -3) & (dy - 5 > -10)
    if covers.any():
        return {"xytext": (-3, 3), "ha": "right", "va": "bottom"}
    return {"xytext": (3, -3), "ha": "left", "va": "top"}


#: The most obstacles a trajectory plot draws in full: path, ``#id`` label, and discs at the
#: time marks. Beyond it (a crowd of thousands, whose labels and discs would cover
#: the arena and take minutes to draw) those that came nearest the robot are drawn in
#: full and the others' paths only, thinner, as one collection, and the legend says so.
MAX_OBSTACLES_IN_FULL = 64


def obstacles_in_full(trace: Mapping[str, NDArray[Any]], limit: int = MAX_OBSTACLES_IN_FULL) -> NDArray[np.intp]:
    """The trace rows (ascending) of the obstacles a trajectory plot draws in full: every one
    when there are at most ``limit``; else the ``limit`` whose surface came nearest the
    robot's centre at any tick (centre distance minus radius [m]; ties to the earlier row;
    an obstacle never present counts as infinitely far)."""
    truth = np.asarray(trace["true_positions"], dtype=float)  # (T, M, 2)
    m = truth.shape[1]
    if m <= limit:
        return np.arange(m)
    robot = np.asarray(trace["robot"], dtype=float)[:, None, :2]  # (T, 1, 2)
    gap = np.hypot(*(truth - robot).transpose(2, 0, 1)) - np.asarray(trace["obstacle_radii"], dtype=float)  # (T, M)
    nearest = np.min(np.where(np.isfinite(gap), gap, np.inf), axis=0)
    return np.sort(np.argsort(nearest, kind="stable")[:limit])


def _legend_disc(ax: Any, label: str, **style: Any) -> None:
    """A legend entry drawn as a disc (patches would show as rectangles); nothing on the axes."""
    ax.plot([], [], ls="none", marker="o", label=label, **style)


def _draw_world(ax: Any, scenario: Scenario) -> None:
    x0, x1 = scenario.arena.x
    y0, y1 = scenario.arena.y
    ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color=WALL_COLOUR, lw=0.8)
    geometry = scenario.static_geometry
    if geometry is not None:
        for polygon in getattr(geometry, "geoms", [geometry]):
            xs, ys = polygon.exterior.xy
            ax.fill(xs, ys, color=GEOMETRY_FILL_COLOUR, ec=GEOMETRY_EDGE_COLOUR, lw=0.6, zorder=1)
    sx, sy = scenario.robot.start
    gx, gy = scenario.robot.goal
    ax.plot(sx, sy, marker="s", ls="none", mfc="white", mec=ROBOT_COLOUR, ms=7, zorder=5, label="start")
    # Filled, with a solid edge, the star inside: a 0.2 m circle is a few pixels across in a 20 m arena.
    tolerance = f"goal and its tolerance circle ({scenario.goal_tolerance_m:g} m)"
    ax.add_patch(
        Circle(
            (gx, gy),
            scenario.goal_tolerance_m,
            fc=(*to_rgb(GOAL_COLOUR), 0.3),
            ec=GOAL_COLOUR,
            lw=1.6,
            zorder=6,
            gid="goal-tolerance",
        )
    )
    ax.plot(gx, gy, marker="*", ls="none", color="#0b5d1e", ms=6, zorder=7)
    _legend_disc(ax, tolerance, mfc=(*to_rgb(GOAL_COLOUR), 0.3), mec=GOAL_COLOUR, mew=1.6, ms=8)
    ax.set_xlim(x0 - 0.5, x1 + 0.5)
    ax.set_ylim(y0 - 0.5, y1 + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_trajectory(
    ax: Any,
    scenario: Scenario,
    trace: Mapping[str, NDArray[Any]],
    title: str = "",
    marker_interval_s: float = 5.0,
    outcome: str | None = None,
    *,
    contacts: Sequence[Mapping[str, Any]] = (),
    zoom_ax: Any = None,
) -> None:
    """One episode on ``ax``: the robot's path (black) and each obstacle's (a colour of its
    own, :func:`obstacle_colours`, labelled ``#id`` at its first position), start, goal and
    goal tolerance circle. Of more than :data:`MAX_OBSTACLES_IN_FULL` obstacles, only those
    of :func:`obstacles_in_full` get their label and discs; the others' paths are drawn
    thinner, without them, and the legend says how many.

    Time marks every ``marker_interval_s`` [s] (rounded to whole control periods), the first
    at the start: there the robot's footprint (a disc of ``scenario.robot.radius_m``) and the
    obstacles' discs (``obstacle_radii``) are drawn to scale, as at the path's start and end;
    the robot's is labelled ``t=5 s`` (:func:`time_mark_text`), below right of it or, where
    that would cover an ``#id``, above left, and so is the nearest obstacle's disc when its
    surface is within :data:`TIME_LABEL_NEAR_M` of the robot. Close approaches (surface
    distance below d_safe, 2/3 and 1/3 of it) are dots on the robot's path.

    contacts: the episode's ``metrics["contacts"]`` (docs/formats.md); each is marked where
    it happened (:func:`contact_positions`): robot and obstacle discs outlined in red at
    that instant, a ring and the text of :func:`describe_contact`; with ``zoom_ax`` (an
    axes), the first is shown magnified there too (:func:`draw_contact_zoom`), its region
    outlined on ``ax``. Without contacts, an
    ``outcome`` of ``"collision"`` is marked by a cross at the path's end.

    Every artist the legend needs carries its label; :func:`save_trajectory` collects them.
    Test seams: the gids ``"robot-footprint"``, ``"goal-tolerance"``, ``"obstacle-path"``,
    ``"collision-robot"``, ``"collision-obstacle"``, ``"collision-text"``.
    """
    _draw_world(ax, scenario)
    dt = scenario.control_period_s
    robot = trace["robot"]
    truth = trace["true_positions"]  # (T, M, 2)
    radii = np.asarray(trace["obstacle_radii"], dtype=float)
    ids = np.asarray(trace["obstacle_ids"])
    r_robot = scenario.robot.radius_m
    colours = obstacle_colours(truth.shape[1])
    full = obstacles_in_full(trace)
    path = np.vstack([robot[:, :2], trace["final_robot"][None, :2]])
    _draw_paths(ax, path, truth, colours, full)
    for m in full:
        seen = np.flatnonzero(np.isfinite(truth[:, m, 0]))
        if seen.size:
            ax.annotate(
                f"#{ids[m]}",
                truth[seen[0], m],
                xytext=(0, -5),
                textcoords="offset points",
                ha="center",
                va="top",
                fontsize=ID_LABEL_PT,
                fontweight="bold",
                color=colours[m],
                zorder=9,
                gid="obstacle-id",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": colours[m], "lw": 0.5, "alpha": 0.9},
            )
    d_safe = scenario.robot.limits.d_safe
    near = trace["nearest_surface_m"]
    for level, colour, name in zip(
        (d_safe, 2 * d_safe / 3, d_safe / 3), CLOSE_COLOURS[::-1], ("d_safe", "2/3 d_safe", "1/3 d_safe"), strict=True
    ):
        hit = near < level
        if hit.any():
            ax.scatter(
                robot[hit, 0],
                robot[hit, 1],
                s=14,
                color=colour,
                zorder=4,
                lw=0,
                label=f"closer than {name} ({level:.2g} m)",
            )
    ticks, _ = _marker_ticks(trace, dt, marker_interval_s)
    for point in (path[0], *robot[ticks, :2], path[-1]):
        ax.add_patch(Circle(point, r_robot, fc="white", ec=ROBOT_COLOUR, lw=0.6, zorder=7, gid="robot-footprint"))
    _legend_disc(ax, f"robot footprint, r = {r_robot:g} m (to scale)", mfc="white", mec=ROBOT_COLOUR, ms=4)
    # Above the #id boxes, on a pale ground of their own: a time mark hidden behind an id would read as one.
    time_style = {
        "textcoords": "offset points",
        "fontstyle": "italic",
        "zorder": 10,
        "gid": "time-mark",
        "bbox": {"boxstyle": "square,pad=0.05", "fc": "white", "ec": "none", "alpha": 0.75},
    }
    id_anchors = np.array(
        [truth[seen[0], m] for m in full if (seen := np.flatnonzero(np.isfinite(truth[:, m, 0]))).size]
    )
    for i in ticks:
        mark = time_mark_text(float(trace["time_s"][i]))
        place = _robot_mark_offset(ax, robot[i, :2], id_anchors.reshape(-1, 2))
        ax.annotate(mark, robot[i, :2], fontsize=TIME_MARK_PT, color=ROBOT_COLOUR, **place, **time_style)
        for m in full:
            if np.isfinite(truth[i, m, 0]):
                ax.add_patch(Circle(truth[i, m], radii[m], fc=colours[m], ec="none", alpha=0.55, zorder=6))
        gap = np.hypot(*(truth[i, full] - robot[i, :2]).T) - radii[full]  # (len(full),) [m], NaN where absent
        if np.isfinite(gap).any() and np.nanmin(gap) <= TIME_LABEL_NEAR_M:
            nearest = full[int(np.nanargmin(gap))]
            ax.annotate(
                mark,
                truth[i, nearest],
                xytext=(3, 2),
                fontsize=OBSTACLE_TIME_MARK_PT,
                color=OBSTACLE_TIME_MARK_COLOUR,
                **time_style,
            )
    ax.plot(
        [],
        [],
        ls="none",
        marker="$t$",
        color=ROBOT_COLOUR,
        ms=6,
        label=marker_legend_text(trace, dt, marker_interval_s),
    )
    _draw_contacts(ax, scenario, trace, contacts, colours)
    if contacts and zoom_ax is not None:
        draw_contact_zoom(zoom_ax, scenario, trace, contacts[0])
        ax.indicate_inset_zoom(zoom_ax, edgecolor=GEOMETRY_EDGE_COLOUR)
    if outcome == "collision" and not contacts:
        ax.plot(
            *path[-1], marker="X", ls="none", color=COLLISION_COLOUR, ms=7, zorder=9, label="collision (end of path)"
        )
    ax.set_title(title)


def _draw_paths(
    ax: Any,
    path: NDArray[np.float64],
    truth: NDArray[np.float64],
    colours: Sequence[Any],
    full: NDArray[np.intp],
    lw: float = 1.0,
) -> None:
    """The robot's path (T + 1, 2) [m] and each obstacle's (T, M, 2) [m] in its colour: the
    rows ``full`` (:func:`obstacles_in_full`) one line each, the others (if any) thinner,
    in one collection whose legend entry says how many and why."""
    for k, m in enumerate(full):
        ax.plot(
            truth[:, m, 0],
            truth[:, m, 1],
            color=colours[m],
            lw=0.7 * lw,
            alpha=0.85,
            zorder=2,
            gid="obstacle-path",
            label="obstacle paths, #id at the start" if k == 0 else None,
        )
    rest = np.setdiff1d(np.arange(truth.shape[1]), full)
    if rest.size:
        ax.add_collection(
            LineCollection(
                list(truth[:, rest].transpose(1, 0, 2)),
                colors=[colours[m] for m in rest],
                lw=0.4 * lw,
                alpha=0.6,
                zorder=2,
                gid="obstacle-path-rest",
                label=f"paths of the other {rest.size:,} obstacles, thin\n(#id and discs only for the {len(full)} "
                "nearest the robot)",
            )
        )
    # A white casing lifts the robot's path off the obstacles' where they cross it.
    casing = [patheffects.Stroke(linewidth=2.8 * lw, foreground="white"), patheffects.Normal()]
    ax.plot(path[:, 0], path[:, 1], color=ROBOT_COLOUR, lw=1.3 * lw, zorder=3, label="robot path", path_effects=casing)


def _draw_contacts(
    ax: Any,
    scenario: Scenario,
    trace: Mapping[str, NDArray[Any]],
    contacts: Sequence[Mapping[str, Any]],
    colours: Sequence[Any],
    *,
    ring: bool = True,
    text: bool = True,
) -> list[Any]:
    """Each contact where it happened: robot and obstacle discs outlined in red, (with
    ``ring``) a ring around the robot, labelled for the legend, and (with ``text``) the
    contact's text beside it. Returns the artists drawn."""
    r_robot = scenario.robot.radius_m
    radii = np.asarray(trace["obstacle_radii"], dtype=float)
    robot, obstacle, row = contact_positions(trace, contacts, scenario.control_period_s, r_robot)
    touch = contact_points(robot, obstacle, r_robot)
    drawn: list[Any] = []
    for k, contact in enumerate(contacts):
        if row[k] >= 0 and np.isfinite(obstacle[k, 0]):
            drawn.append(
                ax.add_patch(
                    Circle(
                        obstacle[k],
                        radii[row[k]],
                        fc=colours[row[k]],
                        ec=COLLISION_COLOUR,
                        lw=1.2,
                        zorder=9,
                        gid="collision-obstacle",
                    )
                )
            )
        drawn.append(
            ax.add_patch(
                Circle(robot[k], r_robot, fc="white", ec=COLLISION_COLOUR, lw=1.2, zorder=9, gid="collision-robot")
            )
        )
        if ring:
            drawn += ax.plot(
                *robot[k], marker="o", ls="none", mfc="none", mec=COLLISION_COLOUR, mew=1.0, ms=12, zorder=10
            )
        drawn += ax.plot(
            *touch[k],
            marker="X",
            ls="none",
            color=COLLISION_COLOUR,
            mec="white",
            mew=0.4,
            ms=6,
            zorder=11,
            gid="contact-point",
        )
        if text:
            # Towards the arena's middle, so that the text stays inside the panel.
            leftwards = robot[k, 0] > sum(scenario.arena.x) / 2
            drawn.append(
                ax.annotate(
                    describe_contact(contact),
                    robot[k],
                    xytext=(-10 if leftwards else 10, -12 - 10 * k),
                    textcoords="offset points",
                    ha="right" if leftwards else "left",
                    va="top",
                    fontsize=ID_LABEL_PT,
                    fontweight="bold",
                    color=COLLISION_COLOUR,
                    zorder=11,
                    gid="collision-text",
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": COLLISION_COLOUR, "lw": 0.6, "alpha": 0.9},
                    arrowprops={"arrowstyle": "-", "color": COLLISION_COLOUR, "lw": 0.8, "shrinkB": 7},
                )
            )
    if contacts and ring:
        drawn += ax.plot(
            [],
            [],
            ls="none",
            marker="o",
            mfc="none",
            mec=COLLISION_COLOUR,
            mew=1.0,
            ms=7,
            label="collision: where robot and obstacle touched",
        )
        drawn += ax.plot(
            [], [], ls="none", marker="X", color=COLLISION_COLOUR, mec="white", mew=0.4, ms=6, label="contact point"
        )
    return drawn


def contact_points(
    robot: NDArray[np.float64], obstacle: NDArray[np.float64], robot_radius_m: float
) -> NDArray[np.float64]:
    """Where the surfaces touched, (N, 2) [m]: on the robot's rim, ``robot_radius_m`` from its
    centre ``robot`` (N, 2) [m] towards the obstacle's centre ``obstacle`` (N, 2) [m]; the
    robot's centre where the obstacle is unknown (NaN: static geometry) or on it."""
    towards = obstacle - robot
    distance = np.hypot(towards[:, 0], towards[:, 1])
    known = np.isfinite(distance) & (distance > 0)
    points = robot.copy()
    points[known] += robot_radius_m * towards[known] / distance[known, None]
    return points


ZOOM_SPAN_M = 2.0


def draw_contact_zoom(
    ax: Any, scenario: Scenario, trace: Mapping[str, NDArray[Any]], contact: Mapping[str, Any]
) -> None:
    """One contact magnified on ``ax``: ``ZOOM_SPAN_M`` [m] across around the robot's centre
    at the contact's ``time_s``, the paths and both discs at that instant to scale."""
    truth = trace["true_positions"]
    colours = obstacle_colours(truth.shape[1])
    robot, _, _ = contact_positions(trace, [contact], scenario.control_period_s, scenario.robot.radius_m)
    path = np.vstack([trace["robot"][:, :2], trace["final_robot"][None, :2]])
    _draw_paths(ax, path, truth, colours, obstacles_in_full(trace), lw=0.8)
    _draw_contacts(ax, scenario, trace, [contact], colours, ring=False, text=False)
    half = ZOOM_SPAN_M / 2
    ax.set_xlim(robot[0, 0] - half, robot[0, 0] + half)
    ax.set_ylim(robot[0, 1] - half, robot[0, 1] + half)
    ax.set_aspect("equal")
    ax.tick_params(length=2)
    ax.set_title(
        f"{describe_contact(contact)}\n{ZOOM_SPAN_M:g} m x {ZOOM_SPAN_M:g} m, to scale", fontsize=PANEL_TITLE_PT, pad=3
    )
    for line in ax.get_lines():
        line.set_label("_zoom")  # the main panel's legend names them


def _legend_entries(axes: Sequence[Any]) -> tuple[list[Any], list[str]]:
    """The labelled artists of every panel, each label once, in order of appearance."""
    handles, labels = [], []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    return handles, labels


Panel = (
    tuple[str, Mapping[str, NDArray[Any]], str]
    | tuple[str, Mapping[str, NDArray[Any]], str, Sequence[Mapping[str, Any]]]
)


#: A trajectory figure's rows besides the arena panels [in]: the zoom row (when a panel has
#: a contact) and the legend below.
ZOOM_ROW_IN = 1.3
LEGEND_ROW_IN = 0.75
#: The legend's row of a one-panel figure [in]: one column of entries, a column's width being too narrow for two.
LEGEND_ONE_COLUMN_IN = 1.45
#: The arena panels' row [in] besides the arena itself: title, tick labels, axis label.
PANEL_MARGINS_IN = 0.7
#: The zoom row's two-line title and tick labels [in]: what is left of :data:`ZOOM_ROW_IN` is the zoom.
ZOOM_MARGINS_IN = 0.5
#: What a panel's width gives the y tick labels and axis label rather than the arena [in].
PANEL_SIDE_IN = 0.45


def trajectory_size_in(scenario: Scenario, panels: int, contacts: bool) -> tuple[float, float]:
    """The size [in] of a trajectory figure of ``panels`` panels side by side: one column
    (:data:`ONE_COLUMN_IN`) for one panel, two (:data:`TWO_COLUMNS_IN`) for more; the
    height the arena's (as drawn, 0.5 m margins) at the panels' width less
    :data:`PANEL_SIDE_IN`, plus
    :data:`PANEL_MARGINS_IN`, :data:`ZOOM_ROW_IN` when ``contacts`` and the legend's row,
    :data:`LEGEND_ROW_IN` (:data:`LEGEND_ONE_COLUMN_IN` for one panel)."""
    width = ONE_COLUMN_IN if panels == 1 else TWO_COLUMNS_IN
    (x0, x1), (y0, y1) = scenario.arena.x, scenario.arena.y
    aspect = min(1.5, max(0.4, (y1 - y0 + 1.0) / (x1 - x0 + 1.0)))
    height = (
        (width / panels - PANEL_SIDE_IN) * aspect
        + PANEL_MARGINS_IN
        + (ZOOM_ROW_IN if contacts else 0.0)
        + _legend_row_in(panels)
    )
    return width, round(height, 2)


def _legend_row_in(panels: int) -> float:
    return LEGEND_ONE_COLUMN_IN if panels == 1 else LEGEND_ROW_IN


def save_trajectory(path: Path, scenario: Scenario, traces: Sequence[Panel], marker_interval_s: float = 5.0) -> Path:
    """One panel per ``(title, trace, outcome)`` or ``(title, trace, outcome, contacts)``,
    side by side, as the paper's (a)/(b) panels (:func:`draw_trajectory`), at
    :func:`trajectory_size_in`; a panel with contacts has its first magnified below it;
    one legend for all, below, clear of the paths."""
    panels = [(title, trace, outcome, rest[0] if rest else ()) for title, trace, outcome, *rest in traces]
    any_contacts = any(contacts for *_, contacts in panels)
    with paper_style():
        fig = paper_figure(*trajectory_size_in(scenario, len(panels), any_contacts))
        width_in, height_in = fig.get_size_inches()
        arena_row_in = height_in - _legend_row_in(len(panels)) - (ZOOM_ROW_IN if any_contacts else 0.0)
        # The rows' heights less their titles and tick labels: constrained layout shares out
        # what the decorations leave in these ratios.
        arena_in, zoom_in = arena_row_in - PANEL_MARGINS_IN, ZOOM_ROW_IN - ZOOM_MARGINS_IN
        rows = (arena_in, zoom_in) if any_contacts else (arena_in,)
        grid = fig.add_gridspec(len(rows), len(panels), height_ratios=rows)
        axes = []
        for column, (title, trace, outcome, contacts) in enumerate(panels):
            ax = fig.add_subplot(grid[0, column])
            zoom_ax = fig.add_subplot(grid[1, column]) if contacts else None
            draw_trajectory(ax, scenario, trace, title, marker_interval_s, outcome, contacts=contacts, zoom_ax=zoom_ax)
            axes.append(ax)
        handles, labels = _legend_entries(axes)
        fig.legend(handles, labels, loc="outside lower center", ncol=1 if len(panels) == 1 else 3)
        fig.suptitle(scenario.name)
        return save_figure(fig, path)


#: trials.png [in]: two columns wide, for a slot per trial and planner beside the outcome panel.
TRIAL_CHART_SIZE_IN = (TWO_COLUMNS_IN, 2.4)
#: The episode outcomes as trials.png's left panel stacks them: outcome, colour, name.
OUTCOME_SEGMENTS = (
    ("goal", SUCCESS_COLOUR, "success"),
    ("collision", COLLISION_COLOUR, "collision"),
    ("timeout", TIMEOUT_COLOUR, "timeout"),
)


def save_trial_chart(path: Path, results: Mapping[str, Any], labels: Sequence[str]) -> Path:
    """trials.png, :data:`TRIAL_CHART_SIZE_IN`: left, each planner's trials as one bar split
    into successes, collisions and timeouts, the counts written in
    (:func:`draw_outcome_counts`); right, the arrival time [s] per trial, a bar per planner
    in its colour (:data:`PLANNER_COLOURS`), and where a planner did not arrive a red cross
    (collision) or a grey dash (timeout) in its slot, at the foot of the axis."""
    planners = results["planners"]
    n = results["trials"]
    colours = [PLANNER_COLOURS[j % len(PLANNER_COLOURS)] for j in range(len(labels))]
    with paper_style():
        fig = paper_figure(*TRIAL_CHART_SIZE_IN)
        outcomes_ax, arrival_ax = fig.subplots(1, 2, width_ratios=(1.0, 2.6))
        draw_outcome_counts(outcomes_ax, planners, labels)
        width = 0.8 / len(labels)
        trials = np.arange(1, n + 1)
        arrival = {
            label: np.array(
                [e["arrival_time_s"] if e["outcome"] == "goal" else np.nan for e in planners[label]["episodes"]],
                dtype=float,
            )
            for label in labels
        }
        top = max([float(np.nanmax(t)) for t in arrival.values() if np.isfinite(t).any()] + [1.0])
        failure_styles = {
            "collision": {"marker": "X", "color": COLLISION_COLOUR, "ms": 5, "mec": "white", "mew": 0.3},
            "timeout": {"marker": "_", "color": TIMEOUT_COLOUR, "ms": 5, "mew": 1.5},
        }
        for j, (label, colour) in enumerate(zip(labels, colours, strict=True)):
            x = trials - 0.4 + width * (j + 0.5)
            arrived = np.isfinite(arrival[label])
            arrival_ax.bar(x[arrived], arrival[label][arrived], width, color=colour, label=label)
            outcomes = np.array([e["outcome"] for e in planners[label]["episodes"]])
            for outcome, style in failure_styles.items():
                failed = outcomes == outcome
                arrival_ax.plot(x[failed], np.full(failed.sum(), 0.05 * top), ls="none", zorder=4, **style)
        for outcome, style in failure_styles.items():
            arrival_ax.plot([], [], ls="none", label=f"{outcome}: no arrival time", **style)
        arrival_ax.set_ylim(0.0, 1.05 * top)
        arrival_ax.set_xlim(0.5, n + 0.5)
        arrival_ax.set_xlabel("trial (every planner on the same obstacle motion)")
        arrival_ax.set_ylabel("arrival time [s]")
        arrival_ax.set_title("arrival time per trial")
        if n <= 40:
            arrival_ax.set_xticks(trials)
        arrival_ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
        seed = int(results["seed"])
        seeds = f"seeds {seed}-{seed + n - 1}" if n > 1 else f"seed {seed}"
        fig.suptitle(f"{results['scenario']}: {n} paired trials ({seeds})")
        return save_figure(fig, path)


def draw_outcome_counts(ax: Any, planners: Mapping[str, Any], labels: Sequence[str]) -> None:
    """Each planner's trials (``planners[label]["episodes"]``, results.json's) as one
    horizontal bar, first planner on top, of :data:`OUTCOME_SEGMENTS`: successes, collisions,
    timeouts, each segment's count written in it. Test seam: the gids ``"outcome-goal"``,
    ``"outcome-collision"``, ``"outcome-timeout"`` on the segments (widths = counts)."""
    rows = np.arange(len(labels))[::-1]
    left = np.zeros(len(labels))
    for outcome, colour, name in OUTCOME_SEGMENTS:
        counts = np.array([sum(e["outcome"] == outcome for e in planners[label]["episodes"]) for label in labels])
        for bar in ax.barh(rows, counts, 0.6, left=left, color=colour, label=name):
            bar.set_gid(f"outcome-{outcome}")
        for row, start, count in zip(rows, left, counts, strict=True):
            if count:
                ax.text(start + count / 2, row, str(count), ha="center", va="center", color="white", fontweight="bold")
        left += counts
    total = int(left.max()) if len(left) else 0
    ax.set_yticks(rows, list(labels))
    ax.set_xlim(0, max(total, 1))
    ax.set_xlabel("trials")
    ax.set_title("outcomes")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=3, handlelength=1.0, columnspacing=0.8)


def outcome_text(
    outcome: str | None,
    trace: Mapping[str, NDArray[Any]],
    period_s: float,
    contacts: Sequence[Mapping[str, Any]] = (),
) -> str:
    """The outcome as the animation's last frame states it: ``"collision with #3 at 12.4 s"``,
    ``"goal reached (episode ends at 23.1 s)"``, ``"timeout at 120.0 s"``; contacts of an
    episode that went on after them (``stop_on_collision = false``) follow. A collision
    without its contacts says only when the episode ended. "" for None."""
    if outcome is None:
        return ""
    end_s = float(trace["time_s"][-1]) + period_s
    touched = [describe_contact(c) for c in contacts]
    if outcome == "collision" and touched:
        return "; ".join(touched)
    if outcome == "timeout":
        head = f"timeout at {end_s:.1f} s"
    else:
        head = f"{'goal reached' if outcome == 'goal' else outcome} (episode ends at {end_s:.1f} s)"
    return "; ".join([head, *touched])


def episode_frames(
    ax: Any,
    scenario: Scenario,
    trace: Mapping[str, NDArray[Any]],
    *,
    title: str = "",
    contacts: Sequence[Mapping[str, Any]] = (),
    outcome: str | None = None,
    time_axis: NDArray[np.float64] | None = None,
) -> Callable[[int], list[Any]]:
    """Draw what stays put on ``ax`` and return ``draw(i)``, which shows tick i (0..T-1).

    A frame: the robot as its footprint disc (``scenario.robot.radius_m``, to scale) with
    its trail; each obstacle as its disc (``obstacle_radii``) in its colour
    (:func:`obstacle_colours`) labelled ``#id``; each obstacle's predicted track at that
    tick (``predicted_positions[i]``, (M, H, 2)), a dot at its end; the chosen rollout:
    the tick's command held from the tick's state over ``time_axis``
    (:func:`navkit.plugin.rollout.rollout`), the course the planner chose; each contact where it
    happened (:func:`contact_positions`), from the frame of the tick it began in on.

    The last tick's frame also labels the predicted track ends with their ids and states
    the outcome (:func:`outcome_text`; nothing when ``outcome`` is None).

    time_axis: (H,) the planner's rollout time axis [s] (``LocalPlanner.time_axis``); None
    takes H steps of ``scenario.control_period_s``, H from ``predicted_positions``: the
    planner's axis when its step equals the control period (both 0.1 s by default).
    """
    _draw_world(ax, scenario)
    dt = scenario.control_period_s
    robot = trace["robot"]
    command = trace["command"]
    truth = trace["true_positions"]  # (T, M, 2)
    predicted = trace["predicted_positions"]  # (T, M, H, 2)
    ids = np.asarray(trace["obstacle_ids"])
    radii = np.asarray(trace["obstacle_radii"], dtype=float)
    r_robot = scenario.robot.radius_m
    last = len(robot) - 1
    horizon = predicted.shape[2]
    if time_axis is None:
        time_axis = dt * np.arange(1, horizon + 1, dtype=float)
    time_axis = np.asarray(time_axis, dtype=float)
    if horizon and time_axis.shape != (horizon,):
        raise ValueError(f"time_axis has {time_axis.shape[0]} steps, the trace's predictions {horizon}")
    colours = obstacle_colours(truth.shape[1])

    (trail,) = ax.plot([], [], color=ROBOT_COLOUR, lw=1.2, zorder=3, label="robot path")
    (chosen,) = ax.plot(
        [],
        [],
        color=ANIMATION_ROBOT_COLOUR,
        lw=1.6,
        ls="--",
        zorder=6,
        label=f"chosen rollout: the command held {time_axis[-1]:g} s" if time_axis.size else "chosen rollout",
    )
    robot_disc = ax.add_patch(
        Circle((0, 0), r_robot, fc=ANIMATION_ROBOT_COLOUR, ec=ROBOT_COLOUR, lw=0.6, zorder=7, gid="robot-footprint")
    )
    _legend_disc(ax, f"robot, r = {r_robot:g} m (to scale)", mfc=ANIMATION_ROBOT_COLOUR, mec=ROBOT_COLOUR, ms=6)
    tracks = ax.add_collection(LineCollection([], colors=colours, lw=1.0, alpha=0.8, zorder=4))
    ends = ax.scatter(np.zeros(truth.shape[1]), np.zeros(truth.shape[1]), s=10, c=colours, zorder=4, lw=0)
    ax.plot(
        [],
        [],
        color=colours[0] if colours else OBSTACLE_PALETTE[0],
        lw=1.0,
        marker="o",
        ms=3,
        markevery=[-1],
        label=f"predicted obstacle track, dot at +{time_axis[-1]:g} s"
        if time_axis.size
        else "predicted obstacle track",
    )
    discs, names, end_names = [], [], []
    for m, colour in enumerate(colours):
        discs.append(
            ax.add_patch(Circle((0, 0), radii[m], fc=colour, ec=OBSTACLE_EDGE_COLOUR, lw=0.5, zorder=5, gid="obstacle"))
        )
        names.append(
            ax.annotate(
                f"#{ids[m]}",
                (0, 0),
                xytext=(0, 5),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=ANIMATION_ID_PT,
                fontweight="bold",
                color=colour,
                zorder=8,
                bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.7},
            )
        )
        end_names.append(
            ax.annotate(
                f"#{ids[m]} +{time_axis[-1]:g} s" if time_axis.size else f"#{ids[m]}",
                (0, 0),
                xytext=(3, -3),
                textcoords="offset points",
                ha="left",
                va="top",
                fontsize=ANIMATION_TRACK_END_PT,
                fontstyle="italic",
                color=colour,
                zorder=8,
                visible=False,
            )
        )
    _legend_disc(
        ax,
        "obstacles, a colour each, #id",
        mfc=colours[0] if colours else OBSTACLE_PALETTE[0],
        mec=OBSTACLE_EDGE_COLOUR,
        ms=6,
    )
    # The text of a contact is the last frame's verdict, above the arena, where it hides nothing.
    contact_artists = [_draw_contacts(ax, scenario, trace, [c], colours, text=False) for c in contacts]
    contact_ticks = [int(np.searchsorted(trace["time_s"], float(c["time_s"]), side="right")) - 1 for c in contacts]
    # Between the title and the arena, in room the title's pad keeps free: it never hides the action.
    verdict = ax.annotate(
        outcome_text(outcome, trace, dt, contacts),
        (0.5, 1.0),
        xycoords="axes fraction",
        xytext=(0, 4),
        textcoords="offset points",
        ha="center",
        va="bottom",
        fontsize=ANIMATION_VERDICT_PT,
        fontweight="bold",
        zorder=12,
        visible=False,
        color=COLLISION_COLOUR if contacts or outcome == "collision" else ROBOT_COLOUR,
    )
    status = ax.set_title(
        "", fontsize=ANIMATION_TITLE_PT, pad=18
    )  # two lines, title and clock, in every frame: the layout holds still

    def draw(i: int) -> list[Any]:
        trail.set_data(robot[: i + 1, 0], robot[: i + 1, 1])
        robot_disc.center = (robot[i, 0], robot[i, 1])
        if time_axis.size:
            course = rollout(RobotState(*map(float, robot[i])), command[i][None, :], time_axis)[0]
            chosen.set_data(np.r_[robot[i, 0], course[:, 0]], np.r_[robot[i, 1], course[:, 1]])
        tracks.set_segments(list(predicted[i]))
        ends.set_offsets(predicted[i, :, -1, :] if horizon else np.full((truth.shape[1], 2), np.nan))
        final = i == last
        for m, (disc, name, end_name) in enumerate(zip(discs, names, end_names, strict=True)):
            present = bool(np.isfinite(truth[i, m, 0]))
            disc.set_visible(present)
            name.set_visible(present)
            if present:
                disc.center = (truth[i, m, 0], truth[i, m, 1])
                name.xy = (truth[i, m, 0], truth[i, m, 1])
            predicted_end = predicted[i, m, -1] if horizon else np.full(2, np.nan)
            # A track ending on its own disc (a static prediction) is named by the disc's label.
            apart = np.hypot(*(predicted_end - truth[i, m])) > 2 * radii[m] if present else True
            end_name.set_visible(final and bool(np.isfinite(predicted_end[0])) and bool(apart))
            end_name.xy = tuple(predicted_end)
        for artists, tick in zip(contact_artists, contact_ticks, strict=True):
            for artist in artists:
                artist.set_visible(i >= tick)
        status.set_text(f"{title}\nt = {trace['time_s'][i]:.1f} s   v = {robot[i, 3]:.2f} m/s")
        verdict.set_visible(final and bool(verdict.get_text()))
        return [
            trail,
            chosen,
            robot_disc,
            tracks,
            ends,
            status,
            verdict,
            *discs,
            *names,
            *end_names,
            *(a for artists in contact_artists for a in artists),
        ]

    return draw


def save_animation(
    path: Path,
    scenario: Scenario,
    trace: Mapping[str, NDArray[Any]],
    title: str = "",
    frame_every: int = 2,
    fps: int = 10,
    *,
    contacts: Sequence[Mapping[str, Any]] = (),
    outcome: str | None = None,
    time_axis: NDArray[np.float64] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """A GIF of the episode, one frame every ``frame_every`` ticks at ``fps`` frames per
    second, the last tick always among them and held for two seconds (:func:`episode_frames`
    draws each; contacts, outcome and time_axis are its). A legend below the arena.

    progress: called as ``progress(frames_done, frames_total)`` after each frame is drawn,
    frames_done from 1 to frames_total (the held frames counted).
    """
    fig = Figure(figsize=ANIMATION_SIZE_IN, layout="constrained")
    ax = fig.subplots()
    draw = episode_frames(ax, scenario, trace, title=title, contacts=contacts, outcome=outcome, time_axis=time_axis)
    handles, labels = _legend_entries([ax])
    fig.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=ANIMATION_LEGEND_PT, frameon=False)
    last = len(trace["time_s"]) - 1
    draw(last)
    fig.draw_without_rendering()
    fig.set_layout_engine(None)  # laid out once, on the fullest frame: no frame redoes it, none jumps
    frames = list(range(0, last, max(1, frame_every))) + [last] * (1 + 2 * fps)
    animation = FuncAnimation(fig, draw, frames=frames, blit=False, cache_frame_data=False)
    callback = None if progress is None else (lambda done, total: progress(done + 1, total))
    animation.save(str(path), writer=PillowWriter(fps=fps), progress_callback=callback)
    return path


def save_sensitivity(path: Path, document: Mapping[str, Any], summary: Sequence[Mapping[str, Any]]) -> Path:
    """A one-at-a-time sweep in the layout of Hahn 2025's Fig. 5 (summary.png): one panel per
    axis, the mean arrival time [s] (left scale, 95% CI bars) and the collision rate [%]
    (right scale, exact 95% CI band) against the axis's value; each planner in its own
    line style and marker; the base point's values as wide pale lines (no line style of a
    planner). Every panel shares both scales. Values that are not numbers are spaced
    evenly. Size: :func:`sensitivity_size_in`; titles wrapped to the width they have."""
    with paper_style():
        return save_figure(sensitivity_figure(document, summary), path)


def sensitivity_figure(document: Mapping[str, Any], summary: Sequence[Mapping[str, Any]]) -> Figure:
    """summary.png's figure, drawn (:func:`save_sensitivity`); make it inside :func:`paper_style`."""
    axes_names = [a["name"] for a in document["axes"]]
    planners = [p["label"] for p in document["planners"]]
    n = len(axes_names)
    cols = min(n, SENSITIVITY_COLUMNS)
    rows = -(-n // cols)
    fig = paper_figure(*sensitivity_size_in(n))
    _draw_sensitivity(fig, document, summary, axes_names, planners, rows, cols)
    return fig


#: summary.png's panels a row at two columns' width: three of about 2.3 in, room for both scales.
SENSITIVITY_COLUMNS = 3
#: summary.png's height [in]: a row of panels, and the title and legend together.
SENSITIVITY_ROW_IN = 2.1
SENSITIVITY_FRAME_IN = 0.9


def sensitivity_size_in(axes: int) -> tuple[float, float]:
    """summary.png's size [in] for ``axes`` axes: one column (:data:`ONE_COLUMN_IN`) for one
    axis, two (:data:`TWO_COLUMNS_IN`) for more, :data:`SENSITIVITY_COLUMNS` panels a row;
    :data:`SENSITIVITY_ROW_IN` a row plus :data:`SENSITIVITY_FRAME_IN` for title and legend."""
    rows = -(-axes // SENSITIVITY_COLUMNS)
    return (ONE_COLUMN_IN if axes == 1 else TWO_COLUMNS_IN), SENSITIVITY_ROW_IN * rows + SENSITIVITY_FRAME_IN


def _wrapped(text: str, width_in: float, size_pt: float) -> str:
    """``text`` broken at spaces and commas into lines that fit ``width_in`` [in] of
    ``size_pt`` [pt] text (an average character is at most 0.6 of the size wide)."""
    per_line = max(12, int(width_in * 72 / (0.6 * size_pt)))
    return "\n".join(textwrap.wrap(text, per_line, break_on_hyphens=False))


def _draw_sensitivity(
    fig: Figure,
    document: Mapping[str, Any],
    summary: Sequence[Mapping[str, Any]],
    axes_names: Sequence[str],
    planners: Sequence[str],
    rows: int,
    cols: int,
) -> None:
    n = len(axes_names)
    width_in = fig.get_figwidth()
    panels = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    arrival_colour, collision_colour = ARRIVAL_COLOUR, COLLISION_RATE_COLOUR
    styles = PLANNER_LINE_STYLES  # the base's line is BASE_LINE
    scored = [e for e in summary if "collision_rate" in e]
    arrivals = [
        v for e in scored for v in ([e["mean_arrival_time_s"]] + list(e["ci95_arrival_time_s"] or [])) if v is not None
    ]
    collisions = [100 * v for e in scored for v in e["ci95_collision_rate"]]
    arrival_limits = (max(0.0, min(arrivals) * 0.95), max(arrivals) * 1.05) if arrivals else (0.0, 1.0)
    collision_top = max(collisions + [5.0]) * 1.08
    twins = []
    for ax, name in zip(panels, axes_names, strict=False):
        twin = ax.twinx()
        twins.append(twin)
        for j, planner in enumerate(planners):
            entries = [e for e in scored if e["planner"] == planner and e["axis"] == name]
            values = [e["value"] for e in entries]
            numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
            x = np.array(values, dtype=float) if numeric else np.arange(len(values), dtype=float)
            style = styles[j % len(styles)]
            mean = np.array([np.nan if e["mean_arrival_time_s"] is None else e["mean_arrival_time_s"] for e in entries])
            ci = np.array([e["ci95_arrival_time_s"] or [np.nan, np.nan] for e in entries], dtype=float).reshape(-1, 2)
            suffix = f" ({planner})" if len(planners) > 1 else ""
            ax.errorbar(
                x,
                mean,
                yerr=np.abs(ci.T - mean),
                fmt=style,
                color=arrival_colour,
                ms=4,
                lw=1.2,
                capsize=2,
                label=f"arrival time{suffix}",
            )
            rate = np.array([100 * e["collision_rate"] for e in entries])
            band = 100 * np.array([e["ci95_collision_rate"] for e in entries], dtype=float).reshape(-1, 2)
            twin.plot(x, rate, style, color=collision_colour, ms=4, lw=1.2, label=f"collision rate{suffix}")
            twin.fill_between(x, band[:, 0], band[:, 1], color=collision_colour, alpha=0.12, lw=0)
            base = next((e for e in scored if e["planner"] == planner and e["axis"] == "base"), None)
            if base is not None:
                if base["mean_arrival_time_s"] is not None:
                    ax.axhline(base["mean_arrival_time_s"], color=arrival_colour, **BASE_LINE, gid="base-line")
                twin.axhline(100 * base["collision_rate"], color=collision_colour, **BASE_LINE, gid="base-line")
            if not numeric:
                ax.set_xticks(x, [str(v) for v in values], rotation=30)
        ax.set_ylim(*arrival_limits)
        twin.set_ylim(0.0, collision_top)
        paths = next(a["paths"] for a in document["axes"] if a["name"] == name)
        panel_in = width_in / cols - 0.7  # less both scales' labels
        heading = name if paths == [name] else f"{name}\n{_wrapped(', '.join(paths), panel_in, PANEL_TITLE_PT)}"
        ax.set_title(heading, fontsize=PANEL_TITLE_PT)
        ax.set_xlabel("value")
        ax.set_ylabel("mean arrival time [s]", color=arrival_colour)
        twin.set_ylabel("collision rate [%]", color=collision_colour)
    for ax in panels[n:]:
        ax.set_visible(False)
    handles, labels = [], []
    for ax in (panels[0], twins[0]):
        shown_handles, shown_labels = ax.get_legend_handles_labels()
        handles += shown_handles
        labels += shown_labels
    if any(a.get_gid() == "base-line" for ax in (*panels, *twins) for a in ax.get_lines()):
        handles.append(Line2D([], [], color=BASE_LEGEND_COLOUR, **BASE_LINE))
        labels.append("base point's value")
    seeds = f"seeds {document['seed']}-{document['seed'] + document['trials'] - 1}"
    title = f"{document['scenario']}: one axis at a time, {document['trials']} trials per value ({seeds})"
    fig.suptitle(_wrapped(title, width_in - 0.2, STYLE["figure.titlesize"]))
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=2 if width_in < TWO_COLUMNS_IN else 3)
