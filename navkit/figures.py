"""Figures: trajectory plots in the style of Hahn 2025's Fig. 7, 8 and 10, the per-trial
comparison chart, and an episode animation (GIF).

Every function draws with matplotlib's object API on a figure it creates and saves; none
touches pyplot's global state, so they work under any backend.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from numpy.typing import NDArray

from navkit.scenario import Scenario

ROBOT_COLOUR = "black"
OBSTACLE_COLOUR = "0.55"
CLOSE_COLOURS = ("#d62728", "#ff7f0e", "#e8c500")  # < d_safe/3, < 2 d_safe/3, < d_safe


def _draw_world(ax: Any, scenario: Scenario) -> None:
    x0, x1 = scenario.arena.x
    y0, y1 = scenario.arena.y
    ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.3", lw=0.8)
    geometry = scenario.static_geometry
    if geometry is not None:
        for polygon in getattr(geometry, "geoms", [geometry]):
            xs, ys = polygon.exterior.xy
            ax.fill(xs, ys, color="0.8", ec="0.4", lw=0.6, zorder=1)
    sx, sy = scenario.robot.start
    gx, gy = scenario.robot.goal
    ax.plot(sx, sy, marker="s", color="tab:blue", ms=8, zorder=5, label="start")
    ax.plot(gx, gy, marker="*", color="tab:green", ms=14, zorder=5, label="goal")
    ax.add_patch(Circle((gx, gy), scenario.goal_tolerance_m, fill=False, ec="tab:green", lw=0.8, ls="--"))
    ax.set_xlim(x0 - 0.5, x1 + 0.5)
    ax.set_ylim(y0 - 0.5, y1 + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_trajectory(ax: Any, scenario: Scenario, trace: Mapping[str, NDArray[Any]], title: str = "", marker_interval_s: float = 5.0, outcome: str | None = None) -> None:
    """Robot (black) and obstacle (grey) traces with numbered markers every
    ``marker_interval_s`` (the same number marks where each was at that instant), close
    approaches (surface distance below d_safe) highlighted, start and goal marked."""
    _draw_world(ax, scenario)
    time_s = trace["time_s"]
    robot = trace["robot"]
    truth = trace["true_positions"]  # (T, M, 2)
    dt = scenario.control_period_s
    path = np.vstack([robot[:, :2], trace["final_robot"][None, :2]])
    for m in range(truth.shape[1]):
        ax.plot(truth[:, m, 0], truth[:, m, 1], color=OBSTACLE_COLOUR, lw=0.8, zorder=2)
    ax.plot(path[:, 0], path[:, 1], color=ROBOT_COLOUR, lw=1.5, zorder=3, label="robot")
    d_safe = scenario.robot.limits.d_safe
    near = trace["nearest_surface_m"]
    for level, colour in zip((d_safe, 2 * d_safe / 3, d_safe / 3), CLOSE_COLOURS[::-1]):
        hit = near < level
        if hit.any():
            ax.scatter(robot[hit, 0], robot[hit, 1], s=30, color=colour, zorder=4, lw=0)
    every = max(1, int(round(marker_interval_s / dt)))
    for number, i in enumerate(range(0, len(time_s), every), start=1):
        ax.annotate(str(number), robot[i, :2], fontsize=7, ha="center", va="center", zorder=6,
                    bbox={"boxstyle": "circle,pad=0.15", "fc": "white", "ec": ROBOT_COLOUR, "lw": 0.6})
        for m in range(truth.shape[1]):
            if np.isfinite(truth[i, m, 0]):
                ax.annotate(str(number), truth[i, m], fontsize=6, ha="center", va="center", zorder=6, color="0.3",
                            bbox={"boxstyle": "circle,pad=0.12", "fc": "white", "ec": OBSTACLE_COLOUR, "lw": 0.5})
    if outcome == "collision":
        ax.plot(*path[-1], marker="X", color="#d62728", ms=12, zorder=7, label="collision")
    ax.set_title(title, fontsize=10)


def save_trajectory(path: Path, scenario: Scenario, traces: Sequence[tuple[str, Mapping[str, NDArray[Any]], str]], marker_interval_s: float = 5.0) -> Path:
    """One panel per (title, trace, outcome), side by side, as the paper's (a)/(b) panels."""
    fig = Figure(figsize=(5.2 * len(traces), 5.4), layout="constrained")
    axes = fig.subplots(1, len(traces), squeeze=False)[0]
    for ax, (title, trace, outcome) in zip(axes, traces):
        draw_trajectory(ax, scenario, trace, title, marker_interval_s, outcome)
    axes[0].legend(loc="upper left", fontsize=7)
    fig.suptitle(f"{scenario.name}: numbered markers every {marker_interval_s:g} s; coloured dots: closer than d_safe = {scenario.robot.limits.d_safe:.3g} m", fontsize=9)
    fig.savefig(path, dpi=130)
    return path


def save_trial_chart(path: Path, results: Mapping[str, Any], labels: Sequence[str]) -> Path:
    """Arrival time per trial for each planner (bars), collisions and timeouts marked."""
    planners = results["planners"]
    n = results["trials"]
    fig = Figure(figsize=(max(6.0, 0.35 * n * len(labels) + 2), 4.0), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / len(labels)
    trials = np.arange(1, n + 1)
    top = max([e["arrival_time_s"] or 0 for label in labels for e in planners[label]["episodes"]] + [1.0])
    for j, label in enumerate(labels):
        episodes = planners[label]["episodes"]
        x = trials - 0.4 + width * (j + 0.5)
        times = np.array([e["arrival_time_s"] if e["outcome"] == "goal" else np.nan for e in episodes], dtype=float)
        bars = ax.bar(x, np.nan_to_num(times), width, label=label)
        colour = bars.patches[0].get_facecolor() if bars.patches else None
        failed = [i for i, e in enumerate(episodes) if e["outcome"] != "goal"]
        for i in failed:
            ax.text(x[i], top * 0.03, "C" if episodes[i]["outcome"] == "collision" else "T", ha="center", va="bottom",
                    fontsize=8, fontweight="bold", color=colour)
    ax.set_xlabel("trial")
    ax.set_ylabel("arrival time [s]")
    ax.set_title(f"{results['scenario']}: arrival time per paired trial (C = collision, T = timeout)", fontsize=10)
    if n <= 40:
        ax.set_xticks(trials)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=130)
    return path


def save_animation(path: Path, scenario: Scenario, trace: Mapping[str, NDArray[Any]], title: str = "", frame_every: int = 2, fps: int = 10) -> Path:
    """A GIF of the episode: robot and obstacles as discs, the robot's trail, and the
    predicted obstacle positions at the rollout's end."""
    fig = Figure(figsize=(5.5, 5.5), layout="constrained")
    ax = fig.subplots()
    _draw_world(ax, scenario)
    robot = trace["robot"]
    truth = trace["true_positions"]
    predicted = trace["predicted_positions"]
    r_robot = scenario.robot.radius_m
    group_radius = trace["obstacle_radii"]
    trail, = ax.plot([], [], color=ROBOT_COLOUR, lw=1.2)
    robot_disc = Circle((0, 0), r_robot, color="tab:blue", zorder=5)
    ax.add_patch(robot_disc)
    discs = [Circle((0, 0), r, color="tab:red", alpha=0.8, zorder=4) for r in group_radius]
    for disc in discs:
        ax.add_patch(disc)
    ghosts = ax.scatter([], [], s=12, color="tab:red", alpha=0.35, zorder=3)
    label = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=8)
    ax.set_title(title, fontsize=10)
    frames = range(0, len(robot), frame_every)

    def draw(i: int) -> list[Any]:
        trail.set_data(robot[: i + 1, 0], robot[: i + 1, 1])
        robot_disc.center = (robot[i, 0], robot[i, 1])
        for m, disc in enumerate(discs):
            present = np.isfinite(truth[i, m, 0])
            disc.set_visible(bool(present))
            if present:
                disc.center = (truth[i, m, 0], truth[i, m, 1])
        ends = predicted[i, :, -1, :]
        ghosts.set_offsets(ends[np.isfinite(ends[:, 0])] if np.isfinite(ends).any() else np.zeros((0, 2)))
        label.set_text(f"t = {trace['time_s'][i]:.1f} s   v = {robot[i, 3]:.2f} m/s")
        return [trail, robot_disc, ghosts, label, *discs]

    animation = FuncAnimation(fig, draw, frames=frames, blit=False)
    animation.save(str(path), writer=PillowWriter(fps=fps))
    return path



def save_sensitivity(path: Path, document: Mapping[str, Any], summary: Sequence[Mapping[str, Any]]) -> Path:
    """A one-at-a-time sweep in the layout of Hahn 2025's Fig. 5: one panel per axis, the
    mean arrival time [s] (left scale, 95% CI bars) and the collision rate [%] (right
    scale, exact 95% CI band) against the axis's value; the base point as dashed lines.
    Every panel shares both scales. Values that are not numbers are spaced evenly."""
    axes_names = [a["name"] for a in document["axes"]]
    planners = [p["label"] for p in document["planners"]]
    n = len(axes_names)
    cols = min(n, 5)
    rows = -(-n // cols)
    fig = Figure(figsize=(3.2 * cols + 0.6, 2.9 * rows + 0.5), layout="constrained")
    panels = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    arrival_colour, collision_colour = "tab:blue", "tab:red"
    styles = ["-o", "--s", ":^", "-.D"]
    scored = [e for e in summary if "collision_rate" in e]
    arrivals = [v for e in scored for v in ([e["mean_arrival_time_s"]] + list(e["ci95_arrival_time_s"] or [])) if v is not None]
    collisions = [100 * v for e in scored for v in e["ci95_collision_rate"]]
    arrival_limits = (max(0.0, min(arrivals) * 0.95), max(arrivals) * 1.05) if arrivals else (0.0, 1.0)
    collision_top = max(collisions + [5.0]) * 1.08
    twins = []
    for ax, name in zip(panels, axes_names):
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
            ax.errorbar(x, mean, yerr=np.abs(ci.T - mean), fmt=style, color=arrival_colour, ms=4, lw=1.2, capsize=2,
                        label=f"arrival time{suffix}")
            rate = np.array([100 * e["collision_rate"] for e in entries])
            band = 100 * np.array([e["ci95_collision_rate"] for e in entries], dtype=float).reshape(-1, 2)
            twin.plot(x, rate, style, color=collision_colour, ms=4, lw=1.2, label=f"collision rate{suffix}")
            twin.fill_between(x, band[:, 0], band[:, 1], color=collision_colour, alpha=0.12, lw=0)
            base = next((e for e in scored if e["planner"] == planner and e["axis"] == "base"), None)
            if base is not None:
                if base["mean_arrival_time_s"] is not None:
                    ax.axhline(base["mean_arrival_time_s"], color=arrival_colour, ls=(0, (4, 3)), lw=0.8, alpha=0.7)
                twin.axhline(100 * base["collision_rate"], color=collision_colour, ls=(0, (4, 3)), lw=0.8, alpha=0.7)
            if not numeric:
                ax.set_xticks(x, [str(v) for v in values], rotation=30, fontsize=7)
        ax.set_ylim(*arrival_limits)
        twin.set_ylim(0.0, collision_top)
        paths = next(a["paths"] for a in document["axes"] if a["name"] == name)
        ax.set_title(name if paths == [name] else f"{name}\n{', '.join(paths)}", fontsize=9)
        ax.set_xlabel("value", fontsize=8)
        ax.set_ylabel("mean arrival time [s]", color=arrival_colour, fontsize=8)
        twin.set_ylabel("collision rate [%]", color=collision_colour, fontsize=8)
        ax.tick_params(labelsize=7)
        twin.tick_params(labelsize=7)
    for ax in panels[n:]:
        ax.set_visible(False)
    handles, labels = [], []
    for ax in (panels[0], twins[0]):
        h, l = ax.get_legend_handles_labels()
        handles += h
        labels += l
    seeds = f"seeds {document['seed']}-{document['seed'] + document['trials'] - 1}"
    base_note = "; dashed: the base" if document.get("include_base") else ""
    fig.suptitle(f"{document['scenario']}: one axis at a time, {document['trials']} trials per value ({seeds}){base_note}", fontsize=10)
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(handles)), fontsize=8, frameon=False)
    fig.savefig(path, dpi=130)
    return path
