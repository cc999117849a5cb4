"""How the README's main job scales with two workers: its 60 episodes (Case II, the
planners conventional, enhanced and enhanced_safe, 20 trials on seeds 300-319) serially,
in the local pool of 2 processes and on a 2-worker Dask LocalCluster, each REPEATS times
in turn. Prints one line per run and writes the runs as JSON (docs/sweeps.md, "Scaling").

    python docs/benchmarks/scaling_main_job.py --repeats 3 [--out FILE]

`navkit compare` has no Dask executor, so the job also runs as the sweep
main_job_sweep.toml (the same episodes). The time is each command's own wall_time_s
(timing.json: from the run folder accepted to the last episode saved, a LocalCluster's
start included, the tables and figures not). On a shared machine other work only adds
time: the fastest of the repeats is the figure noise disturbs least.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).parent
SPEC = HERE / "main_job_sweep.toml"
EPISODES = 60
COMPARE = ["compare", "case_ii", "--planners", "conventional", "enhanced", "enhanced_safe", "--trials", "20"]
CONFIGURATIONS = {
    "compare --jobs 1": [*COMPARE, "--seed", "300", "--jobs", "1"],
    "compare --jobs 2": [*COMPARE, "--seed", "300", "--jobs", "2"],
    "sweep --jobs 1": ["sweep", str(SPEC), "--jobs", "1"],
    "sweep --jobs 2": ["sweep", str(SPEC), "--jobs", "2"],
    "sweep --scheduler local --jobs 2": ["sweep", str(SPEC), "--scheduler", "local", "--jobs", "2"],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", nargs="+", default=list(CONFIGURATIONS), choices=list(CONFIGURATIONS))
    parser.add_argument("--out", default=None, help="write the runs as JSON here")
    args = parser.parse_args()
    runs: dict[str, list[float]] = {name: [] for name in args.only}
    with tempfile.TemporaryDirectory() as scratch:
        for repeat in range(args.repeats):
            for name in args.only:
                out = Path(scratch) / f"{repeat}-{name.replace(' ', '_')}"
                command = [sys.executable, "-m", "navkit", *CONFIGURATIONS[name], "--out", str(out), "--quiet"]
                load = os.getloadavg()[0]  # the machine's, before the run: other work slows a run down
                subprocess.run(command, check=True, capture_output=True, env=os.environ)
                wall = json.loads((out / "timing.json").read_text())["wall_time_s"]
                runs[name].append(wall)
                print(
                    f"repeat {repeat + 1}: {name:34s} {wall:6.2f} s  {EPISODES / wall:5.2f} episodes/s  "
                    f"(load {load:.2f} before)",
                    flush=True,
                )
    serial = {kind: min(runs.get(f"{kind} --jobs 1", [math.nan])) for kind in ("compare", "sweep")}
    print(f"\n{'configuration':34s} {'fastest [s]':>11s} {'median [s]':>10s} {'episodes/s':>10s} {'x serial':>8s}")
    for name, walls in runs.items():
        base = serial[name.split()[0]]
        print(
            f"{name:34s} {min(walls):11.2f} {statistics.median(walls):10.2f} {EPISODES / min(walls):10.2f} "
            f"{base / min(walls):8.2f}"
        )
    if args.out:
        Path(args.out).write_text(json.dumps({"episodes": EPISODES, "runs_s": runs}, indent=2) + "\n")


if __name__ == "__main__":
    main()
