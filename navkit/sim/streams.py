"""The random streams of a trial, written once.

Every random draw of a trial comes from a stream keyed ``[seed, *key]``
(``numpy.random.SeedSequence``), so a trial's obstacles and sensors are the same for every
planner, and one part's draws never shift another's:

- ``[seed, g, 0]``: where obstacle group ``g`` starts (its spawn);
- ``[seed, g, 1]``: how obstacle group ``g`` moves (its motion model, reactive or not);
- ``[seed, 1000 + s]``: sensor ``s`` of the scenario's sensor chain.
"""

from __future__ import annotations

import numpy as np

#: The last key of a group's spawn stream and of its motion stream.
SPAWN, MOTION = 0, 1
#: Sensor ``s``'s stream is keyed ``1000 + s``, clear of every obstacle group's.
SENSOR_KEYS_FROM = 1000


def spawn_key(group: int) -> tuple[int, int]:
    """The key of obstacle group ``group``'s spawn stream."""
    return (group, SPAWN)


def motion_key(group: int) -> tuple[int, int]:
    """The key of obstacle group ``group``'s motion stream."""
    return (group, MOTION)


def sensor_key(sensor: int) -> tuple[int]:
    """The key of the stream of sensor ``sensor`` (its index in the sensor chain)."""
    return (SENSOR_KEYS_FROM + sensor,)


def stream(seed: int, key: tuple[int, ...]) -> np.random.Generator:
    """The generator of stream ``[seed, *key]``."""
    return np.random.default_rng(np.random.SeedSequence([seed, *key]))
