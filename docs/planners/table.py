"""Print docs/planners.md's comparison tables from navkit compare results.

For each results.json given: per planner, success and collision counts, mean arrival time
over the trials it reached the goal in (and over the trials every planner reached it in,
the paired figure), mean path length over successful trials, mean |d omega / dt| (the
angular-acceleration smoothness, lower is smoother) over all trials, and fallback time.

    python docs/planners/table.py docs/planners/case_ii_200/results.json docs/planners/crowd/*/results.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def table(path: Path) -> str:
    results = json.loads(path.read_text())
    planners = results["planners"]
    names = list(planners)
    trials = results["trials"]
    seeds = [e["seed"] for e in planners[names[0]]["episodes"]]
    all_reached = [i for i in range(trials) if all(planners[n]["episodes"][i]["outcome"] == "goal" for n in names)]
    lines = [
        f"{results['scenario']}: {trials} paired trials, seeds {min(seeds)}-{max(seeds)}; "
        f"every planner reached the goal in {len(all_reached)}",
        "",
        "| planner | success | collisions | timeouts | mean arrival [s] | paired arrival [s] | path length [m] | "
        "mean abs angular acceleration [rad/s^2] | time without admissible [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in names:
        episodes = planners[name]["episodes"]
        goal = [e for e in episodes if e["outcome"] == "goal"]
        collided = sum(e["outcome"] == "collision" for e in episodes)
        timeouts = sum(e["outcome"] == "timeout" for e in episodes)
        arrival = np.mean([e["arrival_time_s"] for e in goal]) if goal else float("nan")
        paired = np.mean([episodes[i]["arrival_time_s"] for i in all_reached]) if all_reached else float("nan")
        path_length = np.mean([e["path_length_m"] for e in goal]) if goal else float("nan")
        smooth = np.mean([e["mean_abs_angular_acceleration"] for e in episodes])
        no_admissible = np.mean([e["time_no_admissible_s"] for e in episodes])
        arrival, paired, path_length = (f"{x:.2f}" if np.isfinite(x) else "-" for x in (arrival, paired, path_length))
        lines.append(
            f"| `{name}` | {len(goal)}/{trials} ({100 * len(goal) / trials:.1f} %) | "
            f"{collided} ({100 * collided / trials:.1f} %) | {timeouts} "
            f"| {arrival} | {paired} | {path_length} | {smooth:.3f} | {no_admissible:.2f} |"
        )
    return "\n".join(lines)


def main() -> None:
    for arg in sys.argv[1:]:
        print(table(Path(arg)))
        print()


if __name__ == "__main__":
    main()
