"""A navkit plugin with one cost term, ``left_turn``: a bias towards turning left.

When an obstacle sits dead ahead, swerving left and swerving right often cost almost the
same, and the choice can flip from tick to tick. This term breaks the symmetry: it
charges each candidate for how far its rollout turns clockwise (to the right).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

import navkit


@dataclass(frozen=True)
class LeftTurnCost(navkit.CostTerm):
    """Right-turn penalty [rad]: how far each rollout turns clockwise beyond a dead band.

    cost = max(0, -(theta_H - theta_0) - deadband_rad), with theta_0 the robot's heading
    now and theta_H its heading at the rollout's end (unwrapped, so a candidate holding
    omega for a horizon T turns omega * T).

    deadband_rad [rad]: clockwise turns up to this angle are free.
    within_m [m]: only candidates whose rollout comes within this surface distance of an
        obstacle (at its current position) pay; others cost 0. inf: every candidate pays.
    """

    name = "left_turn"
    unit = "rad"
    deadband_rad: float = 0.0
    within_m: float = math.inf

    def __post_init__(self) -> None:
        if not (self.deadband_rad >= 0 and math.isfinite(self.deadband_rad)):
            raise ValueError(f"deadband_rad must be a finite number >= 0, found {self.deadband_rad!r}")
        if not self.within_m > 0:
            raise ValueError(f"within_m must be positive, found {self.within_m!r}")

    def cost(self, context: navkit.TickContext) -> NDArray[np.float64]:
        turned = context.final_poses[:, 2] - context.state.theta  # (K,) [rad], + is counter-clockwise
        cost = np.maximum(0.0, -turned - self.deadband_rad)  # (K,) [rad]
        # nearest_current: (K, H) least surface distance [m] per step; +inf with no obstacle.
        near = context.nearest_current.min(axis=1) <= self.within_m  # (K,) bool
        return np.where(near, cost, 0.0)


@navkit.hookimpl
def register_cost_terms() -> list[type[navkit.CostTerm]]:
    return [LeftTurnCost]
