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

import itertools
import json
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT / "docs" / "reproduction"))
from tune_case_ii import PRESETS, score_candidates, tuning_arguments  # noqa: E402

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
    args = tuning_arguments(__doc__, 20, "out/tuning_mppi", ROUNDS)
    out = Path(args.out)
    candidates = {}
    for base in ("conventional_mppi", "enhanced_mppi"):
        for temperature, sigma, effort in itertools.product(*ROUNDS[args.round]):
            name = f"{base}_t{temperature:g}_s{sigma[0]:g}_e{effort:g}".replace(".", "p")
            knobs = {
                "base": base,
                "temperature": temperature,
                "sigma_v": sigma[0],
                "sigma_omega": sigma[1],
                "effort_weight": effort,
            }
            candidates[name] = (variant(base, temperature, sigma, effort), knobs)
    rows = score_candidates(candidates, out, args.trials, args.jobs)
    chosen = {}
    for base in ("conventional_mppi", "enhanced_mppi"):
        mine = [r for r in rows if r["base"] == base]
        fewest = min(r["failures"] for r in mine)
        best = min((r for r in mine if r["failures"] <= fewest + 1), key=lambda r: r["mean_arrival_time_s"] or 1e9)
        chosen[base] = best["name"]
        print(f"chosen for {base}: {best['name']}", flush=True)
    record = {
        "round": args.round,
        "trials": args.trials,
        "tuning_seeds": [1, args.trials],
        "candidates": rows,
        "chosen": chosen,
    }
    (out / f"tuning_round{args.round}.json").write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
