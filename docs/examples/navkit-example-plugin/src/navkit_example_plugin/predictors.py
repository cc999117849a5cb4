"""The ``damped_velocity`` predictor: constant velocity that dies away.

Pedestrians stop, turn and give way; a straight line held for the whole horizon
overstates how far they get. This predictor starts like constant velocity and lets the
velocity decay, so an obstacle never travels further than its speed times ``tau_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from navkit.plugin import ObstacleObservations, Prediction, Predictor, hookimpl


@dataclass
class DampedVelocityPredictor(Predictor):
    """Constant velocity decaying with time constant ``tau_s``: an obstacle moving at v
    [m/s] travels tau_s (1 - exp(-t / tau_s)) v in the time t [s] after its latest
    observation, never more than tau_s v.

    The velocity is the displacement between an obstacle's last two observations over
    the time between them; an obstacle seen for the first time is taken to be still.
    The tracks are the latest observation's obstacles: a missed detection is not coasted.

    tau_s [s]: the velocity's time constant; by t = tau_s, 63 % of the distance it will
        ever cover is covered.
    max_speed_m_s [m/s]: faster estimates are scaled down to this speed, so a detection
        that jumps between ticks does not become a sprint.
    """

    name = "damped_velocity"
    tau_s: float = 1.0
    max_speed_m_s: float = 3.0
    _latest: ObstacleObservations | None = field(default=None, init=False, repr=False)
    _velocities: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)), init=False, repr=False)

    def __post_init__(self) -> None:
        for key in ("tau_s", "max_speed_m_s"):
            value = getattr(self, key)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite number > 0, found {value!r}")

    def reset(self) -> None:
        self._latest, self._velocities = None, np.zeros((0, 2))

    def observe(self, observations: ObstacleObservations) -> None:
        previous = self._latest
        if previous is not None and observations.time_s < previous.time_s:
            raise ValueError(
                f"observations at t={observations.time_s} s are older than the previous ones at t={previous.time_s} s"
            )
        velocities = np.zeros((len(observations), 2))  # (N, 2) [m/s]
        if previous is not None and observations.time_s > previous.time_s:
            _, now_i, before_i = np.intersect1d(observations.ids, previous.ids, return_indices=True)
            gap = observations.time_s - previous.time_s  # [s]
            velocities[now_i] = (observations.positions[now_i] - previous.positions[before_i]) / gap
            speed = np.hypot(velocities[:, 0], velocities[:, 1])  # (N,) [m/s]
            velocities *= (self.max_speed_m_s / np.maximum(speed, self.max_speed_m_s))[:, None]
        self._latest, self._velocities = observations, velocities

    def _positions_at(self, times_s: NDArray[np.float64]) -> NDArray[np.float64]:
        latest = self._require()
        ahead = np.asarray(times_s, dtype=float) - latest.time_s  # (H,) [s]
        travelled = -self.tau_s * np.expm1(-ahead / self.tau_s)  # (H,) [s]: tau_s (1 - exp(-t / tau_s))
        return latest.positions[:, None, :] + travelled[None, :, None] * self._velocities[:, None, :]  # (N, H, 2) [m]

    def _require(self) -> ObstacleObservations:
        if self._latest is None:
            raise RuntimeError(f"predictor {self.name!r}: asked to predict before any observation")
        return self._latest

    def tracked(self, now_s: float) -> ObstacleObservations:
        latest = self._require()
        return ObstacleObservations(latest.ids, self._positions_at(np.array([now_s]))[:, 0], latest.radii, now_s)

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        return Prediction(self._require().ids, np.asarray(times_s, dtype=float), self._positions_at(times_s))


@hookimpl
def register_predictors() -> list[type[Predictor]]:
    return [DampedVelocityPredictor]
