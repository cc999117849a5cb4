"""Built-in sensor ``perfect``: observations are the truth (the paper's ideal sensing)."""

from __future__ import annotations

from dataclasses import dataclass

import navkit
from navkit.components import Sensor
from navkit.obstacles import ObstacleObservations


@dataclass(frozen=True)
class PerfectSensor(Sensor):
    """Reports every obstacle exactly where it is, with no delay."""

    name = "perfect"

    def sense(self, observations: ObstacleObservations) -> ObstacleObservations:
        return observations


@navkit.hookimpl
def register_sensors() -> list[type[Sensor]]:
    return [PerfectSensor]
