"""Tune the conventional and enhanced planners on Case II, on tuning seeds only.

Every configuration runs the same paired trials on seeds 1..TRIALS (the report uses
seeds from 1000 up, which tuning never sees). Prints a table per planner, writes each
candidate composition and tuning.json to the output folder, and says which configuration
it picks: the fewest collisions, then the shortest mean arrival time.

    python docs/reproduction/tune_case_ii.py --trials 30 --jobs 2 --out out/tuning
"""

from __future__ import annotations

import argparse
import itertools
import json
import tomllib
from pathlib import Path

import navkit
from navkit.experiments import compare

PRESETS = Path(navkit.__file__).parent / "presets"


def toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


def write_composition(table: dict, path: Path) -> Path:
    """Write a composition table (the layout of navkit's presets) as TOML."""
    lines = [f"description = {toml_value(table['description'])}", ""]
    for section in ("trajectories", "predictor", "planner"):
        lines.append(f"[{section}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in table[section].items()]
        lines.append("")
    for section in ("constraints", "cost_terms"):
        for item in table[section]:
            lines.append(f"[[{section}]]")
            lines += [f"{k} = {toml_value(v)}" for k, v in item.items()]
            lines.append("")
    path.write_text("\n".join(lines))
    return path


def tuning_arguments(doc: str, trials: int, out: str, rounds: dict | None = None) -> argparse.Namespace:
    """The command line of a tuning script: --trials, --jobs, --out and, with ``rounds``, --round."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--trials", type=int, default=trials)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default=out)
    if rounds is not None:
        parser.add_argument("--round", type=int, choices=sorted(rounds), default=1)
    args = parser.parse_args()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    return args


def score_candidates(candidates: dict[str, tuple[dict, dict]], out: Path, trials: int, jobs: int) -> list[dict]:
    """Write each candidate composition (name -> (table, its knobs)) to ``out`` and run them
    all as one paired comparison on Case II seeds 1..trials. Returns a row per candidate:
    its name, knobs, ``failures`` (collisions plus timeouts) and summary; printed as a table."""
    paths = [str(write_composition(table, out / f"{name}.toml")) for name, (table, _) in candidates.items()]
    result = compare("case_ii", paths, trials=trials, seed=1, jobs=jobs).results
    rows = []
    for name, (_, knobs) in candidates.items():
        s = result["planners"][name]["summary"]
        failures = s["collisions"] + round(s["timeout_rate"] * trials)
        rows.append({"name": name, **knobs, "failures": failures, **s})
        print(f"{name:45s} collisions {s['collisions']:3d}/{trials}  timeouts {round(s['timeout_rate'] * trials):2d}  "
              f"mean arrival {s['mean_arrival_time_s'] or float('nan'):6.2f} s  stationary {s['mean_time_stationary_s']:5.2f} s", flush=True)
    return rows


def variant(preset: str, constraint_margin: float, clearance_weight: float) -> dict:
    table = tomllib.loads((PRESETS / f"{preset}.toml").read_text())
    table["constraints"][0]["margin_m"] = constraint_margin
    for term in table["cost_terms"]:
        if term["name"] in ("clearance", "future_clearance"):
            term["weight"] = clearance_weight
    table["description"] = f"{preset}, tuned candidate: constraint margin {constraint_margin} m, clearance weights {clearance_weight}"
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="out/tuning")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    margins = (0.0, 0.15, 0.3)
    weights = (0.5, 1.0, 2.0)
    record = {"trials": args.trials, "tuning_seeds": [1, args.trials], "planners": {}}
    for preset in ("conventional", "enhanced"):
        rows = []
        for margin, weight in itertools.product(margins, weights):
            name = f"{preset}_m{margin:g}_c{weight:g}".replace(".", "p")
            path = write_composition(variant(preset, margin, weight), out / f"{name}.toml")
            result = compare("case_ii", [str(path)], trials=args.trials, seed=1, jobs=args.jobs).results
            summary = result["planners"][name]["summary"]
            rows.append({"name": name, "file": str(path), "constraint_margin_m": margin, "clearance_weight": weight, **summary})
            print(f"{name:28s} collisions {summary['collisions']:2d}/{args.trials}  timeouts {round(summary['timeout_rate'] * args.trials):2d}  "
                  f"mean arrival {summary['mean_arrival_time_s'] or float('nan'):6.2f} s", flush=True)
        best = min(rows, key=lambda r: (r["collisions"] + round(r["timeout_rate"] * args.trials), r["mean_arrival_time_s"] or 1e9))
        print(f"chosen for {preset}: {best['name']}\n", flush=True)
        record["planners"][preset] = {"candidates": rows, "chosen": best["name"]}
    (out / "tuning.json").write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
