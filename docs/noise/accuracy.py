"""Prediction accuracy tables: ADE/FDE on Case II against position noise, the Kalman
filter's tuning, and (given the folder of the ETH/UCY recordings) real pedestrians.

    python docs/noise/accuracy.py --trials 10 --pedestrians ../shared/data/pedestrians --out docs/noise/results
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import navkit
from navkit.composition import parse_component_spec
from navkit.experiments import with_sensors
from navkit.prediction_eval import evaluate_predictors
from navkit.scenario import load_scenario

SIGMAS = (0.0, 0.02, 0.05, 0.1, 0.2)
PREDICTORS = ("static", "linear", "kalman", 'kalman:dynamics="constant_acceleration"', "oracle")
KALMAN_TUNING = tuple(
    f"kalman:acceleration_std={a},measurement_std={m}" for a in (0.25, 1.0, 4.0) for m in (0.02, 0.05, 0.2)
)
# Recordings: (file stem, video frame rate [Hz], first annotation [s], duration [s]).
RECORDINGS = (("eth", 15, 52.0, 773.0), ("hotel", 25, 0.0, 1204.0), ("univ", 25, 0.0, 215.0), ("zara01", 25, 0.0, 360.0), ("zara02", 25, 0.0, 420.0))
REPLAY = """name = "{name}_replay"
seed = 0
control_period_s = 0.4
time_limit_s = {duration}
[arena]
x = [-20.0, 30.0]
y = [-20.0, 30.0]
[robot]
start = [-19.9, -19.9]
goal = [-19.5, -19.9]
[[obstacles]]
radius_m = 0.2
motion = {{ name = "replay", file = "{file}", frame_rate_hz = {fps}, start_s = {start} }}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--pedestrians", default=None, help="folder of the ETH/UCY obsmat files (not shipped)")
    parser.add_argument("--out", default="docs/noise/results")
    args = parser.parse_args()
    registry = navkit.load_plugins().registry
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record: dict = {"trials": args.trials, "case_ii": [], "kalman_tuning": [], "pedestrians": []}
    base = load_scenario("case_ii", registry)
    for sigma in SIGMAS:
        scenario = with_sensors(base, ["perfect"] if sigma == 0 else [f"gaussian:sigma_m={sigma}"], registry)
        chosen = PREDICTORS + (KALMAN_TUNING if sigma in (0.0, 0.05, 0.2) else ())
        specs = [parse_component_spec(p, "predictor", registry, "accuracy.py") for p in chosen]
        for score in evaluate_predictors(scenario, registry, specs, trials=args.trials, horizon_s=2.0):
            row = {"sigma_m": sigma, **score.as_dict()}
            (record["kalman_tuning"] if score.predictor in KALMAN_TUNING else record["case_ii"]).append(row)
            print(f"sigma {sigma:4.2f}  {score.predictor:45s} ADE {score.ade_m:.3f}  FDE {score.fde_m:.3f}", flush=True)
    if args.pedestrians:
        folder = Path(args.pedestrians).resolve()
        specs = [parse_component_spec(p, "predictor", registry, "accuracy.py") for p in ("static", "linear", "kalman")]
        with tempfile.TemporaryDirectory() as tmp:
            for name, fps, start, duration in RECORDINGS:
                path = Path(tmp) / f"{name}.toml"
                path.write_text(REPLAY.format(name=name, duration=duration, file=folder / f"{name}.obsmat.txt", fps=fps, start=start))
                scenario = load_scenario(path, registry)
                for score in evaluate_predictors(scenario, registry, specs, trials=1, horizon_s=4.8, step_s=0.4, warmup_ticks=8):
                    record["pedestrians"].append({"recording": name, **score.as_dict()})
                    print(f"{name:7s} {score.predictor:8s} ADE {score.ade_m:.3f}  FDE {score.fde_m:.3f}  ({score.samples})", flush=True)
    (out / "accuracy.json").write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
