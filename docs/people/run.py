"""The enhanced planner among people, with the linear predictor and with ``smoothed``.

Four scenarios, 40 paired trials each (seeds 700-739, used for nothing else): two
crossings of recorded pedestrians (zara01 and univ, each trial starting at an instant the
crossing is busy, drawn from the recording by the trial's seed) and the two shipped
social-force crowds (``crowd_sfm_12``, ``crowd_sfm_24``, whose pedestrians see the robot).

On the recordings, ``smoothed`` takes the parameters its leave-one-set-out fold chose
without that set (docs/prediction.md): half_life_s 0.3 s for zara01, 0.25 s (its default)
for univ; in the crowds, its defaults. The recordings stay outside navkit:

    python docs/people/run.py --data DIR [--out out/people] [--jobs 2]

writes the scenario and composition files it runs into OUT, runs ``navkit compare`` on each,
and writes docs/people/results.json and the table of docs/people.md (printed).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SEED, TRIALS = 700, 40

REPLAYS = {
    # name: (file, scenario body); positions in arena coordinates (recording + offset_m)
    "zara01_crossing": (
        "zara01.obsmat.txt",
        """
description = "Cross the zara01 street when at least four people are in the crossing"
control_period_s = 0.1
time_limit_s = 30.0
[arena]
x = [0.0, 12.0]
y = [0.0, 17.0]
[robot]
start = [1.5, 8.0]
goal = [10.5, 8.0]
[[obstacles]]
radius_m = 0.25
"""
        'motion = {{ name = "replay", file = "{file}", annotation_step_s = 0.4, offset_m = [8.0, -4.0], '
        "busy_region = [4.0, 6.0, 8.0, 10.0], min_people = 4, min_gap_s = 10.0, clear_radius_m = 1.5 }}\n",
    ),
    "univ_crossing": (
        "univ.obsmat.txt",
        """
description = "Cross the univ campus square when at least eight people are in the middle"
control_period_s = 0.1
time_limit_s = 40.0
[arena]
x = [0.0, 16.0]
y = [0.0, 16.0]
[robot]
start = [1.5, 8.0]
goal = [14.5, 8.0]
[[obstacles]]
radius_m = 0.25
"""
        'motion = {{ name = "replay", file = "{file}", annotation_step_s = 0.4, offset_m = [8.0, 6.0], '
        "busy_region = [5.0, 5.0, 11.0, 11.0], min_people = 8, min_gap_s = 10.0, clear_radius_m = 1.5 }}\n",
    ),
}
SMOOTHED = {"zara01_crossing": {"half_life_s": 0.3}, "univ_crossing": {}, "crowd_sfm_12": {}, "crowd_sfm_24": {}}


def composition(params: dict[str, float]) -> str:
    lines = [
        'extends = "enhanced"',
        'description = "Enhanced DWA with the smoothed predictor"',
        "[predictor]",
        'name = "smoothed"',
    ]
    return "\n".join(lines + [f"{k} = {v!r}" for k, v in params.items()]) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, type=Path, help="folder of the ETH/UCY obsmat recordings")
    parser.add_argument("--out", default=Path("out/people"), type=Path, help="where the runs go (default: out/people)")
    parser.add_argument("--jobs", default=2, type=int, help="worker processes per comparison (default: 2)")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, object] = {"seeds": [SEED, SEED + TRIALS - 1], "trials": TRIALS, "scenarios": {}}
    for name in ("zara01_crossing", "univ_crossing", "crowd_sfm_12", "crowd_sfm_24"):
        if name in REPLAYS:
            file, body = REPLAYS[name]
            recording = (args.data / file).resolve()
            if not recording.is_file():
                print(f"run.py: no recording {recording}", file=sys.stderr)
                return 2
            scenario = args.out / f"{name}.toml"
            scenario.write_text(f'name = "{name}"\n' + body.format(file=recording))
        else:
            scenario = name
        planner = args.out / f"enhanced_smoothed_{name}.toml"
        planner.write_text(composition(SMOOTHED[name]))
        out = args.out / name
        started = time.perf_counter()
        command = [
            sys.executable,
            "-m",
            "navkit.cli.main",
            "compare",
            str(scenario),
            "--planners",
            "enhanced",
            str(planner),
            "--trials",
            str(TRIALS),
            "--seed",
            str(SEED),
            "--jobs",
            str(args.jobs),
            "--out",
            str(out),
            "--quiet",
        ]
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        results = json.loads((out / "results.json").read_text())
        labels = list(results["planners"])
        summary["scenarios"][name] = {
            "wall_time_s": round(time.perf_counter() - started, 1),
            "smoothed_parameters": SMOOTHED[name],
            "planners": {label: results["planners"][label]["summary"] for label in labels},
            "paired": results["paired"],
        }
    (HERE / "results.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(table(summary))
    return 0


def table(summary: dict) -> str:
    rows = [
        "| scenario | predictor | collisions | 95% CI [%] | timeouts | mean arrival [s] | 95% CI [s] | "
        "paired time ratio smoothed / linear (95% CI) | collided only with |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, entry in summary["scenarios"].items():
        labels = list(entry["planners"])
        pair = next(iter(entry["paired"].values()))
        ratio = (
            "-"
            if pair["arrival_time_ratio"] is None
            else (
                f"{pair['arrival_time_ratio']:.3f} "
                f"({pair['ci95_arrival_time_ratio'][0]:.3f}-{pair['ci95_arrival_time_ratio'][1]:.3f}), "
                f"{pair['both_succeeded']} trials"
            )
        )
        for label, predictor in zip(labels, ("linear", "smoothed"), strict=True):
            s = entry["planners"][label]
            n = summary["trials"]
            ci = s["ci95_collision_rate"]
            arrival = "-" if s["mean_arrival_time_s"] is None else f"{s['mean_arrival_time_s']:.1f}"
            arrival_ci = (
                "-"
                if s["ci95_arrival_time_s"] is None
                else f"{s['ci95_arrival_time_s'][0]:.1f}-{s['ci95_arrival_time_s'][1]:.1f}"
            )
            only = pair["only_first_collided"] if predictor == "linear" else pair["only_second_collided"]
            rows.append(
                f"| {name if predictor == 'linear' else ''} | {predictor} | {s['collisions']}/{n} | "
                f"{100 * ci[0]:.0f}-{100 * ci[1]:.0f} | {round(s['timeout_rate'] * n)}/{n} | {arrival} | "
                f"{arrival_ci} | {ratio if predictor == 'smoothed' else ''} | {only} |"
            )
    return "\n".join(rows)


if __name__ == "__main__":
    sys.exit(main())
