"""Prediction accuracy against the true future: average and final displacement error.

For every tick of every trial, each predictor observes what the sensor chain reports and
predicts the tracks' positions along a horizon; wherever the true position exists at every
instant of the horizon, the displacement error is ``|predicted - true|``. ADE is its mean
over the horizon's instants, FDE its value at the last one; both are averaged over every
(tick, observed obstacle) pair evaluated, counting an obstacle once it has been observed on
at least ``warmup_ticks`` ticks (8 is the convention of pedestrian-prediction benchmarks).
The robot plays no part: obstacles move as the scenario's motion models say.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from navkit.assembly.composition import ComponentSpec
from navkit.assembly.parameters import build
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import NavkitError
from navkit.plugin.components import Predictor, Sensor
from navkit.plugin.obstacles import ObstacleObservations
from navkit.plugin.rollout import rollout_time_axis
from navkit.sim.motion import base_seed, generate_obstacle_motion, open_loop, trial_seed
from navkit.sim.scenario import Scenario
from navkit.sim.streams import sensor_key, stream


@dataclass(frozen=True)
class PredictionScore:
    """ADE and FDE [m] of one predictor over ``samples`` (tick, obstacle) pairs."""

    predictor: str
    ade_m: float
    fde_m: float
    samples: int

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready; ADE and FDE are null when nothing could be scored."""
        ade = None if self.samples == 0 else round(self.ade_m, 6)
        fde = None if self.samples == 0 else round(self.fde_m, 6)
        return {"predictor": self.predictor, "ade_m": ade, "fde_m": fde, "samples": self.samples}


def evaluate_predictors(
    scenario: Scenario,
    registry: ComponentRegistry,
    predictors: Sequence[ComponentSpec],
    *,
    trials: int = 1,
    seed: int | None = None,
    horizon_s: float = 2.0,
    step_s: float | None = None,
    warmup_ticks: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> list[PredictionScore]:
    """ADE/FDE of each predictor on ``trials`` trials of the scenario (seeds as in comparisons).

    step_s: spacing of the horizon's instants (default: the control period); both it and
    horizon_s must be whole multiples of the control period. progress: called after every
    scored tick with (ticks done, ticks in all trials) (:class:`navkit.experiments.progress.Progress`).

    Raises :class:`NavkitError` if a predictor has no (tick, obstacle) pair to score (a
    horizon longer than the episode, no obstacle, a warm-up longer than the episode):
    there is no ADE or FDE to give, and NaN would be mistaken for one.
    """
    dt = scenario.control_period_s
    step = dt if step_s is None else step_s
    try:
        axis = rollout_time_axis(horizon_s, step)
    except ValueError as exc:
        raise NavkitError(f"prediction horizon: {exc}") from None
    offsets = np.round(axis / dt).astype(int)
    if not np.allclose(offsets * dt, axis, atol=1e-9):
        raise NavkitError(f"horizon steps of {step} s are not whole control periods of {dt} s")
    labels = [spec.label for spec in predictors]
    if len(set(labels)) != len(labels):
        raise NavkitError(f"a predictor is named twice: {', '.join(labels)}")
    base = base_seed(scenario, seed, trials)
    totals = {spec.label: [0.0, 0.0, 0] for spec in predictors}
    obstacles = 0  # in the last trial's motion, for the message when nothing is scored
    per_trial = max(0, scenario.n_ticks + 1 - int(offsets[-1]))  # ticks whose whole horizon lies in the episode
    done = 0
    for trial in range(1, trials + 1):
        s = trial_seed(base, trial)
        motion = open_loop(
            scenario, generate_obstacle_motion(scenario, registry, s)
        )  # a reactive crowd without the robot
        obstacles = len(motion.ids)
        sensors: list[Sensor] = []
        for i, spec in enumerate(scenario.sensors):
            sensor = build(registry.get("sensor", spec.name).target, spec.params, scenario.source, spec.key_path)
            sensor.reset(stream(s, sensor_key(i)))
            sensors.append(sensor)
        models: list[tuple[str, Predictor]] = []
        for spec in predictors:
            model = build(registry.get("predictor", spec.name).target, spec.params, spec.key_path, spec.key_path)
            model.reset()
            if model.needs_truth:
                model.use_truth(motion)
            models.append((spec.label, model))
        ticks = motion.positions.shape[1]
        seen = np.zeros(len(motion.ids), dtype=np.int64)  # ticks on which each obstacle was observed
        for i in range(ticks - offsets[-1]):  # ticks whose whole horizon lies in the episode
            now = motion.times_s[i]
            present = np.isfinite(motion.positions[:, i, 0])
            observed = ObstacleObservations(
                motion.ids[present], motion.positions[present, i], motion.radii[present], now
            )
            for sensor in sensors:
                observed = sensor.sense(observed)
            future = motion.positions[:, i + offsets]  # (M, H, 2)
            observed_rows = np.searchsorted(motion.ids, observed.ids)
            seen[observed_rows] += 1
            for label, model in models:
                model.observe(observed)
                if len(observed) == 0:
                    continue
                prediction = model.predict(now + axis)
                rows = np.searchsorted(motion.ids, prediction.ids[: len(observed)])
                truth = future[rows]
                error = np.hypot(*(prediction.positions[: len(observed)] - truth).transpose(2, 0, 1))  # (N, H)
                valid = np.all(np.isfinite(error), axis=1) & (seen[rows] >= warmup_ticks)
                totals[label][0] += float(error[valid].mean(axis=1).sum())
                totals[label][1] += float(error[valid, -1].sum())
                totals[label][2] += int(valid.sum())
            done += 1
            if progress is not None:
                progress(done, trials * per_trial)
    unscored = [label for label, (_, _, n) in totals.items() if n == 0]
    if unscored:
        raise NavkitError(
            f"prediction accuracy of {', '.join(unscored)} on {scenario.source}: expected at least one (tick, "
            "obstacle) pair to score, "
            f"found none in {trials} trial{'s' if trials != 1 else ''} (ticks whose whole {horizon_s:g} s horizon "
            "lies within the motion: "
            f"{max(0, scenario.n_ticks + 1 - int(offsets[-1]))} of {scenario.n_ticks + 1}; obstacles: {obstacles}; "
            f"warm-up: {warmup_ticks} ticks): shorten the horizon or the warm-up, or give the scenario obstacles"
        )
    return [PredictionScore(label, ade / n, fde / n, n) for label, (ade, fde, n) in totals.items()]
