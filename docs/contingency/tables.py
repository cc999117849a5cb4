"""The tables and the frontier figure of docs/contingency.md, from the runs of run.sh.

    python docs/contingency/tables.py [--runs DIR] [--tuning DIR]

reads each comparison's results.json under DIR (default docs/contingency) and the tuning
sweep's summary.json (default docs/contingency/tune_case_ii, where run.sh copies it), prints the page's tables in
Markdown, and writes docs/contingency/frontier.png: collisions against mean arrival / T*,
every preset a point, on the tuning seeds (with the tuning sweep's points, and the sweep's
corner again, labelled) and on the report seeds. Every figure is derived from the stored episodes:
a collision is an episode that ended in one, its fault the class of its first contact (docs/formats.md).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from navkit.experiments.statistics import wilson_interval

HERE = Path(__file__).resolve().parent
NEW = "enhanced_contingency"
CHOSEN = "h 0.5, r 1"  # the sweep point the preset ships (docs/contingency.md, "Tuning")


def mean_ci(values: list[float]) -> tuple[float, float, float] | None:
    """Mean and Student's t 95 % interval (None for no value; the interval NaN for one)."""
    from scipy import stats

    if not values:
        return None
    if len(values) == 1:
        return float(values[0]), math.nan, math.nan
    a = np.asarray(values, dtype=float)
    half = float(stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a)))
    return float(a.mean()), float(a.mean()) - half, float(a.mean()) + half


def straight_line_m(results: dict) -> float:
    """The start-to-goal distance [m] of the comparison's scenario."""
    import navkit
    from navkit.sim.scenario import load_scenario

    scenario = load_scenario(results["scenario_source"], navkit.load_plugins().registry)
    (x0, y0), (x1, y1) = scenario.robot.start, scenario.robot.goal
    return math.hypot(x1 - x0, y1 - y0)


def planner_rows(results: dict, base: str = "conventional") -> list[dict]:
    """One row per planner: counts, rates and means over the episodes of results.json."""
    t_star = results["t_star_s"]
    straight = straight_line_m(results)
    planners = results["planners"]
    base_episodes = planners[base]["episodes"] if base in planners else None
    rows = []
    for label, p in planners.items():
        episodes = p["episodes"]
        n = len(episodes)
        collided = [e for e in episodes if e["outcome"] == "collision"]
        first = [e["contacts"][0]["fault"] for e in collided]
        arrived = [e for e in episodes if e["outcome"] == "goal"]
        ratio = None
        if base_episodes is not None and label != base:
            pairs = [
                b["arrival_time_s"] / a["arrival_time_s"]
                for a, b in zip(base_episodes, episodes, strict=True)
                if a["outcome"] == "goal" and b["outcome"] == "goal"
            ]
            ratio = mean_ci(pairs)
        rows.append(
            {
                "planner": label,
                "trials": n,
                "collisions": len(collided),
                "ci": tuple(wilson_interval(len(collided), n)),
                "at_fault": first.count("at_fault"),
                "at_rest": first.count("at_rest"),
                "not_closing": first.count("not_closing"),
                "under_fallback": sum(bool(e["contacts"][0].get("fallback")) for e in collided),
                "timeouts": sum(e["outcome"] == "timeout" for e in episodes),
                "arrival_over_t_star": mean_ci([e["arrival_time_s"] / t_star for e in arrived]),
                "path_over_straight": mean_ci([e["path_length_m"] / straight for e in arrived]),
                "longest_path_over_straight": max((e["path_length_m"] / straight for e in arrived), default=None),
                "paths_over_1_3": sum(e["path_length_m"] / straight > 1.3 for e in arrived),
                "ratio": ratio,
                "no_admissible_s": float(np.mean([e["time_no_admissible_s"] for e in episodes])),
                "stationary_admissible_s": float(np.mean([e["time_stationary_admissible_s"] for e in episodes])),
            }
        )
    return rows


def _interval(ci: tuple[float, float, float] | None, digits: int = 3) -> str:
    if ci is None:
        return "-"
    mean, low, high = ci
    if math.isnan(low):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ({low:.{digits}f} to {high:.{digits}f})"


def table(rows: list[dict], paths: bool = False) -> str:
    """A Markdown table of ``planner_rows``."""
    head = [
        "planner",
        "collisions (95 % CI)",
        "at fault",
        "rammed at rest",
        "not closing",
        "under a fallback",
        "timeouts",
        "mean arrival / T* (95 % CI)",
        "paired ratio to conventional (95 % CI)",
    ]
    if paths:
        head += ["path / straight line (mean, longest)", "paths over 1.3 x"]
    head += ["nothing admissible [s]", "at rest by choice [s]"]
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    for r in rows:
        low, high = r["ci"]
        cells = [
            f"`{r['planner']}`",
            f"{r['collisions']}/{r['trials']} ({100 * low:.1f} to {100 * high:.1f} %)",
            str(r["at_fault"]),
            str(r["at_rest"]),
            str(r["not_closing"]),
            str(r["under_fallback"]),
            str(r["timeouts"]),
            _interval(r["arrival_over_t_star"]),
            _interval(r["ratio"]),
        ]
        if paths:
            longest = r["longest_path_over_straight"]
            cells.append("-" if longest is None else f"{r['path_over_straight'][0]:.3f}, {longest:.3f}")
            cells.append(str(r["paths_over_1_3"]))
        cells += [f"{r['no_admissible_s']:.2f}", f"{r['stationary_admissible_s']:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def scripted_table(runs: dict) -> str:
    """One row per single-trial scenario: each planner's arrival / T*, or its collision's class."""
    planners = list(next(iter(runs.values()))["planners"])
    lines = [
        "| scenario | T* [s] | " + " | ".join(f"`{p}`" for p in planners) + " |",
        "| --- | --- | " + " | ".join("---" for _ in planners) + " |",
    ]
    for name, results in runs.items():
        cells = []
        for label in planners:
            (episode,) = results["planners"][label]["episodes"]
            if episode["outcome"] == "goal":
                cells.append(f"{episode['arrival_time_s'] / results['t_star_s']:.3f}")
            elif episode["outcome"] == "collision":
                cells.append(f"collision ({episode['contacts'][0]['fault'].replace('_', ' ')})")
            else:
                cells.append(episode["outcome"])
        lines.append(f"| `{name}` | {results['t_star_s']:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def tuning_table(sweep: dict) -> str:
    """A Markdown table of the tuning sweep's points (its summary.json)."""
    head = [
        "heading weight",
        "reachable_for_s [s]",
        "collisions (95 % CI)",
        "at fault",
        "rammed at rest",
        "mean arrival / T* (95 % CI)",
    ]
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    for g in sweep["groups"]:
        heading, reach = g["axis_values"].values()
        low, high = g["ci95_collision_rate_wilson"]
        ratio = g["mean_arrival_over_t_star"]
        r_low, r_high = g["ci95_arrival_over_t_star"]
        mark = "**" if f"h {heading:g}, r {reach:g}" == CHOSEN else ""
        lines.append(
            "| "
            + " | ".join(
                [
                    f"{mark}{heading:g}{mark}",
                    f"{mark}{reach:g}{mark}",
                    f"{g['collisions']}/{g['episodes']} ({100 * low:.1f} to {100 * high:.1f} %)",
                    str(g["collisions_at_fault"]),
                    str(g["collisions_at_rest"]),
                    f"{ratio:.3f} ({r_low:.3f} to {r_high:.3f})",
                ]
            )
            + " |"
        )
    return "\n".join(lines)


def frontier(report: dict, tuning_presets: dict | None, sweep: dict | None, out: Path) -> None:
    """Collision rate against mean arrival / T*: each preset a point on the report seeds
    (right) and the tuning seeds (left, with the tuning sweep's points). Points with equal
    figures share one label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, axes = plt.subplots(2, 2, figsize=(15, 11), constrained_layout=True)
    panels = [
        (axes[0, 0], tuning_presets, sweep, "tuning seeds 300-699 (400 trials)", None),
        (axes[0, 1], tuning_presets, sweep, "the same, the corner, the sweep labelled", ((1.14, 1.27), (0.0, 6.0))),
        (axes[1, 0], report, None, "report seeds 2000-2299 (300 trials)", None),
        (axes[1, 1], report, None, "the same, the corner", ((1.02, 1.27), (0.0, 9.0))),
    ]
    for ax, results, points, title, zoom in panels:
        ax.add_patch(
            Rectangle((1.0, 0.0), 0.25, 1.0, color="tab:green", alpha=0.15, lw=0, label="goal: at most 1 % and 1.25 T*")
        )
        right, top = 1.25, 1.0
        if points is not None:
            xs, ys, labels = [], [], []
            for g in points["groups"]:
                if g.get("mean_arrival_over_t_star") is None:
                    continue
                xs.append(g["mean_arrival_over_t_star"])
                ys.append(100 * g["collision_rate"])
                values = list(g["axis_values"].values())
                labels.append(f"h {values[0]:g}, r {values[1]:g}")
            right = max(right, *xs)
            ax.plot(
                xs,
                ys,
                "s",
                color="tab:orange",
                ms=6,
                alpha=0.85,
                zorder=2,
                label=f"{NEW} sweep: heading weight h, reachable_for_s r [s]",
            )
            for i, (x, y, label) in enumerate(zip(xs, ys, labels, strict=True) if zoom is not None else ()):
                left = i % 2 == 1
                ax.annotate(
                    label,
                    (x, y),
                    textcoords="offset points",
                    xytext=(-6, 5) if left else (6, -4),
                    ha="right" if left else "left",
                    fontsize=7,
                    color="tab:orange",
                )
            for x, y, label in zip(xs, ys, labels, strict=True):
                if label == CHOSEN:
                    ax.plot(x, y, "o", ms=14, mfc="none", mec="tab:red", zorder=3, label=f"chosen: {CHOSEN}")
            top = max(ys)
        if results is not None:
            shared: dict[tuple, list[dict]] = {}
            for r in planner_rows(results):
                if r["arrival_over_t_star"] is not None:
                    key = (round(r["arrival_over_t_star"][0], 6), r["collisions"])
                    shared.setdefault(key, []).append(r)
            top = max(100 * r["ci"][1] for rows in shared.values() for r in rows)
            for i, ((x, _), rows) in enumerate(sorted(shared.items())):
                r = rows[0]
                right = max(right, x)
                y = 100 * r["collisions"] / r["trials"]
                low, high = (100 * v for v in r["ci"])
                new = any("contingency" in row["planner"] for row in rows)
                colour = (
                    "tab:red" if any(row["planner"] == NEW for row in rows) else "tab:purple" if new else "tab:blue"
                )
                ax.errorbar(
                    x,
                    y,
                    yerr=[[max(0.0, y - low)], [max(0.0, high - y)]],
                    fmt="*" if new else "o",
                    ms=14 if new else 7,
                    color=colour,
                    ecolor="0.75",
                    capsize=3,
                    zorder=3,
                )
                name = " = ".join(row["planner"] for row in rows)
                ax.annotate(
                    f"{name} ({r['at_fault']} at fault)",
                    (x, y),
                    textcoords="offset points",
                    xytext=(8, 3) if i % 2 == 0 else (8, -11),
                    fontsize=8,
                )
        ax.set_xlabel("mean arrival / T* (trials that arrive)")
        ax.set_ylabel("collisions [% of trials], 95 % Wilson interval")
        ax.set_title(title)
        ax.set_xlim(0.99, right + 0.3 * (right - 0.99))
        ax.set_ylim(0, 1.3 * max(top, 1.0))
        if zoom is not None:
            ax.set_xlim(*zoom[0])
            ax.set_ylim(*zoom[1])
        ax.grid(alpha=0.3)
        if zoom is None:
            ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(
        "Case II: collisions against arrival time; every preset a point, the contingency-aware ones stars "
        "(enhanced_contingency red)"
    )
    fig.savefig(out, dpi=110)
    plt.close(fig)


def merged(report: dict, name: str, *others: str) -> dict | None:
    """The comparison ``name`` with the planners of ``others`` (same scenario and seeds) that
    it lacks: one panel of the frontier."""
    if name not in report:
        return None
    results = dict(report[name], planners=dict(report[name]["planners"]))
    for other in others:
        if other in report:
            assert (report[other]["scenario"], report[other]["seed"], report[other]["trials"]) == (
                results["scenario"],
                results["seed"],
                results["trials"],
            ), f"{other} is not {name}'s seeds"
            for label, planner in report[other]["planners"].items():
                results["planners"].setdefault(label, planner)
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=HERE)
    parser.add_argument("--tuning", type=Path, default=HERE / "tune_case_ii")
    args = parser.parse_args()
    report = {}
    for folder in sorted(p.parent for p in args.runs.glob("*/results.json")):
        report[folder.name] = json.loads((folder / "results.json").read_text())
    scripted = {name: results for name, results in report.items() if results["trials"] == 1}
    if scripted:
        print("\n### the scripted scenarios: one trial each, arrival / T* or the collision's fault class\n")
        print(scripted_table(scripted))
    for name, results in report.items():
        if name in scripted:
            continue
        reactive = name.startswith("crowd_sfm")
        print(
            f"\n### {name}: {results['scenario']}, seeds {results['seed']}-{results['seed'] + results['trials'] - 1}, "
            f"T* = {results['t_star_s']:.2f} s\n"
        )
        print(table(planner_rows(results), paths=reactive))
    sweep = None
    summary = args.tuning / "summary.json"
    if summary.exists():
        sweep = json.loads(summary.read_text())
        print("\n### tuning sweep: Case II seeds 300-699\n")
        print(tuning_table(sweep))
    frontier(
        merged(report, "case_ii", "case_ii_mppi"),
        merged(report, "case_ii_tuning", "case_ii_mppi_tuning"),
        sweep,
        HERE / "frontier.png",
    )
    print(f"\nwrote {HERE / 'frontier.png'}")


if __name__ == "__main__":
    main()
