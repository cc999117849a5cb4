"""The robustness experiment: collisions and arrival time against tracker position noise.

Case II, paired trials, position noise sigma in {0, 0.02, 0.05, 0.1, 0.2} m (the gaussian
sensor), for the conventional DWA and the enhanced DWA with the linear, Kalman and oracle
predictors. Writes one results folder per sigma, robustness.json and robustness.png.

    python docs/noise/robustness.py --trials 100 --jobs 2 --out docs/noise/results
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from navkit.experiments.compare import compare, write_comparison

HERE = Path(__file__).resolve().parent


def _relative(path: Path) -> str:
    """The path as seen from the working folder (the project root), so results name it portably."""
    return os.path.relpath(path, Path.cwd())


PLANNERS = {
    "conventional": "conventional",
    "enhanced + linear": "enhanced",
    "enhanced + kalman": _relative(HERE / "enhanced_kalman.toml"),
    "enhanced + oracle": _relative(HERE / "enhanced_oracle.toml"),
}
SIGMAS = (0.0, 0.02, 0.05, 0.1, 0.2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--out", default="docs/noise/results")
    args = parser.parse_args()
    out = Path(args.out)
    rows = []
    for sigma in SIGMAS:
        sensors = ["perfect"] if sigma == 0 else [f"gaussian:sigma_m={sigma}"]
        comparison = compare(
            "case_ii", list(PLANNERS.values()), trials=args.trials, seed=args.seed, jobs=args.jobs, sensors=sensors
        )
        write_comparison(comparison, out / f"sigma_{sigma:g}")
        for (label, _), key in zip(PLANNERS.items(), comparison.labels, strict=True):
            s = comparison.results["planners"][key]["summary"]
            rows.append({"sigma_m": sigma, "planner": label, **s})
            print(
                f"sigma {sigma:4.2f}  {label:18s} collisions {s['collisions']:3d}/{args.trials}  "
                f"mean arrival {s['mean_arrival_time_s'] or float('nan'):6.2f} s",
                flush=True,
            )
    (out / "robustness.json").write_text(
        json.dumps({"trials": args.trials, "seed": args.seed, "rows": rows}, indent=2) + "\n"
    )

    fig = Figure(figsize=(10, 4), layout="constrained")
    collisions, arrival = fig.subplots(1, 2)
    for label in PLANNERS:
        mine = [r for r in rows if r["planner"] == label]
        sig = [r["sigma_m"] for r in mine]
        rate = np.array([r["collision_rate"] for r in mine]) * 100
        lo = np.array([r["ci95_collision_rate"][0] for r in mine]) * 100
        hi = np.array([r["ci95_collision_rate"][1] for r in mine]) * 100
        collisions.errorbar(sig, rate, yerr=[rate - lo, hi - rate], marker="o", capsize=3, label=label)
        mean = np.array([np.nan if r["mean_arrival_time_s"] is None else r["mean_arrival_time_s"] for r in mine])
        ci = [r["ci95_arrival_time_s"] or [np.nan, np.nan] for r in mine]
        arrival.errorbar(
            sig,
            mean,
            yerr=[mean - np.array([c[0] for c in ci]), np.array([c[1] for c in ci]) - mean],
            marker="o",
            capsize=3,
            label=label,
        )
    collisions.set_xlabel("position noise sigma [m]")
    collisions.set_ylabel("collision rate [%] (exact 95% CI)")
    arrival.set_xlabel("position noise sigma [m]")
    arrival.set_ylabel("mean arrival time, successful trials [s] (95% CI)")
    collisions.legend(fontsize=8)
    fig.suptitle(
        f"Case II, {args.trials} paired trials per point (seeds {args.seed}-{args.seed + args.trials - 1})", fontsize=10
    )
    fig.savefig(out / "robustness.png", dpi=130)


if __name__ == "__main__":
    main()
