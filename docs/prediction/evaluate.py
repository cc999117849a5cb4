"""Pedestrian prediction on ETH/UCY, leave one set out: each predictor's parameters are
chosen on four sets and scored on the fifth.

    python docs/prediction/evaluate.py --data path/to/pedestrians

The folder holds the recordings ``eth``, ``hotel``, ``univ``, ``zara01`` and ``zara02`` as
``<name>.obsmat.txt`` (navkit reads them, it ships none). Protocol: every window of 20
consecutive annotations (0.4 s apart) of a pedestrian; 8 observed, 12 predicted (4.8 s);
ADE the mean displacement over the 12 predicted annotations, FDE at the last, both on the
annotated instants only. The predictors are navkit's components, run as a planner runs
them: at each annotated instant in time order, ``observe`` takes every pedestrian
annotated then (one track per pedestrian id) and, where a window's eighth annotation
falls, ``predict`` gives the positions at the next 12 annotation instants. Writes
``results.json`` (``--out``) and prints the tables of docs/prediction.md.
"""

from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import navkit
from navkit.io.pedestrians import Recording, read_obsmat
from navkit.plugin.components import Predictor
from navkit.plugin.obstacles import ObstacleObservations

SETS = ("eth", "hotel", "univ", "zara01", "zara02")
STEP_S = 0.4  # [s] between annotations
OBSERVED, PREDICTED = 8, 12
RADIUS_M = 0.2  # every pedestrian's radius [m]; no predictor here reads it
#: The data folder's constant-velocity reference figures (ADE, FDE) [m] for these windows.
REFERENCE_CV = {
    "eth": (0.678, 1.344),
    "hotel": (0.344, 0.657),
    "univ": (0.682, 1.356),
    "zara01": (0.449, 0.999),
    "zara02": (0.336, 0.752),
}
#: The parameter grid of each predictor; ``linear`` (constant velocity) is the baseline.
#: ``smoothed`` keeps at most the 8 observed positions, so it sees exactly a window's 8.
GRIDS: dict[str, list[dict[str, Any]]] = {
    "linear": [{}],
    "smoothed": [
        {"history": OBSERVED, "half_life_s": h, "shrinkage": k}
        for h, k in itertools.product((0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.6, 100.0), (0.0, 3.0, 10.0, 30.0, 100.0))
    ],
    "kalman_batched": [
        {"acceleration_std": a, "measurement_std": m, "initial_velocity_std": 2.0}
        for a, m in itertools.product((0.25, 0.5, 1.0), (0.03, 0.1, 0.3))
    ],
    "imm": [
        {"acceleration_std": a, "turn_rate_std": w, "measurement_std": 0.1, "initial_velocity_std": 2.0}
        for a, w in itertools.product((0.25, 0.5), (0.1, 0.5))
    ],
}


@dataclass(frozen=True)
class Windows:
    """Every window of OBSERVED + PREDICTED consecutive annotations of one recording.

    ids: (W,) the pedestrian. observed_times: (W, OBSERVED) [s] the instants of its observed
    annotations; observed_at: (W,) [s] the last of them. observed: (W, OBSERVED, 2) [m] and
    truth: (W, PREDICTED, 2) [m] its observed and future positions."""

    ids: NDArray[np.int64]
    observed_times: NDArray[np.float64]
    observed: NDArray[np.float64]
    truth: NDArray[np.float64]

    @property
    def observed_at(self) -> NDArray[np.float64]:
        return self.observed_times[:, -1]


def windows_of(recording: Recording) -> Windows:
    """Every window of 20 consecutive annotations of each pedestrian: consecutive means one
    frame step apart, so a window never spans a gap in the annotation."""
    length = OBSERVED + PREDICTED
    step_s = recording.frame_step / recording.frame_rate_hz
    ids, instants, observed, truth = [], [], [], []
    for pid, (t, xy) in zip(recording.ids.tolist(), recording.tracks, strict=True):  # per pedestrian, once
        steady = np.abs(np.diff(t) - step_s) < 1e-6 * step_s  # (n - 1,) one step to the next
        runs = np.concatenate([[0], np.cumsum(~steady)])  # a run of consecutive annotations shares a number
        for s in range(len(t) - length + 1):
            if runs[s] == runs[s + length - 1]:
                ids.append(pid)
                instants.append(t[s : s + OBSERVED])
                observed.append(xy[s : s + OBSERVED])
                truth.append(xy[s + OBSERVED : s + length])
    return Windows(
        np.array(ids, dtype=np.int64),
        np.array(instants, dtype=float).reshape(-1, OBSERVED),
        np.array(observed, dtype=float).reshape(-1, OBSERVED, 2),
        np.array(truth, dtype=float).reshape(-1, PREDICTED, 2),
    )


def observations_of(recording: Recording) -> list[ObstacleObservations]:
    """The recording as a tracker would report it: at each annotated instant, in time order,
    every pedestrian annotated then (its id the track id)."""
    times = np.concatenate([t for t, _ in recording.tracks])
    ids = np.concatenate(
        [np.full(len(t), pid) for pid, (t, _) in zip(recording.ids.tolist(), recording.tracks, strict=True)]
    )
    positions = np.concatenate([xy for _, xy in recording.tracks]).reshape(-1, 2)
    order = np.lexsort((ids, times))
    return _by_instant(times[order], ids[order], positions[order])


def window_observations(windows: Windows) -> list[ObstacleObservations]:
    """The windows on their own: each window a track of its own (its id the window's row),
    observed at its OBSERVED instants only, all windows batched by instant in time order."""
    times = windows.observed_times.ravel()
    ids = np.repeat(np.arange(len(windows.ids)), OBSERVED)
    positions = windows.observed.reshape(-1, 2)
    order = np.lexsort((ids, times))
    return _by_instant(times[order], ids[order], positions[order])


def _by_instant(
    times: NDArray[np.float64], ids: NDArray[np.int64], positions: NDArray[np.float64]
) -> list[ObstacleObservations]:
    starts = np.flatnonzero(np.concatenate([[True], np.diff(times) > 0]))
    ends = np.append(starts[1:], len(times))
    return [
        ObstacleObservations(ids[a:b], positions[a:b], np.full(b - a, RADIUS_M), float(times[a]))
        for a, b in zip(starts, ends, strict=True)
    ]


def displacement_errors(
    predictor: Predictor,
    sequence: list[ObstacleObservations],
    windows: Windows,
    tracks: NDArray[np.int64] | None = None,
) -> NDArray[np.float64]:
    """(W, PREDICTED) [m] each window's displacement error at each predicted annotation:
    the predictor observes the whole sequence in order and, at each window's last observed
    instant, predicts the next PREDICTED annotation instants; a window is scored on the
    track ``tracks`` (W,) names (default its pedestrian's id; :func:`window_observations`'
    sequences need ``np.arange(W)``)."""
    tracks = windows.ids if tracks is None else tracks
    predictor.reset()
    errors = np.full((len(windows.ids), PREDICTED), np.nan)
    order = np.argsort(windows.observed_at, kind="stable")
    instants, starts = np.unique(windows.observed_at[order], return_index=True)
    # the windows whose last observation is at each instant (strict=False: with no window, np.split
    # still gives one, empty, piece for no instant)
    due = dict(zip(instants.tolist(), np.split(order, starts[1:]), strict=False))
    ahead = STEP_S * np.arange(1, PREDICTED + 1)
    for obs in sequence:  # the annotated instants, in time order
        predictor.observe(obs)
        rows = due.get(obs.time_s)
        if rows is None:
            continue
        prediction = predictor.predict(obs.time_s + ahead)
        observed = np.argsort(obs.ids)
        track = observed[
            np.searchsorted(obs.ids, tracks[rows], sorter=observed)
        ]  # tracked() starts with the observed ids, in order
        assert np.array_equal(prediction.ids[track], tracks[rows])
        errors[rows] = np.linalg.norm(prediction.positions[track] - windows.truth[rows], axis=-1)
    return errors


def ade_fde(errors: NDArray[np.float64]) -> tuple[float, float]:
    """The mean over windows of the mean error over the predicted steps, and of the last one [m]."""
    return float(errors.mean()), float(errors[:, -1].mean())


# --- running the grid ---------------------------------------------------------------------------

#: Each set's windows, its pedestrians' observations and the windows' own (:func:`window_observations`).
_DATA: dict[str, tuple[Windows, list[ObstacleObservations], list[ObstacleObservations]]] = {}


def _load(folder: str) -> None:
    for name in SETS:
        recording = read_obsmat(Path(folder) / f"{name}.obsmat.txt", annotation_step_s=STEP_S)
        windows = windows_of(recording)
        _DATA[name] = (windows, observations_of(recording), window_observations(windows))


def _score(task: tuple[str, int, str, str]) -> tuple[tuple[str, int, str, str], float, float, float]:
    """One predictor (its grid point) on one set, with one track per pedestrian (``"tracks"``)
    or per window (``"windows"``): ADE, FDE [m] and the seconds it took."""
    predictor_name, index, set_name, mode = task
    cls = navkit.load_plugins().registry.get("predictor", predictor_name).target
    predictor = cls(**GRIDS[predictor_name][index])
    windows, pedestrians, own = _DATA[set_name]
    start = time.perf_counter()
    if mode == "tracks":
        errors = displacement_errors(predictor, pedestrians, windows)
    else:
        errors = displacement_errors(predictor, own, windows, np.arange(len(windows.ids)))
    ade, fde = ade_fde(errors)
    return task, ade, fde, time.perf_counter() - start


def leave_one_set_out(scores: dict[str, list[dict[str, tuple[float, float]]]]) -> dict[str, dict[str, Any]]:
    """For each predictor and each test set, the grid point with the least mean ADE over the
    other four sets (each set weighing the same), and its ADE / FDE on the test set."""
    out: dict[str, dict[str, Any]] = {}
    for name, grid in scores.items():
        folds = {}
        for test in SETS:
            train = [s for s in SETS if s != test]
            best = min(range(len(grid)), key=lambda i: (np.mean([grid[i][s][0] for s in train]), i))
            folds[test] = {
                "grid_index": best,
                "parameters": GRIDS[name][best],
                "train_ade_m": float(np.mean([grid[best][s][0] for s in train])),
                "ade_m": grid[best][test][0],
                "fde_m": grid[best][test][1],
            }
        folds["mean"] = {
            "ade_m": float(np.mean([folds[s]["ade_m"] for s in SETS])),
            "fde_m": float(np.mean([folds[s]["fde_m"] for s in SETS])),
        }
        out[name] = folds
    return out


def tick_cost(names: list[str], tracks: int, ticks: int = 100) -> dict[str, dict[str, float]]:
    """Mean wall time [ms] of one observe and one 12-step predict, per predictor (its default
    parameters), with ``tracks`` pedestrians walking straight with 2 cm of position noise."""
    rng = np.random.default_rng(0)
    start, velocity = rng.uniform(-5, 5, (tracks, 2)), rng.normal(0, 1, (tracks, 2))
    noise = rng.normal(0, 0.02, (ticks, tracks, 2))
    sequence = [
        ObstacleObservations(
            np.arange(tracks), start + STEP_S * k * velocity + noise[k], np.full(tracks, RADIUS_M), STEP_S * k
        )
        for k in range(ticks)
    ]
    out = {}
    registry = navkit.load_plugins().registry
    for name in names:
        predictor = registry.get("predictor", name).target()
        for obs in sequence[:5]:  # a first pass, untimed: caches and first-call costs
            predictor.observe(obs)
            predictor.predict(obs.time_s + STEP_S * np.arange(1, PREDICTED + 1))
        predictor.reset()
        observe = predict = 0.0
        for obs in sequence:
            a = time.perf_counter()
            predictor.observe(obs)
            b = time.perf_counter()
            predictor.predict(obs.time_s + STEP_S * np.arange(1, PREDICTED + 1))
            observe, predict = observe + b - a, predict + time.perf_counter() - b
        out[name] = {"observe_ms": 1e3 * observe / ticks, "predict_ms": 1e3 * predict / ticks}
    return out


def _table(rows: list[list[str]], header: list[str]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data", required=True, help="folder of the ETH/UCY <name>.obsmat.txt files (not shipped with navkit)"
    )
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "results.json"))
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    started = time.perf_counter()
    _load(args.data)
    windows = {s: len(_DATA[s][0].ids) for s in SETS}
    tasks = [(name, i, s, "tracks") for name, grid in GRIDS.items() for i in range(len(grid)) for s in SETS]
    tasks.sort(key=lambda t: (t[0] != "imm", t[2] != "univ"))  # the slowest first
    scores: dict[str, list[dict[str, tuple[float, float]]]] = {name: [{} for _ in grid] for name, grid in GRIDS.items()}
    seconds: dict[str, float] = {name: 0.0 for name in GRIDS}
    with multiprocessing.get_context("fork").Pool(args.jobs) as pool:
        for (name, i, s, _), ade, fde, spent in pool.imap_unordered(_score, tasks):
            scores[name][i][s] = (ade, fde)
            seconds[name] += spent
        held_out = leave_one_set_out(scores)
        # The held-out choices again, each window its own track seeing only its 8 observations.
        strict = [(name, held_out[name][s]["grid_index"], s, "windows") for name in GRIDS for s in SETS]
        strict.sort(key=lambda t: (t[0] != "imm", t[2] != "univ"))
        for (name, _, s, _), ade, fde, spent in pool.imap_unordered(_score, strict):
            held_out[name][s]["windows_only"] = {"ade_m": ade, "fde_m": fde}
            seconds[name] += spent
    for name in GRIDS:
        held_out[name]["mean"]["windows_only"] = {
            k: float(np.mean([held_out[name][s]["windows_only"][k] for s in SETS])) for k in ("ade_m", "fde_m")
        }
    cv = {s: scores["linear"][0][s] for s in SETS}
    reproduced = {
        s: bool(round(cv[s][0], 3) == REFERENCE_CV[s][0] and round(cv[s][1], 3) == REFERENCE_CV[s][1]) for s in SETS
    }
    cv_mean = float(np.mean([cv[s][0] for s in SETS]))
    improvement = {name: 1 - folds["mean"]["ade_m"] / cv_mean for name, folds in held_out.items()}
    improvement_windows_only = {
        name: 1 - folds["mean"]["windows_only"]["ade_m"] / cv_mean for name, folds in held_out.items()
    }
    costs = {n: tick_cost(list(GRIDS), n) for n in (12, 50)}
    record = {
        "protocol": {
            "sets": SETS,
            "step_s": STEP_S,
            "observed": OBSERVED,
            "predicted": PREDICTED,
            "windows": windows,
            "cv_reproduces_reference": reproduced,
            "reference_cv": REFERENCE_CV,
        },
        "grids": GRIDS,
        "in_sample": {
            name: [
                {"parameters": GRIDS[name][i], **{s: {"ade_m": g[s][0], "fde_m": g[s][1]} for s in SETS}}
                for i, g in enumerate(grid)
            ]
            for name, grid in scores.items()
        },
        "held_out": held_out,
        "improvement_of_mean_ade_vs_linear": improvement,
        "improvement_of_mean_ade_vs_linear_windows_only": improvement_windows_only,
        "evaluation_seconds": seconds,
        "tick_cost_ms": costs,
        "run_seconds": time.perf_counter() - started,
    }
    Path(args.out).write_text(json.dumps(record, indent=2) + "\n")
    names = list(GRIDS)
    rows = [
        [s, str(windows[s])] + [f"{held_out[n][s]['ade_m']:.3f} / {held_out[n][s]['fde_m']:.3f}" for n in names]
        for s in SETS
    ]
    rows.append(
        ["mean", str(sum(windows.values()))]
        + [f"**{held_out[n]['mean']['ade_m']:.3f} / {held_out[n]['mean']['fde_m']:.3f}**" for n in names]
    )
    rows.append(
        ["mean ADE vs `linear`", ""]
        + ["baseline" if n == "linear" else f"{-100 * improvement[n]:+.1f} %" for n in names]
    )
    print(_table(rows, ["held-out set", "windows"] + [f"`{n}`" for n in names]))
    print()
    own = [
        [s]
        + [
            f"{held_out[n][s]['windows_only']['ade_m']:.3f} / {held_out[n][s]['windows_only']['fde_m']:.3f}"
            for n in names
        ]
        for s in SETS + ("mean",)
    ]
    print(_table(own, ["held-out set, each window its own track"] + [f"`{n}`" for n in names]))
    print()
    choice = [
        [f"`{n}`"] + [", ".join(f"{k}={v:g}" for k, v in held_out[n][s]["parameters"].items()) or "-" for s in SETS]
        for n in names
    ]
    print(_table(choice, ["predictor"] + [f"tuned without {s}" for s in SETS]))
    print()
    print(
        _table(
            [
                [f"`{n}`"] + [f"{costs[k][n]['observe_ms']:.2f} + {costs[k][n]['predict_ms']:.2f}" for k in (12, 50)]
                for n in names
            ],
            ["predictor", "12 tracks: observe + predict [ms]", "50 tracks: observe + predict [ms]"],
        )
    )
    print(
        f"\nconstant velocity reproduces the reference figures: {reproduced}; {record['run_seconds']:.0f} s; "
        f"wrote {args.out}"
    )


if __name__ == "__main__":
    main()
