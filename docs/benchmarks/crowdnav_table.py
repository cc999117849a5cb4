"""The CrowdNav-style table of docs/benchmarks/crowdnav.md, from a navkit compare folder.

usage: python docs/benchmarks/crowdnav_table.py docs/benchmarks/crowdnav_invisible
       python docs/benchmarks/crowdnav_table.py docs/benchmarks/crowd_sfm_24_baselines --without-crowdnav

Per planner: success, collision and timeout rates (collision with its Clopper-Pearson 95%
interval), the mean time to goal over successful trials (with its bootstrap interval), the
mean discomfort frequency, the mean times in the intimate and personal zones, and the
collisions by who closed them (robot on person, person on robot), then CrowdNav's
published rows (Chen et al. 2019, Table 1, the robot invisible to the humans).
"""

import json
import sys
from pathlib import Path

#: (label, success, collision, time to goal [s] or None), as Chen et al. 2019 report them.
PUBLISHED = [("CrowdNav ORCA (holonomic)", 0.43, 0.57, 10.86), ("CrowdNav SARL (holonomic)", 1.00, 0.00, None)]


def interval(bounds, digits):
    return "n < 10" if bounds is None else f"[{bounds[0]:.{digits}f}, {bounds[1]:.{digits}f}]"


def main(folder: Path, with_crowdnav: bool = True) -> None:
    results = json.loads((folder / "results.json").read_text())
    trials = results["trials"]
    print(
        "| planner | trials | success | collision (95% CI) | timeout | time to goal [s] (95% CI) "
        "| discomfort frequency | intimate zone [s] | personal zone [s] | robot on person | person on robot |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, planner in results["planners"].items():
        s, episodes = planner["summary"], planner["episodes"]
        on_person = sum(e["collisions_robot_on_person"] for e in episodes)
        on_robot = sum(e["collisions_person_on_robot"] for e in episodes)
        arrival = "-" if s["mean_arrival_time_s"] is None else f"{s['mean_arrival_time_s']:.2f}"
        print(
            f"| {label} | {trials} | {s['success_rate']:.3f} | {s['collision_rate']:.3f} "
            f"{interval(s['ci95_collision_rate'], 3)} | {s['timeout_rate']:.3f} | {arrival} "
            f"{interval(s['ci95_arrival_time_s'], 2)} | {s['mean_discomfort_frequency']:.3f} | "
            f"{s['mean_time_intimate_s']:.2f} | {s['mean_time_personal_s']:.2f} | {on_person} | {on_robot} |"
        )
    for label, success, collision, time_s in PUBLISHED if with_crowdnav else ():
        shown = "-" if time_s is None else f"{time_s:.2f}"
        print(f"| {label} | 500 | {success:.2f} | {collision:.2f} | - | {shown} | - | - | - | - | - |")


if __name__ == "__main__":
    main(Path(sys.argv[1]), with_crowdnav="--without-crowdnav" not in sys.argv[2:])
