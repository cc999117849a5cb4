"""Built-in static-map components: ``static_collision`` (a constraint) and
``static_clearance`` (a cost term), both on shapely's vectorised distance from every
rollout step's swept segment to the scenario's static geometry (walls, boxes)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

import navkit
from navkit.components import Constraint, ConstraintResult, CostTerm
from navkit.context import TickContext
from navkit_builtins.cost_terms import exponential_proximity


@dataclass(frozen=True)
class StaticCollisionConstraint(Constraint):
    """Rejects rollouts whose swept path comes within ``margin_m`` [m] of static geometry
    (the robot's surface touching a wall at 0). Admits everything when there is none."""

    name = "static_collision"
    static = True
    rejection = "rollout touches static geometry by t+{time_s:.2f} s"
    margin_m: float = 0.0

    def __post_init__(self) -> None:
        if not (self.margin_m >= 0 and math.isfinite(self.margin_m)):
            raise ValueError(f"margin_m must be a finite number >= 0, found {self.margin_m!r}")

    def evaluate(self, context: TickContext) -> ConstraintResult:
        touching = context.static_sweep_distance <= self.margin_m  # (K, H)
        admissible = ~touching.any(axis=1)
        first = np.argmax(touching, axis=1)
        time_s = np.where(admissible, np.nan, context.time_axis[first])
        return ConstraintResult(admissible, time_s, np.full(len(admissible), -1, dtype=np.int64))


@dataclass(frozen=True)
class StaticClearanceCost(CostTerm):
    """exp(gain (d_safe - s)), s the least distance [m] between the robot's surface and the
    static geometry along the rollout; 0 without static geometry. gain [1/m]."""

    name = "static_clearance"
    span_floor = 1.0  # the cost at s = d_safe
    gain: float = 5.0

    def __post_init__(self) -> None:
        if not (self.gain > 0 and math.isfinite(self.gain)):
            raise ValueError(f"gain must be a finite positive number, found {self.gain!r}")

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        return exponential_proximity(context.static_sweep_distance.min(axis=1), context.d_safe, self.gain)


@navkit.hookimpl
def register_constraints() -> list[type[Constraint]]:
    return [StaticCollisionConstraint]


@navkit.hookimpl
def register_cost_terms() -> list[type[CostTerm]]:
    return [StaticClearanceCost]
