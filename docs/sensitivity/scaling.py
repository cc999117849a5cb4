"""How a sweep scales with workers: the 100 episodes of scaling.toml (Case II, the enhanced
planner, seeds 600-624) with --jobs 1, --jobs 2 and a 2-worker Dask LocalCluster, each
REPEATS times in turn. Writes scaling.json beside this script and prints the table of
docs/sensitivity.md, "Scaling".

It also runs two independent --jobs 1 sweeps side by side: how much the two cores slow
each other when both are busy, which bounds any 2-worker speed-up on this machine (the
"ceiling": 2 x the lone time / the time side by side).

    python docs/sensitivity/scaling.py --repeats 3

The time is the sweep's own (timing.json's wall_time_s: from the folder set up to the last
episode saved, the cluster's start included, the final tables and summary not); the
command's wall time, with Python's start and the spec's checks, is recorded too. On a
shared machine other work only ever adds time, so the fastest of the repeats is the
estimate that noise disturbs least; the median is given beside it. Run it on an
otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).parent
SPEC = HERE / "scaling.toml"
CONFIGURATIONS = {
    "--jobs 1": ["--jobs", "1"],
    "--jobs 2": ["--jobs", "2"],
    "--scheduler local --jobs 2": ["--scheduler", "local", "--jobs", "2"],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(HERE / "scaling.json"))
    args = parser.parse_args()
    runs: dict[str, list[dict]] = {name: [] for name in CONFIGURATIONS}
    with tempfile.TemporaryDirectory() as scratch:
        for repeat in range(args.repeats):
            for name, options in CONFIGURATIONS.items():
                out = Path(scratch) / f"{repeat}-{len(runs[name])}-{options[1]}"
                started = time.perf_counter()
                subprocess.run(
                    [sys.executable, "-m", "navkit", "sweep", str(SPEC), "--out", str(out), "--quiet", *options],
                    check=True,
                    capture_output=True,
                )
                command_s = time.perf_counter() - started
                timing = json.loads((out / "timing.json").read_text())
                rows = [json.loads(line)["rows"][0] for line in (out / "episodes.jsonl").read_text().splitlines()]
                planning_s = sum(r["ticks"] * r["_timing"]["planning_median_ms"] / 1000 for r in rows)
                runs[name].append(
                    {
                        "sweep_s": timing["wall_time_s"],
                        "command_s": command_s,
                        "episodes": timing["episodes_run"],
                        "ticks": sum(r["ticks"] for r in rows),
                        "planning_s_estimate": planning_s,
                    }
                )
                print(
                    f"repeat {repeat + 1}: {name:28s} {timing['wall_time_s']:6.1f} s "
                    f"({command_s:.1f} s with the command's start)",
                    flush=True,
                )
    side_by_side = []
    with tempfile.TemporaryDirectory() as scratch:
        for repeat in range(args.repeats):
            outs = [Path(scratch) / f"pair-{repeat}-{i}" for i in range(2)]
            processes = [
                subprocess.Popen(
                    [sys.executable, "-m", "navkit", "sweep", str(SPEC), "--out", str(o), "--quiet", "--jobs", "1"],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
                for o in outs
            ]
            for p in processes:
                if p.wait() != 0:
                    raise SystemExit("a side-by-side sweep failed")
            times = [json.loads((o / "timing.json").read_text())["wall_time_s"] for o in outs]
            side_by_side.append(times)
            print(
                f"repeat {repeat + 1}: two --jobs 1 side by side   {times[0]:6.1f} s and {times[1]:6.1f} s", flush=True
            )
    one = statistics.median(r["sweep_s"] for r in runs["--jobs 1"])
    one_min = min(r["sweep_s"] for r in runs["--jobs 1"])
    report = {"spec": str(SPEC.relative_to(HERE.parent.parent)), "repeats": args.repeats, "configurations": {}}
    for name, records in runs.items():
        median = statistics.median(r["sweep_s"] for r in records)
        fastest = min(r["sweep_s"] for r in records)
        report["configurations"][name] = {
            "runs": records,
            "median_sweep_s": median,
            "speed_up": one / median,
            "fastest_sweep_s": fastest,
            "speed_up_fastest": one_min / fastest,
            "episodes_per_s": records[0]["episodes"] / fastest,
        }
    first = runs["--jobs 1"][0]
    report["one_core"] = {
        "episodes_per_s": first["episodes"] / one_min,
        "ticks_per_episode": first["ticks"] / first["episodes"],
        "planning_share": statistics.median(r["planning_s_estimate"] / r["sweep_s"] for r in runs["--jobs 1"]),
    }
    together = statistics.median(t for pair in side_by_side for t in pair)
    together_min = min(max(pair) for pair in side_by_side)  # a pair is done when its slower half is
    report["side_by_side"] = {
        "runs": side_by_side,
        "median_sweep_s": together,
        "ceiling_speed_up": 2 * one / together,
        "fastest_pair_s": together_min,
        "ceiling_speed_up_fastest": 2 * one_min / together_min,
    }
    Path(args.out).write_text(json.dumps(report, indent=2) + "\n")
    print(
        f"\n| configuration | sweep time [s], each of {args.repeats} runs | fastest | speed-up, fastest | median | "
        "speed-up, median | episodes/s, fastest |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, entry in report["configurations"].items():
        times = ", ".join(f"{r['sweep_s']:.1f}" for r in entry["runs"])
        print(
            f"| `{name}` | {times} | {entry['fastest_sweep_s']:.1f} | {entry['speed_up_fastest']:.2f} | "
            f"{entry['median_sweep_s']:.1f} | {entry['speed_up']:.2f} | {entry['episodes_per_s']:.2f} |"
        )
    pairs = ", ".join(f"{a:.1f} and {b:.1f}" for a, b in side_by_side)
    sb = report["side_by_side"]
    print(
        f"| two `--jobs 1` side by side | {pairs} | {sb['fastest_pair_s']:.1f} | "
        f"ceiling {sb['ceiling_speed_up_fastest']:.2f} | "
        f"{together:.1f} | ceiling {sb['ceiling_speed_up']:.2f} | - |"
    )
    core = report["one_core"]
    print(
        f"\none core: {core['episodes_per_s']:.2f} episodes/s, {core['ticks_per_episode']:.0f} ticks per episode, "
        f"planning ticks about {100 * core['planning_share']:.0f} % of the time"
    )


if __name__ == "__main__":
    main()
