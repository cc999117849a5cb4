"""CrowdNav's circle crossing (Chen et al. 2019, github.com/vita-epfl/CrowdNav), drawn and
moved as CrowdNav's simulator does (``crowd_sim/envs/crowd_sim.py``,
``crowd_sim/envs/policy/orca.py``), as the reactive motion model
``crowdnav_circle_crossing``.

**Starts** (``generate_circle_crossing_human``), human by human: an angle uniform in [0,
2 pi), a point on the circle of ``circle_radius_m`` at that angle, moved by a noise
uniform in [-v_pref / 2, v_pref / 2) on each axis; drawn again while it lies within (its
radius + the other's radius + ``discomfort_m``) of the robot's or an earlier human's
position or goal. A human's goal is the point opposite, -start. The three uniforms of a
draw come in CrowdNav's order (angle, x noise, y noise), from navkit's stream of the
group (:mod:`navkit.sim.streams`), not from CrowdNav's ``np.random.seed(1000 + case)``:
the same distribution of cases, not CrowdNav's list of cases.

**Motion** (CrowdNav's ``ORCA.predict``, one per human, every step): each human runs an
RVO2 simulation of its own, with itself and every other human (and the robot, when
``sees_robot``) as agents: itself preferring the goal's direction at v_pref (the offset
itself within 1 m), the others at their current velocities and preferring to stand; its
new velocity is RVO2's for it after one step. Then every human moves on at its new
velocity for one control period (holonomic). RVO2's parameters are CrowdNav's: neighbour
distance 10 m, 10 neighbours, time horizons 5 s, radii grown by 0.01 m, the others' top
speed 1 m/s. Needs navkit[crowd].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navkit.plugin import Crowd, CrowdView, ReactiveMotionModel, check_obstacle_speed, hookimpl
from navkit_builtins.crowds import import_extra

#: CrowdNav's RVO2 parameters (crowd_sim/envs/policy/orca.py): neighbour distance [m], most
#: neighbours, time horizon [s], time horizon for obstacles [s]; the others' top speed [m/s]
#: and what every radius is grown by [m].
NEIGHBOR_DISTANCE_M, MAX_NEIGHBORS, TIME_HORIZON_S, OTHERS_MAX_SPEED_M_S, GROWTH_M = 10.0, 10, 5.0, 1.0, 0.01


@dataclass(frozen=True)
class CrowdNavCircleCrossing(ReactiveMotionModel):
    """CrowdNav's circle crossing (Chen et al. 2019): ``human_num`` humans start near a
    circle of ``circle_radius_m`` around the origin and walk to the opposite point, each
    moved by its own ORCA (RVO2 through pyrvo) as CrowdNav's simulator moves them; the
    robot is invisible to them unless ``sees_robot``. Supplies its own starts. Needs
    navkit[crowd]."""

    name = "crowdnav_circle_crossing"
    supplies_starts = True
    human_num: int = 5
    """How many humans (CrowdNav's env.config: 5); >= 1."""
    circle_radius_m: float = 4.0
    """[m] The circle they start near, around the origin (CrowdNav: 4); finite, > 0."""
    preferred_speed_m_s: float = 1.0
    """[m/s] Each human's v_pref: its top and preferred speed, and the scale of its start's noise (CrowdNav: 1);
    finite, > 0, at most 10 m/s."""
    discomfort_m: float = 0.2
    """[m] The gap a start keeps beyond the two radii to the robot's and every earlier human's start and goal
    (CrowdNav's discomfort_dist: 0.2); finite, >= 0."""
    sees_robot: bool = False
    """Whether the humans see (avoid) the robot: CrowdNav's robot.visible, false in its published table's
    "invisible" rows."""

    def __post_init__(self) -> None:
        if isinstance(self.human_num, bool) or not (isinstance(self.human_num, int) and self.human_num >= 1):
            raise ValueError(f"human_num must be an integer >= 1, found {self.human_num!r}")
        for key in ("circle_radius_m", "preferred_speed_m_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be a finite number > 0, found {value!r}")
        check_obstacle_speed("preferred_speed_m_s", self.preferred_speed_m_s)
        if not (math.isfinite(self.discomfort_m) and self.discomfort_m >= 0):
            raise ValueError(f"discomfort_m must be a finite number >= 0, found {self.discomfort_m!r}")

    def draw_starts(
        self,
        rng: np.random.Generator,
        *,
        radius_m: float,
        robot_start: tuple[float, float],
        robot_goal: tuple[float, float],
        robot_radius_m: float,
    ) -> NDArray[np.float64]:
        """(human_num, 2) [m] the humans' starts, by CrowdNav's rule (module docstring).
        The loop is over humans and draws, as CrowdNav's; each test is vectorised."""
        v_pref = self.preferred_speed_m_s
        # every agent placed so far: position, goal, radius (the robot first)
        points = [np.array(robot_start, dtype=float), np.array(robot_goal, dtype=float)]
        reach = [robot_radius_m, robot_radius_m]
        starts = []
        for _ in range(self.human_num):
            for _attempt in range(100_000):
                angle = rng.random() * np.pi * 2
                noise_x = (rng.random() - 0.5) * v_pref
                noise_y = (rng.random() - 0.5) * v_pref
                p = np.array(
                    [self.circle_radius_m * np.cos(angle) + noise_x, self.circle_radius_m * np.sin(angle) + noise_y]
                )
                gaps = np.hypot(*(np.array(points) - p).T) - (radius_m + np.array(reach) + self.discomfort_m)
                if (gaps >= 0).all():
                    break
            else:
                raise ValueError(
                    f"no start for human {len(starts) + 1} of {self.human_num} after 100000 draws: the circle of "
                    f"{self.circle_radius_m} m is too crowded for humans of {radius_m} m"
                )
            starts.append(p)
            points += [p, -p]
            reach += [radius_m, radius_m]
        return np.array(starts)

    def generate(
        self,
        start_positions: NDArray[np.float64] | None,
        times_s: NDArray[np.float64],
        rng: np.random.Generator,
        **world: Any,
    ) -> NDArray[np.float64]:
        """The crowd without a robot (open loop), its starts drawn by :meth:`draw_starts` with
        CrowdNav's robot, from (0, -circle_radius_m) to (0, circle_radius_m), of the humans'
        radius (``world["radii"]``' first, else 0.3 m) when none are given."""
        given = np.asarray(world.get("radii", ()), dtype=float).reshape(-1)
        radius = float(given[0]) if len(given) else 0.3
        if start_positions is None:
            r = self.circle_radius_m
            start_positions = self.draw_starts(
                rng, radius_m=radius, robot_start=(0.0, -r), robot_goal=(0.0, r), robot_radius_m=radius
            )
        world = {**world, "radii": np.full(len(start_positions), radius)}
        return super().generate(start_positions, times_s, rng, **world)

    def start(
        self,
        start_positions: NDArray[np.float64],
        rng: np.random.Generator,
        *,
        radii: NDArray[np.float64],
        period_s: float,
        arena: Any,
        static_geometry: Any = None,
        scenario_dir: str = ".",
    ) -> Crowd:
        pyrvo = import_extra("pyrvo", f"motion model {self.name!r}")
        return _CrowdNavHumans(
            self, pyrvo, np.asarray(start_positions, dtype=float), np.asarray(radii, dtype=float), period_s
        )


class _CrowdNavHumans(Crowd):
    """One episode's humans: goals opposite their starts, velocities from the last step."""

    def __init__(self, model: CrowdNavCircleCrossing, pyrvo: Any, starts, radii, period_s: float) -> None:
        self.model, self.pyrvo, self.radii, self.period = model, pyrvo, radii, float(period_s)
        self.goals = -starts
        self.velocities = np.zeros_like(starts)

    def step(self, view: CrowdView) -> NDArray[np.float64]:
        positions = np.array(view.positions, dtype=float)
        m = len(positions)
        others_p, others_v, others_r = positions, self.velocities, self.radii
        if self.model.sees_robot and view.robot is not None:
            robot = view.robot
            robot_v = np.array([[robot.v * math.cos(robot.theta), robot.v * math.sin(robot.theta)]])
            others_p = np.vstack([positions, [[robot.x, robot.y]]])
            others_v = np.vstack([self.velocities, robot_v])
            others_r = np.concatenate([self.radii, [view.robot_radius_m]])
        to_goal = self.goals - positions
        distance = np.hypot(*to_goal.T)
        preferred = np.where(distance[:, None] > 1.0, to_goal / np.maximum(distance, 1e-12)[:, None], to_goal)
        params = (NEIGHBOR_DISTANCE_M, MAX_NEIGHBORS, TIME_HORIZON_S, TIME_HORIZON_S)
        new = np.empty_like(positions)
        for i in range(m):  # CrowdNav: every human its own ORCA, on what it observes of the others
            sim = self.pyrvo.RVOSimulator()
            sim.set_time_step(self.period)
            sim.add_agent(tuple(positions[i]), *params, float(self.radii[i]) + GROWTH_M, self.model.preferred_speed_m_s)
            sim.set_agent_velocity(0, tuple(self.velocities[i]))
            sim.set_agent_pref_velocity(0, tuple(preferred[i]))
            for j in range(len(others_p)):
                if j == i:
                    continue
                agent = sim.add_agent(tuple(others_p[j]), *params, float(others_r[j]) + GROWTH_M, OTHERS_MAX_SPEED_M_S)
                sim.set_agent_velocity(agent, tuple(others_v[j]))
                sim.set_agent_pref_velocity(agent, (0.0, 0.0))
            sim.do_step()
            velocity = sim.get_agent_velocity(0)
            new[i] = (velocity.x, velocity.y)
        self.velocities = new
        return positions + new * self.period


@hookimpl
def register_motion_models() -> list[type[ReactiveMotionModel]]:
    return [CrowdNavCircleCrossing]
