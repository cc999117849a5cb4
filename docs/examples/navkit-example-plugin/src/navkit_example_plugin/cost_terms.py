"""The ``smooth_turning`` cost term: a preference for keeping the turn rate steady.

A local planner chooses afresh every tick. When two candidates score almost alike, one
turning a little left and one a little right, the choice can flip between ticks and
the robot wobbles. This term charges each candidate for how much its turn rate
changes, from the rate the robot turns at now to the end of the horizon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navkit.plugin import CostTerm, TickContext, hookimpl


@dataclass(frozen=True)
class SmoothTurningCost(CostTerm):
    """Turn-rate change [rad/s]: how far each candidate's commanded turn rate moves over
    the horizon, from the robot's turn rate now, beyond a dead band.

    cost = max(0, |omega_0 - omega_now| + sum_h |omega_h - omega_(h-1)| - deadband_rad_s),
    with omega_now the robot's turn rate and omega_h the rate commanded during step h.
    A candidate that holds one command pays |omega - omega_now|; one that swings left
    then right pays for both swings.

    deadband_rad_s [rad/s]: this much change in all is free (noise in the measured turn
        rate, a correction too small to matter).
    """

    name = "smooth_turning"
    unit = "rad/s"
    span_floor = 0.05  # [rad/s]: differences below this are not worth a preference
    deadband_rad_s: float = 0.0

    def __post_init__(self) -> None:
        if not (self.deadband_rad_s >= 0 and math.isfinite(self.deadband_rad_s)):
            raise ValueError(f"deadband_rad_s must be a finite number >= 0, found {self.deadband_rad_s!r}")

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        turn = context.controls[:, :, 1]  # (K, H) [rad/s], row h held during step h
        now = np.full((turn.shape[0], 1), context.state.omega)  # (K, 1) [rad/s]
        change = np.abs(np.diff(turn, axis=1, prepend=now)).sum(axis=1)  # (K,) [rad/s]
        return np.maximum(0.0, change - self.deadband_rad_s)


@hookimpl
def register_cost_terms() -> list[type[CostTerm]]:
    return [SmoothTurningCost]
