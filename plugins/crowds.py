"""Reactive crowds: ``social_force`` (the social force model of pysocialforce) and ``orca``
(optimal reciprocal collision avoidance, RVO2 through pyrvo). Their pedestrians walk to
goals drawn from the episode's random stream, take a new goal on arrival, and each tick
react to the robot, to the other groups' obstacles and to the walls.

Both need the optional extra ``navkit[crowd]``, imported when an episode starts a crowd, so
that the core install stays light and a scenario without crowds never imports them.
"""

from __future__ import annotations

import importlib
import io
import logging
import math
import sys
import types
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.polygon import orient

from navkit.errors import ConfigError, MissingExtraError
from navkit.plugin import (
    Crowd,
    CrowdView,
    ReactiveMotionModel,
    check_obstacle_speed,
    hookimpl,
)

_EXTRA = "crowd"


def import_extra(module: str, who: str, extra: str = _EXTRA) -> Any:
    """``module`` of the optional extra ``extra`` (default navkit[crowd]), or a one-line
    MissingExtraError (a ConfigError) naming ``who`` needs it (``"motion model 'orca'"``)
    and the extra."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(who, module, extra) from exc


def social_force_simulator(
    psf: Any,
    state: NDArray[np.float64],
    dt: float,
    agent_radius_m: float,
    relaxation_time_s: float,
    social_factor: float,
    wall_factor: float,
    who: str,
) -> Any:
    """A pysocialforce Simulator of the pedestrians ``state`` (P, 6) rows [x, y, vx, vy, gx,
    gy] that steps ``dt`` [s] with navkit's forces: no groups, the desired force taken up in
    ``relaxation_time_s``, the others' repulsion ``social_factor`` and the walls'
    ``wall_factor``, every speed capped at the speed a pedestrian is given
    (``peds.initial_speeds``). Used by the ``social_force`` crowd and the ``social_force``
    selector; ``who`` names the component in a missing extra's message."""
    # pysocialforce 1.1 reads enable_group from [scene] but its pedestrians' settings
    # (step_width, agent_radius, ...) from the top level, where its own defaults lack them
    config = {
        "scene": {"enable_group": False},
        "step_width": dt,
        "agent_radius": agent_radius_m,
        "max_speed_multiplier": 1.0,
        "tau": relaxation_time_s,
        "desired_force": {"factor": 1.0, "relaxation_time": relaxation_time_s, "goal_threshold": 0.2},
        "social_force": {"factor": social_factor, "lambda_importance": 2.0, "gamma": 0.35, "n": 2, "n_prime": 3},
        "obstacle_force": {"factor": wall_factor, "sigma": 0.2, "threshold": 3.0},
    }
    toml = import_extra("toml", who)  # pysocialforce's own dependency
    sim = psf.Simulator(state, groups=None, obstacles=None, config_file=io.StringIO(toml.dumps(config)))
    if (sim.peds.step_width, sim.peds.max_speed_multiplier) != (dt, 1.0):
        raise RuntimeError(
            f"pysocialforce {getattr(psf, '__version__', '?')} did not take navkit's step "
            f"({sim.peds.step_width} s, not {dt} s): navkit[{_EXTRA}] is tested with pysocialforce 1.1"
        )
    return sim


def import_pysocialforce(who: str) -> Any:
    """pysocialforce, imported quietly; ``who`` names the component in a missing extra's message."""
    # pysocialforce's own logging module, run on import, opens ./file.log (failing in a
    # read-only folder) and sets the root logger to DEBUG with a handler on stderr; this
    # quiet stand-in keeps the user's directory and logging untouched.
    name = "pysocialforce.utils.logging"
    stand_in = name not in sys.modules
    if stand_in:
        quiet = types.ModuleType(name)
        quiet.logger = logging.getLogger("pysocialforce")  # type: ignore[attr-defined]
        quiet.timeit = lambda f: f  # type: ignore[attr-defined]
        sys.modules[name] = quiet
    try:
        return import_extra("pysocialforce", who)
    except ConfigError:
        if stand_in:
            del sys.modules[name]
        raise


def _positive(model: ReactiveMotionModel, key: str) -> None:
    value = getattr(model, key)
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{key} must be a finite positive number, found {value!r}")


def _check_region(region: tuple[float, float, float, float] | None) -> None:
    if region is None:
        return
    if len(region) != 4 or not all(math.isfinite(v) for v in region) or region[0] > region[1] or region[2] > region[3]:
        raise ValueError(
            f"goals_region must be [x_min, x_max, y_min, y_max], finite, min <= max, found {list(region)!r}"
        )


class _Goals:
    """Where a crowd's pedestrians walk: goals drawn uniformly in ``region`` (or the arena's
    bounds), inside the arena and ``clearance_m`` clear of its edge and of the static
    geometry, from the episode's random stream only."""

    def __init__(
        self,
        model: str,
        region: tuple[float, float, float, float] | None,
        arena: Any,
        static_geometry: Any,
        clearance_m: float,
    ) -> None:
        self.model = model
        if region is None:
            if arena is None:
                raise ConfigError(
                    f"motion model {model!r}", "goals_region", "needed when the crowd has no arena to draw goals in"
                )
            x0, y0, x1, y1 = arena.bounds
            region = (x0, x1, y0, y1)
        self.low, self.high = np.array([region[0], region[2]]), np.array([region[1], region[3]])
        self.inside = None if arena is None else arena.buffer(-clearance_m)
        self.walls = None if static_geometry is None else static_geometry.buffer(clearance_m)
        # a region of zero width or height is a line or a point, where shapely's box would be empty
        spans = self.high > self.low
        where = (
            shapely.box(*self.low, *self.high)
            if spans.all()
            else shapely.linestrings([self.low, self.high])
            if spans.any()
            else shapely.points(self.low)
        )
        free = where if self.inside is None else where.intersection(self.inside)
        free = free if self.walls is None else free.difference(self.walls)
        if free.is_empty:
            raise ConfigError(
                f"motion model {model!r}",
                "goals_region",
                f"{list(region)!r} has no point inside the arena {clearance_m} m clear of its edge "
                "and the static geometry",
            )
        for g in (self.inside, self.walls):
            if g is not None:
                shapely.prepare(g)

    def _allowed(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        ok = np.ones(len(points), dtype=bool)
        if self.inside is not None:
            ok &= shapely.intersects_xy(self.inside, points[:, 0], points[:, 1])
        if self.walls is not None:
            ok &= ~shapely.intersects_xy(self.walls, points[:, 0], points[:, 1])
        return ok

    def draw(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        """(n, 2) goals [m]: batches of uniform draws in the region, the allowed ones kept in order."""
        out = np.empty((0, 2))
        for _ in range(1000):  # rejection sampling; a region mostly blocked needs more batches
            if len(out) >= n:
                break
            batch = rng.uniform(self.low, self.high, (max(2 * n, 8), 2))
            out = np.concatenate([out, batch[self._allowed(batch)]])
        if len(out) < n:
            raise ConfigError(
                f"motion model {self.model!r}",
                "goals_region",
                "too little of it is inside the arena and clear of the static geometry to draw goals in",
            )
        return out[:n]


def _robot_velocity(view: CrowdView) -> NDArray[np.float64]:
    r = view.robot
    assert r is not None
    return np.array([r.v * math.cos(r.theta), r.v * math.sin(r.theta)])


def _movers(
    view: CrowdView, sees_robot: bool, sees_others: bool, far_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """What the crowd reacts to besides itself, one row each: positions (N, 2) [m],
    velocities (N, 2) [m/s], radii (N,) [m]: the robot first (when seen), then every other
    group's obstacle (when seen). One absent (NaN, or no robot: open loop) is parked still,
    ``far_m`` away, so that the rows stay the same through the episode."""
    positions, velocities, radii = [np.zeros((0, 2))], [np.zeros((0, 2))], [np.zeros(0)]
    if sees_robot:
        if view.robot is None:
            positions.append(np.array([[far_m, far_m]]))
            velocities.append(np.zeros((1, 2)))
        else:
            positions.append(np.array([[view.robot.x, view.robot.y]]))
            velocities.append(_robot_velocity(view)[None, :])
        radii.append(np.array([view.robot_radius_m]))
    if sees_others and len(view.others_positions):
        absent = ~np.isfinite(view.others_positions).all(axis=1)
        n = len(absent)
        parked = np.column_stack([np.full(n, far_m), far_m + 10.0 * np.arange(1, n + 1)])  # apart from one another
        positions.append(np.where(absent[:, None], parked, view.others_positions))
        velocities.append(np.where(absent[:, None] | ~np.isfinite(view.others_velocities), 0.0, view.others_velocities))
        radii.append(np.asarray(view.others_radii, dtype=float))
    return np.concatenate(positions), np.concatenate(velocities), np.concatenate(radii)


def wall_points(arena: Any, static_geometry: Any, spacing_m: float) -> NDArray[np.float64]:
    """(P, 2) points [m] along the arena's edge and the static geometry's boundaries, at most
    ``spacing_m`` apart."""
    parts = [p for g in (arena, static_geometry) if g is not None for p in shapely.get_parts(g)]
    if not parts:
        return np.zeros((0, 2))
    parts = np.array(parts, dtype=object)
    polygonal = shapely.get_type_id(parts) == 3
    lines = np.where(polygonal, shapely.boundary(parts), parts)
    return np.unique(shapely.get_coordinates(shapely.segmentize(lines, spacing_m)), axis=0)


class SampledWalls:
    """pysocialforce's environment (``Simulator.env``) as points along the walls. Its own
    ``EnvState`` samples each given segment at int(length x 10 per m) points, so a segment
    under 0.1 m (any curved outline) gets none and an empty one breaks its obstacle force;
    navkit samples the boundaries itself, every 0.1 m at most."""

    def __init__(self, points: NDArray[np.float64]) -> None:
        self.obstacles = [points] if len(points) else []


@dataclass(frozen=True)
class _GoalSeekers(ReactiveMotionModel):
    """What the goal-seeking crowds share: pedestrians walking to goals drawn in a region,
    seeing (or not) the robot and the other groups."""

    preferred_speed_m_s: float = 1.0
    """[m/s] The speed each pedestrian walks at towards its goal, and its top speed; finite, > 0, at most
    ``MAX_OBSTACLE_SPEED_M_S`` (10 m/s)."""
    goals_region: tuple[float, float, float, float] | None = None
    """[m] [x_min, x_max, y_min, y_max] the goals are drawn in, uniformly; left out, the arena's bounds. A region
    of zero width and height is a fixed goal."""
    wall_clearance_m: float = 0.5
    """[m] Goals are at least this far inside the arena's edge and from the static geometry; >= 0."""
    sees_robot: bool = True
    """Whether the pedestrians react to (avoid) the robot, an agent of the model where the robot is, moving as it
    moves; false: they walk through it."""
    sees_others: bool = True
    """Whether they react to (avoid) the other groups' obstacles, as agents where those are, moving as they move."""

    def __post_init__(self) -> None:
        _positive(self, "preferred_speed_m_s")
        check_obstacle_speed("preferred_speed_m_s", self.preferred_speed_m_s)
        if not (math.isfinite(self.wall_clearance_m) and self.wall_clearance_m >= 0):
            raise ValueError(f"wall_clearance_m must be a finite number >= 0, found {self.wall_clearance_m!r}")
        _check_region(self.goals_region)


@dataclass(frozen=True)
class SocialForce(_GoalSeekers):
    """Pedestrians of the social force model (Helbing and Molnar 1995; pysocialforce 1.1, whose
    agents interact as in Moussaid et al. 2009):
    each walks to a goal, takes a new one on arrival, and is pushed by the others, by the
    robot and by the walls, every tick. Needs navkit[crowd]."""

    name = "social_force"
    goal_radius_m: float = 0.5
    """[m] A pedestrian within this distance of its goal takes a new one; >= 0.5 (pysocialforce halts a pedestrian
    within 0.5 m of its goal)."""
    social_factor: float = 5.1
    """The strength of the push between agents (pysocialforce's social_force.factor); finite, > 0."""
    wall_factor: float = 10.0
    """The strength of the push from the walls and the arena's edge (obstacle_force.factor); finite, > 0."""
    relaxation_time_s: float = 0.5
    """[s] How fast a pedestrian turns its velocity to the preferred one towards its goal; finite, > 0."""
    max_step_s: float = 0.05
    """[s] The longest step of the model's integration: each control period is split into equal sub-steps no
    longer than this; finite, > 0."""

    def __post_init__(self) -> None:
        super().__post_init__()
        # pysocialforce reads a zero setting as "use my default": zeros are refused, not changed.
        for key in ("social_factor", "wall_factor", "relaxation_time_s", "max_step_s"):
            _positive(self, key)
        if not (math.isfinite(self.goal_radius_m) and self.goal_radius_m >= 0.5):
            raise ValueError(
                "goal_radius_m must be >= 0.5 (pysocialforce halts a pedestrian within 0.5 m of its goal), "
                f"found {self.goal_radius_m!r}"
            )

    def start(self, start_positions, rng, *, radii, period_s, arena, static_geometry=None, scenario_dir="."):
        psf = import_pysocialforce(f"motion model {self.name!r}")
        return _SocialForceCrowd(
            self,
            psf,
            np.asarray(start_positions, dtype=float),
            rng,
            np.asarray(radii, dtype=float),
            float(period_s),
            arena,
            static_geometry,
        )


class _SocialForceCrowd(Crowd):
    """One episode's pedestrians in a pysocialforce Simulator. Rows of its state: the M
    pedestrians, then what they react to (:func:`_movers`), whose positions and velocities
    navkit sets before each sub-step (at constant velocity through the period)."""

    _FAR_M = 1e6

    def __init__(self, model: SocialForce, psf: Any, starts, rng, radii, period_s, arena, static_geometry) -> None:

        self.model, self.rng, self.m = model, rng, len(starts)
        self.goals_of = _Goals(model.name, model.goals_region, arena, static_geometry, model.wall_clearance_m)
        self.goals = self.goals_of.draw(rng, self.m)
        self.velocities = np.zeros((self.m, 2))
        self.substeps = max(1, math.ceil(period_s / model.max_step_s - 1e-9))
        dt = period_s / self.substeps
        self.dt = dt
        self.sim = social_force_simulator(
            psf,
            self._state(starts, np.zeros((0, 2)), np.zeros((0, 2))),
            dt,
            float(radii.max()) if len(radii) else 0.2,
            model.relaxation_time_s,
            model.social_factor,
            model.wall_factor,
            f"motion model {model.name!r}",
        )
        self.sim.env = SampledWalls(wall_points(arena, static_geometry, 0.1))

    def _state(self, positions, mover_positions, mover_velocities) -> NDArray[np.float64]:
        """(M + N, 6) rows [x, y, vx, vy, gx, gy]; a mover's goal is 1 m ahead of it."""
        ahead = mover_positions + np.where(np.hypot(*mover_velocities.T)[:, None] > 0, mover_velocities, [1.0, 0.0])
        return np.column_stack(
            [
                np.concatenate([positions, mover_positions]),
                np.concatenate([self.velocities, mover_velocities]),
                np.concatenate([self.goals, ahead]),
            ]
        )

    def step(self, view: CrowdView) -> NDArray[np.float64]:
        movers, mover_v, _ = _movers(view, self.model.sees_robot, self.model.sees_others, self._FAR_M)
        positions = np.array(view.positions, dtype=float)
        peds = self.sim.peds
        for k in range(self.substeps):  # each sub-step starts where the last ended
            state = self._state(positions, movers + mover_v * (k * self.dt), mover_v)
            peds.initial_speeds = np.concatenate(
                [np.full(self.m, self.model.preferred_speed_m_s), np.hypot(*mover_v.T)]
            )
            peds.update(state, [])
            peds.ped_states.clear()  # its history, kept for its plots: navkit keeps its own
            peds.group_states.clear()
            with np.errstate(
                divide="ignore", invalid="ignore"
            ):  # its speed cap divides by a zero speed, then zeroes it
                self.sim.step_once()
            positions = np.array(peds.state[: self.m, 0:2])
            self.velocities = np.array(peds.state[: self.m, 2:4])
            arrived = np.hypot(*(self.goals - positions).T) < self.model.goal_radius_m
            if arrived.any():
                self.goals[arrived] = self.goals_of.draw(self.rng, int(arrived.sum()))
        if not np.isfinite(positions).all():
            raise FloatingPointError(
                f"pysocialforce moved {int((~np.isfinite(positions)).any(axis=1).sum())} pedestrians to NaN"
            )
        return positions


@dataclass(frozen=True)
class Orca(_GoalSeekers):
    """Pedestrians of optimal reciprocal collision avoidance (van den Berg et al. 2011, RVO2
    through pyrvo): each walks to a goal, takes a new one on arrival, and chooses each tick
    the velocity nearest its preferred one that avoids the others, the robot and the walls
    for ``time_horizon_s``. Needs navkit[crowd]."""

    name = "orca"
    goal_radius_m: float = 0.3
    """[m] A pedestrian within this distance of its goal takes a new one; finite, > 0."""
    time_horizon_s: float = 2.0
    """[s] How far ahead a pedestrian keeps clear of the others and the robot; finite, > 0."""
    time_horizon_obstacles_s: float = 1.0
    """[s] How far ahead it keeps clear of the walls; finite, > 0."""
    neighbor_distance_m: float = 5.0
    """[m] It considers the agents within this distance; finite, > 0."""
    max_neighbors: int = 10
    """And at most this many of them, the nearest; >= 1."""
    gap_m: float = 0.1
    """[m] The surface gap a pedestrian keeps to the others and the robot, and half of it to the walls: each RVO2
    agent is its disc grown by half the gap (ORCA keeps agents' discs from overlapping, no more); finite, >= 0."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("goal_radius_m", "time_horizon_s", "time_horizon_obstacles_s", "neighbor_distance_m"):
            _positive(self, key)
        if isinstance(self.max_neighbors, bool) or not (
            isinstance(self.max_neighbors, int) and self.max_neighbors >= 1
        ):
            raise ValueError(f"max_neighbors must be an integer >= 1, found {self.max_neighbors!r}")
        if not (math.isfinite(self.gap_m) and self.gap_m >= 0):
            raise ValueError(f"gap_m must be a finite number >= 0, found {self.gap_m!r}")

    def start(self, start_positions, rng, *, radii, period_s, arena, static_geometry=None, scenario_dir="."):
        pyrvo = import_extra("pyrvo", f"motion model {self.name!r}")
        return _OrcaCrowd(
            self,
            pyrvo,
            np.asarray(start_positions, dtype=float),
            rng,
            np.asarray(radii, dtype=float),
            float(period_s),
            arena,
            static_geometry,
        )


def _orca_outlines(arena: Any, static_geometry: Any) -> list[NDArray[np.float64]]:
    """RVO2 obstacles, each (V, 2) vertices [m]: every static polygon's outline
    counter-clockwise (agents keep out), its holes and the arena's edge clockwise (agents
    keep in)."""
    outlines = []
    for part in [] if static_geometry is None else shapely.get_parts(static_geometry):  # once per episode
        part = orient(part, 1.0)
        outlines.append(np.asarray(part.exterior.coords)[:-1])
        outlines.extend(np.asarray(ring.coords)[:-1] for ring in part.interiors)
    if arena is not None:
        outlines.append(np.asarray(orient(arena, -1.0).exterior.coords)[:-1])
    return outlines


class _OrcaCrowd(Crowd):
    """One episode's pedestrians in an RVO2 simulator: agents 0..M-1 the pedestrians, then
    what they avoid (:func:`_movers`), added at the first tick, whose positions and
    velocities navkit sets every tick. One RVO2 step per control period."""

    _FAR_M = 1e6

    def __init__(self, model: Orca, pyrvo: Any, starts, rng, radii, period_s, arena, static_geometry) -> None:
        self.model, self.rng, self.m, self.period = model, rng, len(starts), period_s
        self.goals_of = _Goals(model.name, model.goals_region, arena, static_geometry, model.wall_clearance_m)
        self.goals = self.goals_of.draw(rng, self.m)
        sim = pyrvo.RVOSimulator()
        sim.set_time_step(period_s)
        self.params = (
            model.neighbor_distance_m,
            model.max_neighbors,
            model.time_horizon_s,
            model.time_horizon_obstacles_s,
        )
        for p, r in zip(starts, radii, strict=False):
            sim.add_agent(tuple(p), *self.params, float(r) + model.gap_m / 2, model.preferred_speed_m_s)
        for outline in _orca_outlines(arena, static_geometry):
            sim.add_obstacle([tuple(v) for v in outline])
        sim.process_obstacles()
        self.sim, self.movers = sim, None

    def step(self, view: CrowdView) -> NDArray[np.float64]:
        sim, m = self.sim, self.m
        movers, mover_v, mover_r = _movers(view, self.model.sees_robot, self.model.sees_others, self._FAR_M)
        if self.movers is None:
            self.movers = len(movers)
            for p, r in zip(movers, mover_r, strict=False):
                sim.add_agent(tuple(p), *self.params, float(r) + self.model.gap_m / 2, 1e3)
        elif len(movers) != self.movers:
            raise ValueError(f"the other groups had {self.movers} obstacles at the first tick, now {len(movers)}")
        for i, (p, v) in enumerate(zip(movers, mover_v, strict=False)):
            sim.set_agent_position(m + i, tuple(p))
            sim.set_agent_velocity(m + i, tuple(v))
            sim.set_agent_pref_velocity(m + i, tuple(v))
        positions = np.asarray(view.positions, dtype=float)
        to_goal = self.goals - positions
        distance = np.hypot(*to_goal.T)
        # at the preferred speed towards the goal, slower for the last step so as to stop on it
        speed = np.minimum(self.model.preferred_speed_m_s, distance / self.period)
        preferred = np.where(
            distance[:, None] > 0, to_goal / np.maximum(distance, 1e-12)[:, None] * speed[:, None], 0.0
        )
        for i in range(m):
            sim.set_agent_position(i, tuple(positions[i]))
            sim.set_agent_pref_velocity(i, tuple(preferred[i]))
        sim.do_step()
        moved = np.array([sim.get_agent_position(i).to_tuple() for i in range(m)])
        arrived = np.hypot(*(self.goals - moved).T) < self.model.goal_radius_m
        if arrived.any():
            self.goals[arrived] = self.goals_of.draw(self.rng, int(arrived.sum()))
        return moved


@hookimpl
def register_motion_models() -> list[type[ReactiveMotionModel]]:
    return [SocialForce, Orca]
