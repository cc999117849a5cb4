"""Print the comparison tables of docs/reproduction.md from the results.json files of
`reproduce.sh`: one row per planner (collisions with their exact 95 % interval, timeouts,
mean arrival over successful trials, time stationary and with nothing admissible), and
each planner's paired arrival ratio to the first planner of the file.

    python docs/reproduction/tables.py docs/reproduction/case_ii_200/results.json ...
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def rows(path: Path) -> list[str]:
    results = json.loads(path.read_text())
    n = results["trials"]
    planners = results["planners"]
    first = next(iter(planners))
    out = []
    for label, p in planners.items():
        s = p["summary"]
        lo, hi = s["ci95_collision_rate"]
        arrival = "-" if s["mean_arrival_time_s"] is None else f"{s['mean_arrival_time_s']:.1f}"
        paired = results["paired"].get(f"{first}/{label}")
        if paired and paired["arrival_time_ratio"] is not None:
            ci = paired["ci95_arrival_time_ratio"]
            ratio = f"{paired['arrival_time_ratio']:.3f}" + (
                f" ({ci[0]:.3f}-{ci[1]:.3f}), {paired['both_succeeded']} trials" if ci else ""
            )
        else:
            ratio = "-"
        timeouts = round(s["timeout_rate"] * n)
        out.append(
            f"| {results['scenario']} | {label} | {s['collisions']} / {n} = {100 * s['collisions'] / n:.1f} % "
            f"({100 * lo:.1f}-{100 * hi:.1f} %) "
            f"| {timeouts} | {arrival} | {ratio} | {s['mean_time_stationary_s']:.2f} | "
            f"{s['mean_time_stationary_admissible_s']:.2f} "
            f"| {s['mean_time_no_admissible_s']:.2f} |"
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+", type=Path)
    args = parser.parse_args()
    print(
        "| scenario | planner | collisions (exact 95 % CI) | timeouts | mean arrival [s] | "
        "paired arrival ratio to the first planner (95 % CI) | mean time stationary [s] | "
        "of which with an admissible candidate [s] | mean time nothing admissible [s] |"
    )
    print("| --- | --- | --- | ---: | ---: | --- | ---: | ---: | ---: |")
    for path in args.results:
        try:
            print("\n".join(rows(path)))
        except (OSError, ValueError, KeyError) as exc:
            sys.exit(f"tables.py: {path}: cannot read a comparison's results ({type(exc).__name__}: {exc})")


if __name__ == "__main__":
    main()
