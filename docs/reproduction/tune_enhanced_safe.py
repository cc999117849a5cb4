"""Tune the enhanced_safe preset on Case II, on tuning seeds only (1..TRIALS).

Knobs around the enhanced preset: the growth of the prediction margin with look-ahead
time (``growth``, as a fraction of each obstacle's speed), its cap (``growth_max_m``), the
weight of a velocity term added beside goal_distance (0: none), how far ahead the
clearance term reads the obstacles' present positions (``look_ahead_s``; 2 s is the whole
rollout, the enhanced preset), and the weight of goal_distance. Every other weight is the
enhanced preset's. All candidates of a round run as one paired comparison.

Round 1 is a grid of the first four knobs; round 2, after it, refines around round 1's
choice (its arrival time was long: more growth and cap, with and without the velocity
term, and a heavier goal_distance).

The choice rule, fixed before the run: among candidates whose collisions plus timeouts
are at most 2 % of the trials (the goal for the report), the shortest mean arrival time;
if none qualifies, the fewest collisions plus timeouts, then the shortest mean arrival.

    python docs/reproduction/tune_enhanced_safe.py --round 1 --trials 100 --jobs 2 --out out/tuning_safe
    python docs/reproduction/tune_enhanced_safe.py --round 2 --trials 100 --jobs 2 --out out/tuning_safe
"""

from __future__ import annotations

import itertools
import json
import sys
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from tune_case_ii import PRESETS, score_candidates, tuning_arguments  # noqa: E402

ROUNDS = {
    # growth, growth_max_m, velocity weight, clearance look-ahead [s], goal_distance weight
    1: ((0.5, 1.0), (0.5, 1.0), (0.5, 1.0), (2.0, 0.5), (0.5,)),
    2: ((1.0, 1.5), (0.75, 1.0), (0.0, 0.5), (2.0,), (0.5, 1.0)),
}


def variant(
    growth: float, growth_max_m: float, velocity_weight: float, look_ahead_s: float, goal_weight: float
) -> dict:
    table = tomllib.loads((PRESETS / "enhanced.toml").read_text())
    table["planner"]["fallback"] = "escape"
    for item in table["constraints"] + table["cost_terms"]:
        if item["name"] in ("predicted_collision", "future_clearance"):
            item["growth"], item["growth_max_m"] = growth, growth_max_m
        if item["name"] == "clearance" and look_ahead_s < 2.0:
            item["look_ahead_s"] = look_ahead_s
        if item["name"] == "goal_distance":
            item["weight"] = goal_weight
    if velocity_weight > 0:
        at = next(i for i, t in enumerate(table["cost_terms"]) if t["name"] == "goal_distance") + 1
        table["cost_terms"].insert(at, {"name": "velocity", "weight": velocity_weight})
    table["description"] = (
        f"enhanced_safe candidate: growth {growth}, growth_max_m {growth_max_m}, velocity weight {velocity_weight}, "
        f"clearance look-ahead {look_ahead_s} s, goal_distance weight {goal_weight}"
    )
    return table


def main() -> None:
    args = tuning_arguments(__doc__, 100, "out/tuning_safe", ROUNDS)
    out = Path(args.out)
    candidates = {}
    for growth, cap, velocity, look, goal in itertools.product(*ROUNDS[args.round]):
        name = f"safe_g{growth:g}_cap{cap:g}_v{velocity:g}_la{look:g}_gd{goal:g}".replace(".", "p")
        knobs = {
            "growth": growth,
            "growth_max_m": cap,
            "velocity_weight": velocity,
            "clearance_look_ahead_s": look,
            "goal_distance_weight": goal,
        }
        candidates[name] = (variant(growth, cap, velocity, look, goal), knobs)
    rows = score_candidates(candidates, out, args.trials, args.jobs)
    qualified = [r for r in rows if r["failures"] <= 0.02 * args.trials]
    if qualified:
        best = min(qualified, key=lambda r: r["mean_arrival_time_s"] or 1e9)
    else:
        best = min(rows, key=lambda r: (r["failures"], r["mean_arrival_time_s"] or 1e9))
    print(f"chosen: {best['name']}", flush=True)
    record = {
        "round": args.round,
        "trials": args.trials,
        "tuning_seeds": [1, args.trials],
        "candidates": rows,
        "chosen": best["name"],
    }
    (out / f"tuning_round{args.round}.json").write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
