"""Built-in constraints: ``collision`` (current positions) and ``predicted_collision``
(predicted positions, time-aligned: the modified dynamic window of Hahn 2025, Eq. 5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

import navkit
from navkit.components import Constraint, ConstraintResult
from navkit.context import TickContext


def first_contact(
    nearest: NDArray[np.float64], distance: NDArray[np.float64], margin_m: float, context: TickContext
) -> ConstraintResult:
    """Reject candidates whose rollout comes within ``margin_m`` of an obstacle's surface.

    nearest: (K, H) least surface distance [m] over obstacles per rollout step.
    distance: (K, H, N) the surface distances it was taken from (read only for the
    rejected candidates, to name the obstacle).
    A candidate is admissible iff every step's distance exceeds ``margin_m`` (the paper:
    centre distance > r_robot + r_obs, i.e. margin 0).
    """
    k = nearest.shape[0]
    touching = nearest <= margin_m  # (K, H)
    admissible = ~touching.any(axis=1)
    first_step = np.argmax(touching, axis=1)  # (K,)
    time_s = np.where(admissible, np.nan, context.time_axis[first_step])
    obstacle_id = np.full(k, -1, dtype=np.int64)
    rejected = np.flatnonzero(~admissible)
    if rejected.size:
        row = np.argmin(distance[rejected, first_step[rejected], :], axis=1)
        obstacle_id[rejected] = context.obstacles.ids[row]
    return ConstraintResult(admissible, time_s, obstacle_id)


def _check_margin(margin_m: float) -> None:
    if not (margin_m >= 0 and math.isfinite(margin_m)):
        raise ValueError(f"margin_m must be a finite number >= 0, found {margin_m!r}")


@dataclass(frozen=True)
class CollisionConstraint(Constraint):
    """Rejects rollouts that touch an obstacle at its *current* position (conventional DWA).

    margin_m: extra clearance [m] required beyond contact (0 = the paper's test).
    """

    name = "collision"
    rejection = "rollout touches obstacle {obstacle_id} (at its current position) at t+{time_s:.2f} s"
    margin_m: float = 0.0

    def __post_init__(self) -> None:
        _check_margin(self.margin_m)

    def evaluate(self, context: TickContext) -> ConstraintResult:
        return first_contact(context.nearest_current, context.distance_to_current, self.margin_m, context)


@dataclass(frozen=True)
class PredictedCollisionConstraint(Constraint):
    """Rejects rollouts that touch an obstacle's *predicted* position at the same instant
    (Hahn 2025, Eq. 5, evaluated at every rollout step).

    margin_m: extra clearance [m] required beyond contact (0 = the paper's test).
    """

    name = "predicted_collision"
    rejection = "rollout touches the predicted position of obstacle {obstacle_id} at t+{time_s:.2f} s"
    margin_m: float = 0.0

    def __post_init__(self) -> None:
        _check_margin(self.margin_m)

    def evaluate(self, context: TickContext) -> ConstraintResult:
        return first_contact(context.nearest_predicted, context.distance_to_predicted, self.margin_m, context)


@navkit.hookimpl
def register_constraints() -> list[type[Constraint]]:
    return [CollisionConstraint, PredictedCollisionConstraint]
