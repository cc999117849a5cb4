"""The field's robot baselines as selectors: the robot as an agent of a crowd model.

``orca`` is the robot as an ORCA agent (van den Berg et al. 2011, RVO2 through pyrvo), as
CrowdNav's ORCA baseline runs it (``crowd_sim/envs/policy/orca.py``); ``social_force`` is
the robot as a pedestrian of the social force model (Helbing and Molnar 1995, through
pysocialforce), with the parameters of navkit's ``social_force`` crowd. Each tick the
model gives the robot a holonomic velocity (vx, vy) [m/s], and the velocity is turned
into a unicycle command inside the dynamic window (:func:`unicycle_command`): turn
toward its direction, as fast as the window allows, and drive the part of its speed
that lies along the robot's heading.

Both need the optional extra ``navkit[crowd]``. They read the obstacles' current
positions and velocities from the composition's predictor (velocity: the prediction's
first step, so ``linear`` gives the last two observations' velocity), ignore the cost
terms' values (the composition still computes them, for the explanation), and command
a velocity of their own (``Selection.index`` -1), clipped to what the admissible
candidates span, so that constraints in the composition still bound them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navkit.plugin import (
    CandidateEvaluation,
    Fallback,
    ManoeuvrePolicy,
    Selection,
    Selector,
    TickContext,
    hookimpl,
    wrap_angle,
)
from navkit_builtins.crowds import (
    SampledWalls,
    SocialForce,
    import_extra,
    import_pysocialforce,
    social_force_simulator,
    wall_points,
)
from navkit_builtins.selectors import nothing_admissible, weighted_total


def obstacle_velocities(context: TickContext) -> NDArray[np.float64]:
    """(N, 2) [m/s] each tracked obstacle's velocity now, as its predictor sees it: the
    displacement from its position now to its predicted position at the first rollout
    instant, over that instant."""
    if len(context.obstacles.ids) == 0:
        return np.zeros((0, 2))
    step = context.prediction.positions[:, 0, :] - context.obstacles.positions
    return step / float(context.time_axis[0])


def preferred_velocity(context: TickContext, speed_m_s: float) -> NDArray[np.float64]:
    """(2,) [m/s] toward the goal at ``speed_m_s``, or the offset itself when the goal is
    nearer than ``speed_m_s`` x 1 s (CrowdNav's rule: a unit vector when farther than 1 m)."""
    offset = context.goal - np.array([context.state.x, context.state.y])
    distance = float(np.hypot(*offset))
    if distance <= speed_m_s:
        return offset
    return offset / distance * speed_m_s


def clip_to_admissible(
    context: TickContext, v: float, omega: float, admissible: NDArray[np.bool_]
) -> tuple[float, float]:
    """(v [m/s], omega [rad/s]) each clipped to the range the admissible candidates' first
    commands span (the dynamic window, when every candidate is admissible)."""
    commands = context.candidates[admissible]
    low, high = commands.min(axis=0), commands.max(axis=0)
    return float(np.clip(v, low[0], high[0])), float(np.clip(omega, low[1], high[1]))


def unicycle_command(
    context: TickContext, velocity: NDArray[np.float64], admissible: NDArray[np.bool_]
) -> tuple[float, float]:
    """The unicycle command (v [m/s], omega [rad/s]) for a holonomic ``velocity`` (2,):
    omega turns the robot toward the velocity's direction within one control period, v
    is the velocity's component along the robot's heading (never negative), each clipped
    by :func:`clip_to_admissible`. A velocity of zero keeps the heading."""
    speed = float(np.hypot(*velocity))
    theta = context.state.theta
    error = wrap_angle(math.atan2(float(velocity[1]), float(velocity[0])) - theta) if speed > 0 else 0.0
    period = context.control_period_s or float(context.time_axis[0])
    return clip_to_admissible(context, speed * max(math.cos(error), 0.0), error / period, admissible)


@dataclass(frozen=True)
class AgentSelector(Selector):
    """What the agent selectors share (``orca``, ``social_force``, and ``navground`` in
    :mod:`navkit_builtins.navground_selectors`): the preferred speed, the fallback, and how
    the model's command becomes the tick's selection."""

    preferred_speed_m_s: float | None = None
    """[m/s] The speed the robot would like to walk at, toward the goal; None: the robot's ``v_max``. Finite,
    > 0."""
    fallback: Fallback = "escape"
    """What to do when no candidate is admissible (only a composition with constraints has any to reject): as
    for ``dwa`` (:mod:`navkit.plugin.fallback`)."""
    manoeuvre: ManoeuvrePolicy = ManoeuvrePolicy()
    """The ``"manoeuvre"`` fallback's policy, as for ``dwa``; read only with ``fallback = "manoeuvre"``."""

    def __post_init__(self) -> None:
        speed = self.preferred_speed_m_s
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"preferred_speed_m_s must be a finite number > 0 or left out, found {speed!r}")

    def speed(self, context: TickContext) -> float:
        """[m/s] the preferred speed of this tick's robot."""
        return self.preferred_speed_m_s if self.preferred_speed_m_s is not None else context.limits.v_max

    def agent_velocity(self, context: TickContext) -> NDArray[np.float64]:
        """(2,) [m/s] the holonomic velocity the model gives the robot this tick."""
        raise NotImplementedError

    def agent_command(self, context: TickContext, admissible: NDArray[np.bool_]) -> tuple[float, float]:
        """(v [m/s], omega [rad/s]) of this tick: :meth:`agent_velocity` as a unicycle
        command (:func:`unicycle_command`); a model that gives a unicycle command itself
        overrides this instead."""
        velocity = self.agent_velocity(context)
        if not np.isfinite(velocity).all():
            raise FloatingPointError(f"{self.name}: the model gave the robot the velocity {velocity.tolist()}")
        return unicycle_command(context, velocity, admissible)

    def select(self, context: TickContext, evaluation: CandidateEvaluation) -> Selection:
        admissible = evaluation.admissible
        if not admissible.any():
            return nothing_admissible(self.fallback, self.manoeuvre, context, evaluation)
        normalised, total = weighted_total(evaluation, "minmax")
        command = self.agent_command(context, admissible)
        sequence = np.tile(np.array(command, dtype=float), (len(context.time_axis), 1))
        return Selection(-1, command, False, normalised, total, control_sequence=sequence)


@dataclass(frozen=True)
class OrcaSelector(AgentSelector):
    """The robot as an ORCA agent (van den Berg et al. 2011; RVO2 through pyrvo), as
    CrowdNav's ORCA baseline: each tick one RVO2 step of the robot and every tracked
    obstacle, the robot preferring the goal's direction at its preferred speed, each
    obstacle at its current velocity and preferring to stand (CrowdNav knows no human's
    goal); the robot's new velocity, turned into a unicycle command, is commanded.
    Needs navkit[crowd]."""

    name = "orca"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    time_horizon_s: float = 5.0
    """[s] How far ahead the robot's velocity keeps clear of the obstacles (CrowdNav: 5); finite, > 0."""
    neighbor_distance_m: float = 10.0
    """[m] It considers the obstacles within this distance (CrowdNav: 10); finite, > 0."""
    max_neighbors: int = 10
    """And at most this many of them, the nearest (CrowdNav: 10); >= 1."""
    safety_space_m: float = 0.0
    """[m] Added to every radius, the robot's and the obstacles', beside RVO2's own 0.01 m (CrowdNav: 0);
    finite, >= 0."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("time_horizon_s", "neighbor_distance_m"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be a finite number > 0, found {value!r}")
        if isinstance(self.max_neighbors, bool) or not (
            isinstance(self.max_neighbors, int) and self.max_neighbors >= 1
        ):
            raise ValueError(f"max_neighbors must be an integer >= 1, found {self.max_neighbors!r}")
        if not (math.isfinite(self.safety_space_m) and self.safety_space_m >= 0):
            raise ValueError(f"safety_space_m must be a finite number >= 0, found {self.safety_space_m!r}")

    def agent_velocity(self, context: TickContext) -> NDArray[np.float64]:
        pyrvo = import_extra("pyrvo", f"selector {self.name!r}")
        sim = pyrvo.RVOSimulator()
        sim.set_time_step(context.control_period_s or float(context.time_axis[0]))
        params = (self.neighbor_distance_m, self.max_neighbors, self.time_horizon_s, self.time_horizon_s)
        state, grow = context.state, 0.01 + self.safety_space_m
        speed = self.speed(context)
        sim.add_agent((state.x, state.y), *params, context.limits.radius_m + grow, speed)
        sim.set_agent_velocity(0, (state.v * math.cos(state.theta), state.v * math.sin(state.theta)))
        sim.set_agent_pref_velocity(0, tuple(preferred_velocity(context, speed)))
        # RVO2 takes its agents one at a time: this loop over the obstacles is its API's.
        velocities = obstacle_velocities(context)
        for position, radius, velocity in zip(
            context.obstacles.positions, context.obstacles.radii, velocities, strict=True
        ):
            agent = sim.add_agent(
                tuple(position), *params, float(radius) + grow, max(speed, float(np.hypot(*velocity)))
            )
            sim.set_agent_velocity(agent, tuple(velocity))
            sim.set_agent_pref_velocity(agent, (0.0, 0.0))
        sim.do_step()
        new = sim.get_agent_velocity(0)
        return np.array([new.x, new.y], dtype=float)


@dataclass(frozen=True)
class SocialForceSelector(AgentSelector):
    """The robot as a pedestrian of the social force model (Helbing and Molnar 1995,
    through pysocialforce), with the forces of navkit's ``social_force`` crowd: each tick
    one step of the model, the robot walking to the goal at its preferred speed, each
    tracked obstacle walking on at its current velocity, the walls of the static geometry
    pushing; the robot's new velocity, turned into a unicycle command, is commanded.
    Needs navkit[crowd]."""

    name = "social_force"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    relaxation_time_s: float = SocialForce.relaxation_time_s
    """[s] How fast the robot takes up its preferred velocity (the crowd's default); finite, > 0."""
    social_factor: float = SocialForce.social_factor
    """Strength of the obstacles' repulsion (the crowd's default); finite, >= 0."""
    wall_factor: float = SocialForce.wall_factor
    """Strength of the walls' repulsion (the crowd's default); finite, >= 0."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (math.isfinite(self.relaxation_time_s) and self.relaxation_time_s > 0):
            raise ValueError(f"relaxation_time_s must be a finite number > 0, found {self.relaxation_time_s!r}")
        for key in ("social_factor", "wall_factor"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{key} must be a finite number >= 0, found {value!r}")

    def agent_velocity(self, context: TickContext) -> NDArray[np.float64]:
        psf = import_pysocialforce(f"selector {self.name!r}")
        dt = context.control_period_s or float(context.time_axis[0])
        state, speed = context.state, self.speed(context)
        positions = np.vstack([[state.x, state.y], context.obstacles.positions])
        velocities = np.vstack(
            [[state.v * math.cos(state.theta), state.v * math.sin(state.theta)], obstacle_velocities(context)]
        )
        obstacle_speed = np.hypot(*velocities[1:].T)
        ahead = positions[1:] + np.where(obstacle_speed[:, None] > 0, velocities[1:], [1.0, 0.0])  # walking on
        # pysocialforce stops a pedestrian within 0.5 m of its goal: the robot's goal is put
        # at least 1 m away, in the goal's direction, so that only navkit decides arrival.
        offset = context.goal - positions[0]
        distance = float(np.hypot(*offset))
        goal = positions[0] + (offset / distance * max(distance, 1.0) if distance > 0 else 0.0)
        radii = np.concatenate([[context.limits.radius_m], context.obstacles.radii])
        sim = social_force_simulator(
            psf,
            np.column_stack([positions, velocities, np.vstack([goal, ahead])]),
            dt,
            float(radii.max()),
            self.relaxation_time_s,
            self.social_factor,
            self.wall_factor,
            f"selector {self.name!r}",
        )
        if context.static_geometry is not None:
            sim.env = SampledWalls(wall_points(None, context.static_geometry, 0.1))
        sim.peds.initial_speeds = np.concatenate([[speed], obstacle_speed])
        sim.peds.update(sim.peds.state, [])
        with np.errstate(divide="ignore", invalid="ignore"):  # its speed cap divides by a zero speed, then zeroes it
            sim.step_once()
        return np.array(sim.peds.state[0, 2:4], dtype=float)


@hookimpl
def register_selectors() -> list[type[Selector]]:
    return [OrcaSelector, SocialForceSelector]
