"""navground's behaviours as navkit selectors: ``navground`` runs HL, ORCA, HRVO or
SocialForce (navground 0.7, C++ core with Python bindings) as the robot's policy in any
navkit scenario.

Each tick a fresh navground behaviour of the chosen type is given the robot's pose and
twist, an ``Ahead`` kinematics with the robot's top speed and turn rate (a unicycle that
only drives forward, as navkit's robot), the goal as its target point and every tracked
obstacle as a neighbour (position, radius and the predictor's velocity). Its command,
taken in the robot's own frame, is (v, omega), clipped as the other agent selectors clip
theirs (:mod:`navkit_builtins.agent_selectors`). Needs the optional extra
``navkit[navground]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from navkit.plugin import Selector, TickContext, hookimpl
from navkit_builtins.agent_selectors import AgentSelector, clip_to_admissible, obstacle_velocities
from navkit_builtins.crowds import import_extra

#: navground's behaviours that take a geometric state, by their registered names.
BEHAVIORS = ("HL", "ORCA", "HRVO", "SocialForce")


@dataclass(frozen=True)
class NavgroundSelector(AgentSelector):
    """A navground behaviour (HL, ORCA, HRVO or SocialForce; navground 0.7) as the robot's
    policy: each tick a fresh behaviour of that type, given the robot, the goal and the
    tracked obstacles, computes the command, clipped to what the admissible candidates
    span. Needs navkit[navground]."""

    name = "navground"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    behavior: Literal["HL", "ORCA", "HRVO", "SocialForce"] = "HL"
    """navground's behaviour: ``"HL"`` (Guzzi et al. 2013), ``"ORCA"``, ``"HRVO"`` or ``"SocialForce"``, each
    with navground's defaults."""
    horizon_s: float = 5.0
    """[s] The behaviour's horizon (navground's ``horizon``, its default); finite, > 0."""
    safety_margin_m: float = 0.0
    """[m] The behaviour's safety margin to every obstacle (navground's ``safety_margin``, its default); finite,
    >= 0."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.behavior not in BEHAVIORS:
            raise ValueError(f"behavior must be one of {', '.join(BEHAVIORS)}, found {self.behavior!r}")
        if not (math.isfinite(self.horizon_s) and self.horizon_s > 0):
            raise ValueError(f"horizon_s must be a finite number > 0, found {self.horizon_s!r}")
        if not (math.isfinite(self.safety_margin_m) and self.safety_margin_m >= 0):
            raise ValueError(f"safety_margin_m must be a finite number >= 0, found {self.safety_margin_m!r}")

    def agent_command(self, context: TickContext, admissible: NDArray[np.bool_]) -> tuple[float, float]:
        core: Any = import_extra("navground.core", f"selector {self.name!r}", extra="navground")
        kinematics: Any = import_extra("navground.core.kinematics", f"selector {self.name!r}", extra="navground")
        limits, state = context.limits, context.state
        behavior = core.Behavior.make_type(self.behavior)
        behavior.kinematics = kinematics.AheadKinematics(limits.v_max, limits.omega_max)
        behavior.radius = limits.radius_m
        behavior.horizon = self.horizon_s
        behavior.safety_margin = self.safety_margin_m
        behavior.optimal_speed = self.speed(context)
        behavior.pose = core.Pose2((state.x, state.y), state.theta)
        behavior.twist = core.Twist2((state.v * math.cos(state.theta), state.v * math.sin(state.theta)), state.omega)
        behavior.target = core.Target.Point(tuple(context.goal), 0.0)
        # navground takes its neighbours as a list of objects: one per obstacle.
        behavior.environment_state.neighbors = [
            core.Neighbor(tuple(p), float(r), tuple(v), int(i))
            for p, r, v, i in zip(
                context.obstacles.positions,
                context.obstacles.radii,
                obstacle_velocities(context),
                context.obstacles.ids,
                strict=True,
            )
        ]
        period = context.control_period_s or float(context.time_axis[0])
        twist = behavior.compute_cmd(period, frame=core.Frame.relative)
        command = np.array([float(twist.velocity[0]), float(twist.angular_speed)])
        if not np.isfinite(command).all():
            raise FloatingPointError(f"navground's {self.behavior} gave the robot the command {command.tolist()}")
        return clip_to_admissible(context, float(command[0]), float(command[1]), admissible)


@hookimpl
def register_selectors() -> list[type[Selector]]:
    return [NavgroundSelector]
