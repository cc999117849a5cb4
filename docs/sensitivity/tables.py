"""The tables of docs/sensitivity.md from the sweeps' run folders: per value, collisions out
of the trials and the mean arrival time [s] for each axis, then each point against the base
on the same trials.

    python docs/sensitivity/tables.py docs/sensitivity/case_ii_weights
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def main(folder: str) -> None:
    document = json.loads((Path(folder) / "sweep.json").read_text())
    groups = json.loads((Path(folder) / "summary.json").read_text())["groups"]
    axes = [a["name"] for a in document["axes"]]
    values = document["axes"][0]["values"]
    trials = document["trials"]
    base = next((g for g in groups if g["axis"] == "base"), None)

    def cell(g: dict) -> str:
        arrival = "-" if g["mean_arrival_time_s"] is None else f"{g['mean_arrival_time_s']:.1f}"
        return f"{g['collisions']}/{trials}, {arrival}"

    print("Collisions / trials, mean arrival time over the successes [s]:\n")
    print("| value | " + " | ".join(axes) + " |")
    print("| --- | " + " | ".join("---" for _ in axes) + " |")
    for v in values:
        row = [cell(next(g for g in groups if g["axis"] == a and g["value"] == v)) for a in axes]
        print(f"| {v:g} | " + " | ".join(row) + " |")
    if base is not None:
        print("| base (the preset) | " + " | ".join(cell(base) for _ in axes) + " |")
        print(
            "\nAgainst the base on the same trials: arrival time ratio (point / base, 95% CI) over the trials both "
            "finished; trials that collided only at the point / only at the base:\n"
        )
        print("| value | " + " | ".join(axes) + " |")
        print("| --- | " + " | ".join("---" for _ in axes) + " |")
        for v in values:
            cells = []
            for a in axes:
                p = next(g for g in groups if g["axis"] == a and g["value"] == v)["paired_with_base"]
                ci = p["ci95_arrival_time_ratio"]
                ratio = "-" if p["arrival_time_ratio"] is None else f"{p['arrival_time_ratio']:.2f}"
                if ci:
                    ratio += f" ({ci[0]:.2f}-{ci[1]:.2f})"
                cells.append(f"{ratio}; {p['only_point_collided']} / {p['only_base_collided']}")
            print(f"| {v:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1])
