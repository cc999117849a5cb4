"""Prediction accuracy tables: ADE/FDE on Case II against position noise, the Kalman
filter's tuning, and (given the folder of the ETH/UCY recordings) real pedestrians.

    python docs/noise/accuracy.py --trials 10 --pedestrians ../shared/data/pedestrians --out docs/noise/results
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

import navkit
from navkit.assembly.composition import parse_component_spec
from navkit.errors import NavkitError
from navkit.experiments.compare import with_sensors
from navkit.experiments.prediction_eval import evaluate_predictors
from navkit.io.pedestrians import read_obsmat
from navkit.sim.scenario import load_scenario

SIGMAS = (0.0, 0.02, 0.05, 0.1, 0.2)
PREDICTORS = ("static", "linear", "kalman", 'kalman:dynamics="constant_acceleration"', "oracle")
KALMAN_TUNING = tuple(
    f"kalman:acceleration_std={a},measurement_std={m}" for a in (0.25, 1.0, 4.0) for m in (0.02, 0.05, 0.2)
)
RECORDINGS = ("eth", "hotel", "univ", "zara01", "zara02")
ANNOTATION_STEP_S = 0.4  # every ETH/UCY set: 6 frames at 15 fps (eth), 10 at 25 fps (the others)
OBSERVED, PREDICTED = 8, 12  # annotations seen (the current one included), annotations predicted
REPLAY = (
    """name = "{name}_replay"
seed = 0
control_period_s = {step}
time_limit_s = {duration}
[arena]
x = [-20.0, 30.0]
y = [-20.0, 30.0]
[robot]
start = [-19.9, -19.9]
goal = [-19.5, -19.9]
[[obstacles]]
radius_m = 0.2
"""
    'motion = {{ name = "replay", file = "{file}", annotation_step_s = {step}, start_s = {start}, '
    "pedestrians = {pedestrians} }}\n"
)


def annotation_grids(path: Path) -> list[tuple[float, float, list[int]]]:
    """The recording's pedestrians grouped by the grid their annotations lie on, one
    (first annotation [s], span [s], ids) per grid: frames first + k * step of the file's own
    step. UCY files start at frame 1 (zara02 at 7); eth's tracks lie on three grids (frames
    0, 3 and 5 modulo 6). A replay starting at a grid's first annotation with ticks of one
    annotation step is sampled exactly at its pedestrians' annotations, never between."""
    recording = read_obsmat(path, annotation_step_s=ANNOTATION_STEP_S)
    step, rate = recording.frame_step, recording.frame_rate_hz
    frames = [np.rint(t * rate) for t, _ in recording.tracks]
    grids: dict[float, list[int]] = {}
    for pid, f in zip(recording.ids, frames, strict=True):
        grids.setdefault(float(f[0] % step), []).append(int(pid))
    out = []
    for ids in grids.values():
        mine = [f for pid, f in zip(recording.ids, frames, strict=True) if int(pid) in ids]
        first, last = min(f[0] for f in mine), max(f[-1] for f in mine)
        out.append((float(first / rate), float((last - first) / rate), ids))
    return sorted(out)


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
        horizon = PREDICTED * ANNOTATION_STEP_S
        with tempfile.TemporaryDirectory() as tmp:
            for name in RECORDINGS:
                file = folder / f"{name}.obsmat.txt"
                totals: dict[str, list[float]] = {}
                for g, (start, span, ids) in enumerate(annotation_grids(file)):
                    path = Path(tmp) / f"{name}_{g}.toml"
                    path.write_text(
                        REPLAY.format(
                            name=name,
                            step=ANNOTATION_STEP_S,
                            duration=round(span, 6),
                            file=file,
                            start=repr(start),
                            pedestrians=ids,
                        )
                    )
                    scenario = load_scenario(path, registry)
                    try:
                        scores = evaluate_predictors(
                            scenario, registry, specs, trials=1, horizon_s=horizon, warmup_ticks=OBSERVED
                        )
                    except NavkitError:  # a grid whose tracks are all shorter than 20 annotations
                        continue
                    for score in scores:
                        total = totals.setdefault(score.predictor, [0.0, 0.0, 0])
                        total[0] += score.ade_m * score.samples
                        total[1] += score.fde_m * score.samples
                        total[2] += score.samples
                for predictor, (ade, fde, n) in totals.items():
                    row = {
                        "recording": name,
                        "predictor": predictor,
                        "ade_m": round(ade / n, 6),
                        "fde_m": round(fde / n, 6),
                        "samples": n,
                    }
                    record["pedestrians"].append(row)
                    print(f"{name:7s} {predictor:8s} ADE {row['ade_m']:.3f}  FDE {row['fde_m']:.3f}  ({n})", flush=True)
    (out / "accuracy.json").write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
