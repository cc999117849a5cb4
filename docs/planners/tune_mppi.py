"""Tune the two MPPI presets on Case II, on tuning seeds only (1..TRIALS).

Knobs of the mppi planner and its sampler, around ``conventional_mppi`` and
``enhanced_mppi`` (every term, weight and constraint stays the DWA preset's): the softmax
temperature, the sampling noise (sigma_v, sigma_omega) and the weight of the control
effort. All candidates run as one paired comparison, so every one sees the same trials.

Round 1 is a grid of three temperatures, two noise levels and two effort weights. Round 2,
after it, refines round 1's choice (the lowest temperature and the larger noise won for
both presets): a lower temperature still, and more noise, with the effort weight kept.

The choice rule, fixed before the run, per preset: the fewest collisions plus timeouts;
among the candidates within one failure of the fewest, the shortest mean arrival time.

    python docs/planners/tune_mppi.py --round 1 --trials 20 --jobs 2 --out out/tuning_mppi
    python docs/planners/tune_mppi.py --round 2 --trials 20 --jobs 2 --out out/tuning_mppi
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT / "docs" / "reproduction"))
from tune_case_ii import PRESETS, write_composition  # noqa: E402

from navkit.experiments import compare  # noqa: E402

ROUNDS = {
    # temperatures, noise (sigma_v m/s, sigma_omega rad/s), effort weights
    1: ((0.03, 0.1, 0.3), ((0.2, 0.3), (0.35, 0.5)), (0.0, 0.1)),
    2: ((0.01, 0.03), ((0.35, 0.5), (0.5, 0.7)), (0.1,)),
}


def variant(base: str, temperature: float, sigma: tuple[float, float], effort: float) -> dict:
    table = tomllib.loads((PRESETS / f"{base}.toml").read_text())
    table["planner"].update(temperature=temperature, effort_weight=effort)
    table["trajectories"].update(sigma_v=sigma[0], sigma_omega=sigma[1])
    table["description"] = f"{base} candidate: temperature {temperature}, sigma {sigma}, effort weight {effort}"
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="out/tuning_mppi")
    parser.add_argument("--round", type=int, choices=sorted(ROUNDS), default=1)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    paths, knobs = [], {}
    for base in ("conventional_mppi", "enhanced_mppi"):
        for temperature, sigma, effort in itertools.product(*ROUNDS[args.round]):
            name = f"{base}_t{temperature:g}_s{sigma[0]:g}_e{effort:g}".replace(".", "p")
            paths.append(str(write_composition(variant(base, temperature, sigma, effort), out / f"{name}.toml")))
            knobs[name] = {"base": base, "temperature": temperature, "sigma_v": sigma[0], "sigma_omega": sigma[1], "effort_weight": effort}
    result = compare("case_ii", paths, trials=args.trials, seed=1, jobs=args.jobs).results
    rows = []
    for name, setting in knobs.items():
        s = result["planners"][name]["summary"]
        failures = s["collisions"] + round(s["timeout_rate"] * args.trials)
        rows.append({"name": name, **setting, "failures": failures, **s})
        print(f"{name:45s} collisions {s['collisions']:3d}/{args.trials}  timeouts {round(s['timeout_rate'] * args.trials):2d}  "
              f"mean arrival {s['mean_arrival_time_s'] or float('nan'):6.2f} s", flush=True)
    chosen = {}
    for base in ("conventional_mppi", "enhanced_mppi"):
        mine = [r for r in rows if r["base"] == base]
        fewest = min(r["failures"] for r in mine)
        best = min((r for r in mine if r["failures"] <= fewest + 1), key=lambda r: r["mean_arrival_time_s"] or 1e9)
        chosen[base] = best["name"]
        print(f"chosen for {base}: {best['name']}", flush=True)
    record = {"round": args.round, "trials": args.trials, "tuning_seeds": [1, args.trials], "candidates": rows, "chosen": chosen}
    (out / f"tuning_round{args.round}.json").write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
