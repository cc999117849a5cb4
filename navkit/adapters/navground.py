"""A navkit local planner as a navground behaviour (navground 0.7, ``navkit[navground]``).

navground finds this module through its entry-point group ``navground_behaviors``, so
that once navkit is installed beside navground an experiment YAML can give any agent::

    behavior:
      type: Navkit
      planner: enhanced        # a preset name or a composition file
    state_estimation:
      type: NavkitBounded      # neighbours with their agents' unique ids
      range: 5.0

``Navkit`` runs the composition's :class:`navkit.local_planner.LocalPlanner` once per
control step on what the agent perceives and commands its (v, omega) in the agent's
frame. Its robot is the agent: its radius, and the top speed and turn rate of its
kinematics (a two-wheel differential drive is the usual, ``2WDiff``), with the
acceleration limits of the behaviour's ``max_acceleration`` and
``max_angular_acceleration`` (navkit's defaults). navkit's predictors keep one track per
obstacle id, and navground's own ``Bounded`` state estimation gives every neighbour the
id of its agent's group (0 unless set), so ``NavkitBounded`` gives each neighbour its
agent's unique id instead.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from navkit.assembly.composition import load_composition
from navkit.assembly.loading import load_plugins
from navkit.local_planner import LocalPlanner
from navkit.plugin.obstacles import ObstacleObservations
from navkit.plugin.robot import RobotLimits, RobotState

try:
    import navground.core as core
    import navground.sim as sim
except ImportError as exc:  # pragma: no cover - the message is the point
    raise ImportError(
        'navkit.adapters.navground needs navground, the optional extra navkit[navground]: pip install ".[navground]" '
        "(from the checkout)"
    ) from exc


class NavkitBehavior(core.Behavior, name="Navkit"):  # type: ignore[misc]
    """A navkit composition (``planner``: a preset name or a composition file) driving a
    navground agent: each control step, the local planner's command from the agent's
    pose, twist, target point and neighbours."""

    def __init__(self, kinematics: Any = None, radius: float = 0.0) -> None:
        core.Behavior.__init__(self, kinematics, radius)
        self._state = core.GeometricState()
        self._planner_name = "enhanced"
        self._max_acceleration = RobotLimits.linear_acceleration
        self._max_angular_acceleration = RobotLimits.angular_acceleration
        self._planner: LocalPlanner | None = None
        self._time_s = 0.0

    def get_environment_state(self) -> Any:
        return self._state

    @property
    @core.register("enhanced", "navkit composition: a preset name or a composition file")
    def planner(self) -> str:
        return self._planner_name

    @planner.setter
    def planner(self, value: str) -> None:
        self._planner_name, self._planner = str(value), None

    @property
    @core.register(RobotLimits.linear_acceleration, "Bound on |dv/dt| [m/s^2]", core.schema.strict_positive)
    def max_acceleration(self) -> float:
        return self._max_acceleration

    @max_acceleration.setter
    def max_acceleration(self, value: float) -> None:
        self._max_acceleration, self._planner = float(value), None

    @property
    @core.register(RobotLimits.angular_acceleration, "Bound on |d omega/dt| [rad/s^2]", core.schema.strict_positive)
    def max_angular_acceleration(self) -> float:
        return self._max_angular_acceleration

    @max_angular_acceleration.setter
    def max_angular_acceleration(self, value: float) -> None:
        self._max_angular_acceleration, self._planner = float(value), None

    def _local_planner(self, time_step: float) -> LocalPlanner:
        if self._planner is None or self._planner.control_period_s != time_step:
            registry = load_plugins().registry
            limits = RobotLimits(
                radius_m=float(self.radius),
                v_min=0.0,
                v_max=float(self.kinematics.max_speed),
                omega_max=float(self.kinematics.max_angular_speed),
                linear_acceleration=self._max_acceleration,
                angular_acceleration=self._max_angular_acceleration,
            )
            self._planner = LocalPlanner(load_composition(self._planner_name, registry), registry, limits, time_step)
            self._planner.reset(None)
            self._time_s = 0.0
        return self._planner

    def compute_cmd_internal(self, time_step: float) -> Any:
        target = self.target.position
        if target is None:
            return core.Twist2((0.0, 0.0), 0.0, frame=core.Frame.relative)
        planner = self._local_planner(float(time_step))
        pose, twist = self.pose, self.twist.relative(self.pose)
        state = RobotState(
            float(pose.position[0]),
            float(pose.position[1]),
            float(pose.orientation),
            max(0.0, float(twist.velocity[0])),
            float(twist.angular_speed),
        )
        neighbors = self._state.neighbors
        observed = ObstacleObservations(
            np.array([n.id for n in neighbors], dtype=np.int64),
            np.array([n.position for n in neighbors], dtype=float).reshape(-1, 2),
            np.array([n.radius for n in neighbors], dtype=float),
            self._time_s,
        )
        decision = planner.plan(state, np.asarray(target, dtype=float), observed, now_s=self._time_s)
        self._time_s += float(time_step)
        v, omega = decision.command
        return core.Twist2((v, 0.0), omega, frame=core.Frame.relative)


class NavkitBoundedStateEstimation(sim.StateEstimation, name="NavkitBounded"):  # type: ignore[misc]
    """navground's ``Bounded`` state estimation (every other agent within ``range`` [m] is
    a neighbour) with each neighbour's ``id`` its agent's unique id, which navkit's
    predictors need to keep one track per obstacle."""

    def __init__(self, range: float = 1.0) -> None:  # noqa: A002 (navground's name)
        sim.StateEstimation.__init__(self)
        self._range = float(range)

    @property
    @sim.register(1.0, "Maximal range [m]", core.schema.strict_positive)
    def range(self) -> float:
        return self._range

    @range.setter
    def range(self, value: float) -> None:
        self._range = float(value)

    def update(self, agent: Any, world: Any, state: Any) -> None:
        here = np.asarray(agent.position, dtype=float)
        neighbors = []
        for other in world.agents:  # navground's world is a list of agents
            if other is agent:
                continue
            if math.dist(here, np.asarray(other.position, dtype=float)) - other.radius <= self._range:
                neighbors.append(core.Neighbor(other.position, other.radius, other.velocity, other._uid))
        state.neighbors = neighbors
