"""Tune the conventional and enhanced planners on Case II, on tuning seeds only.

The grid of each planner is a sweep spec beside this script (tune_case_ii_conventional.toml,
tune_case_ii_enhanced.toml): the constraint margin x the clearance weight, every
configuration on the same trials, seeds 1-30 (the report uses seeds from 1000 up, which
tuning never sees). This script runs the two sweeps (``navkit sweep``, resumable), prints
a table per planner, writes tuning.json and says which configuration it picks: the fewest
failures (collisions and timeouts), then the shortest mean arrival time.

    python docs/reproduction/tune_case_ii.py --jobs 2 --out out/tuning

The helpers below (``score_candidates``, ``tuning_arguments``) serve the other tuning
scripts, which compare hand-built candidates.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import navkit
from navkit.assembly.loading import load_plugins
from navkit.experiments.compare import compare
from navkit.experiments.progress import Progress
from navkit.experiments.sweep.run import run_sweep
from navkit.experiments.sweep.spec import load_sweep_spec

PRESETS = Path(navkit.__file__).parent / "assembly" / "presets"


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
    for section in ("trajectories", "predictor", "selector"):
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
        print(
            f"{name:45s} collisions {s['collisions']:3d}/{trials}  timeouts {round(s['timeout_rate'] * trials):2d}  "
            f"mean arrival {s['mean_arrival_time_s'] or float('nan'):6.2f} s  "
            f"stationary {s['mean_time_stationary_s']:5.2f} s",
            flush=True,
        )
    return rows


#: The two tuning sweeps (grids of the constraint margin and the clearance weight), beside this script.
SPECS = {preset: Path(__file__).parent / f"tune_case_ii_{preset}.toml" for preset in ("conventional", "enhanced")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="local worker processes (default: 2)")
    parser.add_argument("--scheduler", default=None, help="run on Dask: 'local' or a scheduler's address")
    parser.add_argument("--out", default="out/tuning", help="folder of the two sweeps' run folders and tuning.json")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    registry = load_plugins().registry
    record: dict = {"planners": {}}
    for preset, spec_path in SPECS.items():
        spec = load_sweep_spec(spec_path, registry)
        record.update(trials=spec.trials, tuning_seeds=[spec.seed, spec.seed + spec.trials - 1])
        folder = out / preset
        run_sweep(spec, folder, registry, jobs=args.jobs, scheduler=args.scheduler, progress=Progress("episodes"))
        margin_axis = next(a.name for a in spec.axes if a.name.endswith(".margin_m"))
        rows = []
        for group in json.loads((folder / "summary.json").read_text())["groups"]:
            margin, weight = group["axis_values"][margin_axis], group["axis_values"]["clearance_weight"]
            name = f"{preset}_m{margin:g}_c{weight:g}".replace(".", "p")
            summary = {
                k: group[k]
                for k in group
                if k not in ("planner", "point", "axis", "value", "axis_values", "episodes", "errors")
            }
            rows.append(
                {
                    "name": name,
                    "sweep": str(folder),
                    "constraint_margin_m": margin,
                    "clearance_weight": weight,
                    **summary,
                }
            )
            print(
                f"{name:28s} collisions {group['collisions']:2d}/{spec.trials}  "
                f"timeouts {round(group['timeout_rate'] * spec.trials):2d}  "
                f"mean arrival {group['mean_arrival_time_s'] or float('nan'):6.2f} s",
                flush=True,
            )
        best = min(
            rows,
            key=lambda r: (r["collisions"] + round(r["timeout_rate"] * spec.trials), r["mean_arrival_time_s"] or 1e9),
        )
        print(f"chosen for {preset}: {best['name']}\n", flush=True)
        record["planners"][preset] = {"candidates": rows, "chosen": best["name"]}
    (out / "tuning.json").write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
