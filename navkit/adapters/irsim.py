"""ir-sim's robot driven by a navkit local planner (ir-sim 2.12, ``navkit[irsim]``).

ir-sim steps its world with ``env.step(action, action_id)``, a differential robot's
action being [v, omega], and exposes every object's state, velocity and shape, so a
navkit planner drives one of its robots from outside, with no plugin of ir-sim's::

    import irsim
    from navkit.adapters.irsim import IrsimDriver

    env = irsim.make("world.yaml", display=False)
    driver = IrsimDriver(env, "enhanced")
    while not env.done():
        driver.step()

Each step the driver reads the robot's pose, velocity and goal and every other object
(robots and obstacles) as a disc (its id, position and radius; an object of another
shape is refused, naming it), runs the local planner at ir-sim's ``step_time`` and
steps the world with the command. The robot's limits come from ir-sim's own: its radius,
``vel_max`` ([v, omega]), ``vel_min``'s v and ``acce`` ([dv/dt, d omega/dt]), so that
the planner's dynamic window is the set of commands ir-sim accepts unclipped.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from navkit.assembly.composition import load_composition
from navkit.assembly.loading import load_plugins
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import ConfigError
from navkit.local_planner import LocalPlanner
from navkit.plugin.explanation import Decision
from navkit.plugin.obstacles import ObstacleObservations
from navkit.plugin.robot import RobotLimits, RobotState

try:
    import irsim  # noqa: F401  (the extra is what this module is for)
except ImportError as exc:  # pragma: no cover - the message is the point
    raise ImportError(
        'navkit.adapters.irsim needs ir-sim, the optional extra navkit[irsim]: pip install ".[irsim]" '
        "(from the checkout)"
    ) from exc


def _column(value: Any) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(-1)


class IrsimDriver:
    """Drives robot ``robot_id`` of the ir-sim environment ``env`` with the navkit
    composition ``planner`` (a preset name or a composition file), one ir-sim step per
    :meth:`step`."""

    def __init__(
        self,
        env: Any,
        planner: str | Path = "enhanced",
        *,
        robot_id: int = 0,
        registry: ComponentRegistry | None = None,
    ) -> None:
        self.env, self.robot_id = env, robot_id
        robot = env.robot_list[robot_id]
        if getattr(robot, "shape", None) != "circle" or getattr(robot, "kinematics", None) != "diff":
            raise ConfigError(
                f"ir-sim robot {robot_id}",
                "",
                f"expected a differential-drive robot with a circle shape, found kinematics "
                f"{getattr(robot, 'kinematics', None)!r} and shape {getattr(robot, 'shape', None)!r}",
            )
        v_max, omega_max = _column(robot.vel_max)[:2]
        acceleration = _column(robot.info.acce)[:2]  # [m/s^2, rad/s^2]
        self.limits = RobotLimits(
            radius_m=float(robot.radius),
            v_min=max(0.0, float(_column(robot.vel_min)[0])),
            v_max=float(v_max),
            omega_max=float(omega_max),
            linear_acceleration=float(acceleration[0]),
            angular_acceleration=float(acceleration[1]),
        )
        registry = registry if registry is not None else load_plugins().registry
        self.period_s = float(env.step_time)
        self.planner = LocalPlanner(load_composition(planner, registry), registry, self.limits, self.period_s)
        self.planner.reset(None)
        self.ticks = 0

    def observations(self) -> ObstacleObservations:
        """Every object but the driven robot, each as a disc, at the current step."""
        others = [
            o for o in (*self.env.robot_list, *self.env.obstacle_list) if o is not self.env.robot_list[self.robot_id]
        ]
        for o in others:
            if getattr(o, "shape", None) != "circle":
                raise ConfigError(
                    f"ir-sim object {o.id}", "", f"navkit sees discs only; this one's shape is {o.shape!r}"
                )
        return ObstacleObservations(
            np.array([o.id for o in others], dtype=np.int64),
            np.array([_column(o.state)[:2] for o in others], dtype=float).reshape(-1, 2),
            np.array([o.radius for o in others], dtype=float),
            self.ticks * self.period_s,
        )

    def step(self) -> Decision:
        """Plan on the robot's view of this step and step ir-sim's world with the command."""
        robot = self.env.robot_list[self.robot_id]
        x, y, theta = _column(robot.state)[:3]
        v, omega = _column(robot.velocity)[:2]
        state = RobotState(float(x), float(y), float(theta), max(0.0, float(v)), float(omega))
        goal = _column(robot.goal)[:2]
        now = self.ticks * self.period_s
        decision = self.planner.plan(state, goal, self.observations(), now_s=now)
        command = np.array([[decision.command[0]], [decision.command[1]]])
        self.env.step(action=command, action_id=self.robot_id)
        self.ticks += 1
        return decision
