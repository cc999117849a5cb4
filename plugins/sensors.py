"""Built-in sensors: ``perfect`` (the paper's ideal sensing) and the tracker-noise models
``gaussian`` (position noise), ``dropout`` (missed detections) and ``latency`` (delay).

Sensors chain in a scenario's ``[[sensors]]`` array, each taking the previous one's
output. The random ones draw only from the generator given to ``reset``, so one seed
gives one sequence of observations.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from numbers import Integral, Real

import numpy as np

from navkit.plugin import ObstacleObservations, Sensor, hookimpl


@dataclass(frozen=True)
class PerfectSensor(Sensor):
    """Reports every obstacle exactly where it is, with no delay."""

    name = "perfect"

    def sense(self, observations: ObstacleObservations) -> ObstacleObservations:
        return observations


def _is_number(value: object) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _require_rng(rng: np.random.Generator | None, name: str) -> np.random.Generator:
    if rng is None:
        raise RuntimeError(
            f"sensor {name!r}: sense() was called before reset(rng); "
            "the simulator resets every sensor before an episode"
        )
    return rng


@dataclass
class GaussianSensor(Sensor):
    """Adds zero-mean Gaussian noise of standard deviation ``sigma_m`` to each position.

    Each coordinate (x and y) of each obstacle's position gets its own independent draw on
    every tick; ids, radii and time_s pass through unchanged.
    """

    name = "gaussian"
    sigma_m: float = 0.05
    """[m] The standard deviation of the noise added to each coordinate of each position; 0 returns the
    input unchanged (and draws nothing). A finite number >= 0."""
    _rng: np.random.Generator | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (_is_number(self.sigma_m) and math.isfinite(self.sigma_m) and self.sigma_m >= 0):
            raise ValueError(f"sigma_m: expected a finite standard deviation >= 0 [m], found {self.sigma_m!r}")

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng

    def sense(self, observations: ObstacleObservations) -> ObstacleObservations:
        rng = _require_rng(self._rng, self.name)
        if self.sigma_m == 0:
            return observations
        noise = rng.normal(0.0, self.sigma_m, size=observations.positions.shape)
        return ObstacleObservations(
            observations.ids, observations.positions + noise, observations.radii, observations.time_s
        )


@dataclass
class DropoutSensor(Sensor):
    """Misses each detection independently with probability ``probability``.

    On every tick each obstacle of the input is dropped from the output with that
    probability, independently of the other obstacles and of earlier ticks (one uniform
    draw per input obstacle per tick); the survivors pass through unchanged, in order.
    """

    name = "dropout"
    probability: float = 0.1
    """The probability that a detection is missed, on each tick for each obstacle, from 0 (every detection
    kept) to 1 (every one dropped)."""
    _rng: np.random.Generator | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (_is_number(self.probability) and 0 <= self.probability <= 1):
            raise ValueError(f"probability: expected a number with 0 <= probability <= 1, found {self.probability!r}")

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng

    def sense(self, observations: ObstacleObservations) -> ObstacleObservations:
        rng = _require_rng(self._rng, self.name)
        # random() lies in [0, 1): probability 0 keeps every detection, 1 drops every one.
        keep = rng.random(len(observations)) >= self.probability
        if keep.all():
            return observations
        return ObstacleObservations(
            observations.ids[keep], observations.positions[keep], observations.radii[keep], observations.time_s
        )


@dataclass
class LatencySensor(Sensor):
    """Reports the observations of ``ticks`` ticks ago (a delay of ``ticks`` control periods).

    The delayed observations keep their original ``time_s`` (the instant they describe),
    so a predictor can see how old they are. Until ``ticks`` ticks of the episode have
    passed, the sensor reports the oldest observations it has, those of the episode's first
    tick. ``reset`` forgets the history.
    """

    name = "latency"
    ticks: int = 1
    """The delay, in ticks (control periods): the observations reported are those of this many ticks ago;
    0 reports the input unchanged. A whole number >= 0."""
    _history: deque[ObstacleObservations] = field(default_factory=deque, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.ticks, Integral) and not isinstance(self.ticks, bool) and self.ticks >= 0):
            raise ValueError(f"ticks: expected a whole number of ticks >= 0, found {self.ticks!r}")
        self._history = deque(maxlen=int(self.ticks) + 1)

    def reset(self, rng: np.random.Generator) -> None:
        self._history = deque(maxlen=int(self.ticks) + 1)

    def sense(self, observations: ObstacleObservations) -> ObstacleObservations:
        # The deque holds the last ticks + 1 inputs: its head is the input `ticks` ticks ago,
        # or the first of the episode while fewer have come.
        self._history.append(observations)
        return self._history[0]


@hookimpl
def register_sensors() -> list[type[Sensor]]:
    return [PerfectSensor, GaussianSensor, DropoutSensor, LatencySensor]
