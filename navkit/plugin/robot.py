"""The robot: its limits and its state. A differential drive treated as a unicycle."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class RobotLimits:
    """Physical limits of a differential-drive robot.

    Attributes
    ----------
    radius_m: robot disc radius [m].
    v_min, v_max: forward speed bounds [m/s]; ``v_min = 0`` forbids reversing.
    omega_max: turn-rate bound [rad/s]; the turn rate lies in [-omega_max, omega_max].
    linear_acceleration: bound on |dv/dt| [m/s^2], used for speeding up and for braking.
    angular_acceleration: bound on |d omega/dt| [rad/s^2].
    safety_distance_m: d_safe of the cost terms [m]; ``None`` means the paper's v_max / 4.

    The defaults are Table 1 of Hahn 2025 (radius 0.1 m, 1.5 m/s, 1 rad/s); the paper
    gives no accelerations, so 1.5 m/s^2 (full speed in one second) and 3 rad/s^2 are
    navkit's documented choice (docs/paper-notes.md).
    """

    radius_m: float = 0.1
    v_min: float = 0.0
    v_max: float = 1.5
    omega_max: float = 1.0
    linear_acceleration: float = 1.5
    angular_acceleration: float = 3.0
    safety_distance_m: float | None = None

    def __post_init__(self) -> None:
        for key in ("radius_m", "v_max", "omega_max", "linear_acceleration", "angular_acceleration"):
            value = getattr(self, key)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"RobotLimits.{key}: expected a finite positive value, found {value!r}")
        if not (math.isfinite(self.v_min) and self.v_min <= self.v_max):
            raise ValueError(
                f"RobotLimits.v_min: expected a finite value at most v_max ({self.v_max}), found {self.v_min!r}"
            )
        if self.safety_distance_m is not None and not (
            self.safety_distance_m > 0 and math.isfinite(self.safety_distance_m)
        ):
            raise ValueError(
                "RobotLimits.safety_distance_m: expected a finite positive value or None, "
                f"found {self.safety_distance_m!r}"
            )

    @property
    def d_safe(self) -> float:
        """Safety distance d_safe [m]: ``safety_distance_m``, or v_max / 4 (Hahn 2025, Eq. 9)."""
        return self.safety_distance_m if self.safety_distance_m is not None else self.v_max / 4.0


@dataclass(frozen=True)
class RobotState:
    """Pose and velocity of the robot at one instant.

    x, y [m], theta [rad] (heading, counter-clockwise from +x), v [m/s], omega [rad/s].
    """

    x: float
    y: float
    theta: float
    v: float = 0.0
    omega: float = 0.0

    def __post_init__(self) -> None:
        for key in ("x", "y", "theta", "v", "omega"):
            value = getattr(self, key)
            if not math.isfinite(value):
                raise ValueError(f"RobotState.{key}: expected a finite number, found {value!r}")

    @property
    def position(self) -> NDArray[np.float64]:
        """(2,) x, y [m]."""
        return np.array([self.x, self.y])

    @property
    def pose(self) -> NDArray[np.float64]:
        """(3,) x [m], y [m], theta [rad]."""
        return np.array([self.x, self.y, self.theta])
