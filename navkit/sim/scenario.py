"""Scenario files: the world an episode runs in.

A scenario states the arena, static geometry, the robot (start, goal, limits), groups of
obstacles with their motion models, the sensor chain, the control period, the episode
limits and a seed. Layout (TOML; every section is checked key by key)::

    name = "case_ii"
    description = "..."
    seed = 0                    # base seed: trial i (from 1) uses seed + i - 1
    control_period_s = 0.1
    time_limit_s = 120.0
    goal_tolerance_m = 0.2

    [arena]                     # axis-aligned rectangle [m]; random_heading obstacles stay inside
    x = [0.0, 20.0]
    y = [0.0, 20.0]

    [robot]
    start = [1.0, 1.0]
    heading_rad = 0.785
    goal = [19.0, 19.0]
    v_max = 1.5                 # and any other RobotLimits field

    [[static]]                  # fixed geometry: exactly one of box, polygon, wall
    box = [8.0, 8.0, 9.0, 12.0] # x_min, y_min, x_max, y_max
    [[static]]
    wall = [[0.0, 5.0], [6.0, 5.0]]
    thickness_m = 0.1

    [[obstacles]]               # a group sharing a radius and a motion model
    count = 12                  # random starts in `spawn` (default: the arena) ...
    radius_m = 0.15
    spawn = { x = [2.0, 18.0], y = [2.0, 18.0] }
    motion = { name = "random_heading", speed_m_s = 1.05, heading_period_s = 0.5 }
    [[obstacles]]
    positions = [[5.0, 10.0]]   # ... or explicit starts
    motion = { name = "constant_velocity", velocity_m_s = [0.0, -1.0] }

    [[sensors]]                 # the chain from truth to observations (default: perfect)
    name = "perfect"

Scenario files never execute code. Explicit starts that overlap the robot (at its start or
its goal) or each other are an error; random starts are drawn without overlap from the
trial's seed.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon, box

from navkit.assembly.composition import (
    ComponentSpec,
    component_spec_from_value,
    component_table,
)
from navkit.assembly.parameters import build, check_keys, looks_like_path
from navkit.assembly.registry import ComponentRegistry, plain_value
from navkit.errors import ConfigError, did_you_mean
from navkit.io.files import read_toml
from navkit.plugin.angles import wrap_angle
from navkit.plugin.robot import RobotLimits

_SCENARIO_PACKAGE = "navkit_scenarios"


@dataclass(frozen=True)
class Range:
    """A closed interval [low, high]."""

    x: tuple[float, float]
    y: tuple[float, float]

    def __post_init__(self) -> None:
        for axis in ("x", "y"):
            lo, hi = getattr(self, axis)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"{axis} must be [low, high] with low < high, found {[lo, hi]}")

    @property
    def polygon(self) -> Polygon:
        return box(self.x[0], self.y[0], self.x[1], self.y[1])


MAX_ABS_HEADING_RAD = 1e6

#: The largest seed navkit runs, 2**53 - 1: the largest whole number that every output
#: stores exactly (JSON read by tools that hold numbers as doubles, Parquet's int64, CSV).
#: A comparison's or sweep's last trial, seed + trials - 1, must not pass it either.
MAX_SEED = 2**53 - 1

#: The most control periods one episode may last (time_limit_s / control_period_s): the
#: trace keeps every tick, and a limit past this (27.8 h at 0.1 s) is a typing slip.
MAX_EPISODE_TICKS = 1_000_000


def seed_range_problem(base_seed: int, trials: int = 1) -> str | None:
    """What is wrong with seeds ``base_seed`` .. ``base_seed + trials - 1`` (trial i has
    seed base + i - 1), or None when every one lies in [0, :data:`MAX_SEED`]."""
    if base_seed < 0:
        return f"expected a whole number >= 0, found {base_seed}"
    last = base_seed + trials - 1
    if last > MAX_SEED:
        which = f"seed {base_seed}" if trials == 1 else f"the last trial's seed {base_seed} + {trials} - 1 = {last}"
        return (
            f"expected seeds of at most {MAX_SEED} (2**53 - 1, the largest whole number every output stores "
            f"exactly), found {which}"
        )
    return None


"""The largest |heading_rad| [rad] a scenario may give. The simulator integrates the heading
as given and never wraps it, so a larger one is refused rather than wrapped: no start pose
needs it, and a slip of the pen (a lost decimal point, a wrong exponent) gives it."""

_LIMITS = RobotLimits()  # the defaults of the limit fields below: one source of truth


@dataclass(frozen=True)
class RobotSpec:
    """The robot: start pose, goal, limits (the fields of :class:`navkit.RobotLimits`,
    with its defaults)."""

    start: tuple[float, float]
    goal: tuple[float, float]
    heading_rad: float = 0.0
    radius_m: float = _LIMITS.radius_m
    v_min: float = _LIMITS.v_min
    v_max: float = _LIMITS.v_max
    omega_max: float = _LIMITS.omega_max
    linear_acceleration: float = _LIMITS.linear_acceleration
    angular_acceleration: float = _LIMITS.angular_acceleration
    safety_distance_m: float | None = _LIMITS.safety_distance_m

    @property
    def limits(self) -> RobotLimits:
        return RobotLimits(**{f.name: getattr(self, f.name) for f in dataclasses.fields(RobotLimits)})

    def __post_init__(self) -> None:
        self.limits  # noqa: B018  (validates the limits)


MIN_STATIC_AREA_M2 = 1e-6
"""The least area [m^2] of a static object: 1 mm^2. A smaller one is a slip of the pen (a lost
exponent, two vertices written alike) or a degenerate sliver; GEOS computes distances to
slivers of 1e-100 m^2 and less with floating-point division by zero."""


@dataclass(frozen=True)
class StaticObject:
    """A fixed obstacle: exactly one of ``box`` [x_min, y_min, x_max, y_max], ``polygon``
    (a list of [x, y] vertices) or ``wall`` (a polyline of [x, y] points, ``thickness_m`` thick)."""

    box: tuple[float, ...] = ()
    polygon: tuple[tuple[float, float], ...] = ()
    wall: tuple[tuple[float, float], ...] = ()
    thickness_m: float = 0.1

    def __post_init__(self) -> None:
        given = [k for k in ("box", "polygon", "wall") if getattr(self, k)]
        if len(given) != 1:
            raise ValueError(f"expected exactly one of box, polygon, wall; found {', '.join(given) or 'none'}")
        if self.box and (len(self.box) != 4 or not (self.box[0] < self.box[2] and self.box[1] < self.box[3])):
            raise ValueError(f"box must be [x_min, y_min, x_max, y_max] with min < max, found {list(self.box)}")
        if self.polygon and len(self.polygon) < 3:
            raise ValueError("polygon needs at least 3 vertices")
        if self.wall and len(self.wall) < 2:
            raise ValueError("wall needs at least 2 points")
        if not self.thickness_m > 0:
            raise ValueError(f"thickness_m must be positive, found {self.thickness_m!r}")
        geometry = self.geometry
        if not geometry.is_valid or geometry.is_empty:
            raise ValueError(f"the shape is not a valid polygon: {shapely.is_valid_reason(geometry)}")
        if not geometry.area >= MIN_STATIC_AREA_M2:
            raise ValueError(
                f"expected a shape of at least {MIN_STATIC_AREA_M2:g} m^2, found a sliver of {geometry.area:.3g} m^2: "
                "no obstacle a robot meets, and GEOS cannot measure distances to it reliably "
                "(for a thin wall give `wall` a thickness_m)"
            )

    @property
    def geometry(self) -> Polygon:
        if self.box:
            return box(*self.box)
        if self.polygon:
            return Polygon(self.polygon)
        return LineString(self.wall).buffer(self.thickness_m / 2, cap_style="flat")


@dataclass(frozen=True)
class ObstacleGroup:
    """A group of obstacles sharing a radius and a motion model.

    Starts: ``positions`` (explicit), or ``count`` random starts in ``spawn`` (default the
    arena), or none for a motion model that supplies its own (``replay``). A group with
    neither whose model needs starts is empty (``count = 0`` in its file): it adds no
    obstacle, and its index still names its random streams.
    ``min_start_gap_m`` [m]: least surface gap between random starts and to the robot.
    """

    motion: ComponentSpec
    radius_m: float = 0.15
    positions: tuple[tuple[float, float], ...] = ()
    count: int = 0
    spawn: Range | None = None
    min_start_gap_m: float = 1.0


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. See the module docstring for the file layout."""

    name: str
    source: str
    description: str
    seed: int
    control_period_s: float
    time_limit_s: float
    goal_tolerance_m: float
    arena: Range
    robot: RobotSpec
    static: tuple[StaticObject, ...]
    obstacles: tuple[ObstacleGroup, ...]
    sensors: tuple[ComponentSpec, ...]
    stop_on_collision: bool = True
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def static_geometry(self) -> Any:
        """The union of the static objects as one shapely geometry, or None."""
        if not self.static:
            return None
        return shapely.union_all([s.geometry for s in self.static])

    @property
    def n_ticks(self) -> int:
        return int(round(self.time_limit_s / self.control_period_s))


def obstacle_free_time_s(scenario: Scenario) -> float:
    """T* [s]: the least time for the robot, starting at rest at its start pose
    (``robot.start`` [m], ``robot.heading_rad`` [rad], 0 when the file leaves it out), to come
    within ``goal_tolerance_m`` [m] of ``robot.goal`` [m] with no obstacle, under its limits
    (``scenario.robot.limits``).

    First it turns in place to face the goal, bang-bang under ``angular_acceleration``
    alpha [rad/s^2] and ``omega_max`` w [rad/s]: accelerate, cruise at w if the turn is long
    enough, decelerate to rest exactly facing the goal. A turn of theta = |heading to the goal
    - heading_rad| (wrapped to [0, pi]) [rad] takes 2 sqrt(theta / alpha) if theta <= w^2 /
    alpha (w never reached), else theta / w + w / alpha; 0 when the robot already faces the
    goal. Then it drives the straight line from rest, at ``linear_acceleration`` a [m/s^2] up
    to ``v_max`` v [m/s], then cruising, over d = max(0, |goal - start| - goal_tolerance_m) [m]
    (arrival counts when the robot passes within the tolerance, so it does not slow down at
    the end): sqrt(2 d / a) if d <= v^2 / (2 a), else v / a + (d - v^2 / (2 a)) / v. T* is the
    sum; 0 when the start lies within the tolerance already.

    Exact for a robot that starts facing its goal (every shipped scenario does); otherwise an
    upper bound (a unicycle may turn while it drives). Static geometry is ignored: where it
    meets the straight line, T* is still that of the straight line, a lower bound on the time
    of any path around it (for a robot facing its goal). T* is of the continuous motion: the
    simulator holds each tick's command (up to v + a dt at once) through the tick, which puts
    it v dt / 2 ahead once at full speed, so an episode may arrive up to half a control period
    sooner than T* (arrival / T* just below 1). Case II (start (2, 2) facing the goal
    (18, 18), tolerance 0.2 m, 1.5 m/s, 1.5 m/s^2): 1 + (sqrt(512) - 0.2 - 0.75) / 1.5 =
    15.4516 s."""
    robot = scenario.robot
    limits = robot.limits
    dx, dy = robot.goal[0] - robot.start[0], robot.goal[1] - robot.start[1]
    distance_m = math.hypot(dx, dy)
    if distance_m <= scenario.goal_tolerance_m:
        return 0.0
    turn_rad = abs(float(wrap_angle(math.atan2(dy, dx) - robot.heading_rad)))
    omega, alpha = limits.omega_max, limits.angular_acceleration
    if turn_rad <= omega**2 / alpha:  # accelerate and decelerate, never reaching omega_max
        turn_s = 2.0 * math.sqrt(turn_rad / alpha)
    else:
        turn_s = turn_rad / omega + omega / alpha
    drive_m = distance_m - scenario.goal_tolerance_m
    v, a = limits.v_max, limits.linear_acceleration
    speeding_up_m = v**2 / (2.0 * a)  # the distance from rest to v_max
    if drive_m <= speeding_up_m:
        drive_s = math.sqrt(2.0 * drive_m / a)
    else:
        drive_s = v / a + (drive_m - speeding_up_m) / v
    return turn_s + drive_s


SCENARIO_KEYS = (
    "name",
    "description",
    "seed",
    "control_period_s",
    "time_limit_s",
    "goal_tolerance_m",
    "stop_on_collision",
    "arena",
    "robot",
    "static",
    "obstacles",
    "sensors",
)
_GROUP_KEYS = ("motion", "radius_m", "positions", "count", "spawn", "min_start_gap_m")


def scenario_names(registry: ComponentRegistry | None = None) -> list[str]:
    """Names of the scenarios registered by plugins (the shipped ones included)."""
    return registry.names("scenario") if registry is not None else []


def resolve_scenario_source(name_or_path: str | Path, registry: ComponentRegistry) -> Path:
    """The file behind a registered scenario name or a path."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or looks_like_path(text):
        return Path(text)
    names = registry.names("scenario")
    if text not in names:
        raise ConfigError(
            text,
            "",
            f"unknown scenario{did_you_mean(text, names)}; registered scenarios: {', '.join(names) or '(none)'}; "
            "or give the path of a .toml file",
        )
    return Path(str(registry.get("scenario", text).target))


def load_scenario(name_or_path: str | Path, registry: ComponentRegistry) -> Scenario:
    """Read and validate a scenario (registered name or TOML path) against ``registry``."""
    path = resolve_scenario_source(name_or_path, registry)
    return scenario_from_table(read_toml(path), registry, source=str(path), default_name=path.stem)


def _number(
    table: Mapping[str, Any], key: str, source: str, default: Any, kind: type = float, positive: bool = True
) -> Any:
    if key not in table:
        if default is None:
            raise ConfigError(source, key, f"missing; expected {'an integer' if kind is int else 'a number'}")
        return default
    value = table[key]
    ok = (
        isinstance(value, (int, float)) and not isinstance(value, bool)
        if kind is float
        else isinstance(value, int) and not isinstance(value, bool)
    )
    if not ok or (kind is float and not math.isfinite(value)) or (positive and not value > 0):
        expected = ("a positive " if positive else "a ") + ("integer" if kind is int else "finite number")
        raise ConfigError(source, key, f"expected {expected}, found {value!r}")
    return kind(value)


def scenario_from_table(
    table: Mapping[str, Any], registry: ComponentRegistry, *, source: str = "<dict>", default_name: str = "scenario"
) -> Scenario:
    """Validate a scenario given as a (TOML-shaped) mapping."""
    check_keys(table, SCENARIO_KEYS, source)
    name = table.get("name", default_name)
    description = table.get("description", "")
    for key, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            raise ConfigError(source, key, f"expected a string, found {value!r}")
    seed = _number(table, "seed", source, 0, kind=int, positive=False)
    problem = seed_range_problem(seed)
    if problem is not None:
        raise ConfigError(source, "seed", problem)
    period = _number(table, "control_period_s", source, 0.1)
    time_limit = _number(table, "time_limit_s", source, None)
    if time_limit < period:
        raise ConfigError(
            source,
            "time_limit_s",
            f"expected at least one control period (control_period_s = {period} s), found {time_limit} s",
        )
    if time_limit / period > MAX_EPISODE_TICKS:
        raise ConfigError(
            source,
            "time_limit_s",
            f"expected at most {MAX_EPISODE_TICKS} control periods of {period} s ({MAX_EPISODE_TICKS * period:g} s), "
            f"found {time_limit:g} s (an episode's trace keeps every tick)",
        )
    tolerance = _number(table, "goal_tolerance_m", source, 0.2)
    stop = table.get("stop_on_collision", True)
    if not isinstance(stop, bool):
        raise ConfigError(source, "stop_on_collision", f"expected true or false, found {stop!r}")
    if "arena" not in table:
        raise ConfigError(
            source, "arena", "missing; expected a table with x = [low, high] and y = [low, high] in metres"
        )
    arena = build(Range, table["arena"], source, "arena", "[arena]")
    if "robot" not in table:
        raise ConfigError(source, "robot", "missing; expected a table with at least start and goal")
    robot = build(RobotSpec, table["robot"], source, "robot", "[robot]")
    _check_heading(robot.heading_rad, source)
    static = tuple(
        build(StaticObject, item, source, f"static[{i}]", "a static object")
        for i, item in enumerate(_array(table, "static", source))
    )
    groups = tuple(
        _group(item, registry, source, f"obstacles[{i}]") for i, item in enumerate(_array(table, "obstacles", source))
    )
    sensor_tables = _array(table, "sensors", source) or [{"name": "perfect"}]
    sensors = tuple(
        component_spec_from_value(item, "sensor", registry, source, f"sensors[{i}]")
        for i, item in enumerate(sensor_tables)
    )

    scenario = Scenario(
        name,
        source,
        description,
        seed,
        period,
        time_limit,
        tolerance,
        arena,
        robot,
        static,
        groups,
        sensors,
        stop,
        dict(table),
    )
    check_obstacle_count(scenario)
    _check_geometry(scenario, source)
    check_motion_size(scenario)
    return scenario


def scenario_table(scenario: Scenario, registry: ComponentRegistry) -> dict[str, Any]:
    """The scenario as one plain table, every default written out (a value whose default is
    None is left out, as TOML has no null): what ``navkit show scenario`` prints as TOML,
    and loads back to the same scenario. Paths inside (a replay's ``file``) stay as written,
    relative to the original file's folder."""

    def fields(value: Any, skip: tuple[str, ...] = ()) -> dict[str, Any]:
        return {
            f.name: plain_value(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if f.name not in skip and getattr(value, f.name) is not None
        }

    def static(item: StaticObject) -> dict[str, Any]:
        shape = next(k for k in ("box", "polygon", "wall") if getattr(item, k))
        return {
            shape: plain_value(getattr(item, shape)),
            **({"thickness_m": item.thickness_m} if shape == "wall" else {}),
        }

    def group(item: ObstacleGroup) -> dict[str, Any]:
        table: dict[str, Any] = {"radius_m": item.radius_m}
        if item.positions:
            table["positions"] = plain_value(item.positions)
        if item.count or (
            not item.positions and not registry.get("motion_model", item.motion.name).target.supplies_starts
        ):
            table["count"] = item.count  # 0 for an empty group
        if item.spawn is not None:
            table["spawn"] = fields(item.spawn)
        table["min_start_gap_m"] = item.min_start_gap_m
        table["motion"] = component_table(item.motion, registry)
        return table

    table: dict[str, Any] = {
        "name": scenario.name,
        "description": scenario.description,
        "seed": scenario.seed,
        "control_period_s": scenario.control_period_s,
        "time_limit_s": scenario.time_limit_s,
        "goal_tolerance_m": scenario.goal_tolerance_m,
        "stop_on_collision": scenario.stop_on_collision,
        "arena": fields(scenario.arena),
        "robot": fields(scenario.robot),
    }
    if scenario.static:
        table["static"] = [static(item) for item in scenario.static]
    table["obstacles"] = [group(item) for item in scenario.obstacles]
    table["sensors"] = [component_table(spec, registry) for spec in scenario.sensors]
    return table


#: The most obstacles a scenario may start with (explicit positions and random starts, over
#: every group): 10,000. One ``enhanced`` tick among 10,000 obstacles took 0.77 s on a shared
#: 2-core machine (52 ms among 1,000), so a 60 s episode about 8 minutes; ten times as many
#: would take over an hour an episode. Groups whose motion model supplies its own starts (a
#: recording) are not counted here.
MAX_OBSTACLES = 10_000


def starting_obstacles(scenario: Scenario) -> list[int]:
    """How many obstacles each group of ``scenario`` starts with: its explicit positions, or
    its count (0 for a group whose motion model supplies its own starts, a recording)."""
    return [len(group.positions) or group.count for group in scenario.obstacles]


def check_obstacle_count(scenario: Scenario) -> None:
    """Refuse, before any work, a scenario with more than :data:`MAX_OBSTACLES` obstacles at
    its start: a ConfigError giving each group's count."""
    counts = starting_obstacles(scenario)
    if sum(counts) > MAX_OBSTACLES:
        groups = ", ".join(f"obstacles[{g}]: {n}" for g, n in enumerate(counts) if n)
        raise ConfigError(
            scenario.source,
            "obstacles",
            f"expected at most {MAX_OBSTACLES:,} obstacles (navkit.sim.scenario.MAX_OBSTACLES), "
            f"found {sum(counts):,} ({groups})",
        )


#: The most memory [bytes] a trial's pre-generated obstacle positions may take (positions
#: at every instant of the episode, 16 bytes per obstacle and instant).
MAX_MOTION_BYTES = 4 * 1024**3


def check_motion_size(scenario: Scenario) -> None:
    """Refuse, before allocating, a scenario whose obstacle positions over the episode would
    exceed :data:`MAX_MOTION_BYTES`: a ConfigError giving the size and the limit. Groups
    whose motion model supplies its own starts (a recording) are counted when generated."""
    count = sum(starting_obstacles(scenario))
    instants = scenario.n_ticks + 1
    size = count * instants * 16
    if size > MAX_MOTION_BYTES:
        raise ConfigError(
            scenario.source,
            "obstacles",
            f"{count} obstacles over {instants} instants (time_limit_s = {scenario.time_limit_s:g} s at "
            f"{scenario.control_period_s:g} s) need {size / 1024**3:.1f} GiB of positions per trial; the limit is "
            f"{MAX_MOTION_BYTES / 1024**3:.0f} GiB: fewer obstacles or a shorter time limit",
        )


def _check_heading(heading_rad: float, source: str) -> None:
    if not math.isfinite(heading_rad):
        raise ConfigError(source, "robot.heading_rad", f"expected a finite heading in radians, found {heading_rad!r}")
    if abs(heading_rad) > MAX_ABS_HEADING_RAD:
        raise ConfigError(
            source,
            "robot.heading_rad",
            f"expected a heading of at most {MAX_ABS_HEADING_RAD:.0f} rad in magnitude (write it in [-pi, pi)), "
            f"found {heading_rad!r}",
        )


def _array(table: Mapping[str, Any], key: str, source: str) -> list[Any]:
    value = table.get(key, [])
    if not isinstance(value, list):
        raise ConfigError(source, key, f"expected an array of tables ([[{key}]]), found {value!r}")
    return value


def _group(item: Any, registry: ComponentRegistry, source: str, key_path: str) -> ObstacleGroup:
    if not isinstance(item, Mapping):
        raise ConfigError(source, key_path, f"expected a table, found {item!r}")
    check_keys(item, _GROUP_KEYS, source, key_path)
    if "motion" not in item:
        raise ConfigError(
            source,
            f"{key_path}.motion",
            f"missing; expected a table naming a motion model: {', '.join(registry.names('motion_model'))}",
        )
    motion = component_spec_from_value(item["motion"], "motion_model", registry, source, f"{key_path}.motion")
    rest = {k: v for k, v in item.items() if k not in ("motion", "spawn")}
    group = build(_GroupFields, rest, source, key_path, "an obstacle group")
    # Built on its own, as [arena] is, so that its message says what is wrong with it.
    spawn = build(Range, item["spawn"], source, f"{key_path}.spawn", "spawn") if "spawn" in item else None
    model = registry.get("motion_model", motion.name).target
    supplies_starts = getattr(model, "supplies_starts", False)
    if group.positions and group.count:
        raise ConfigError(
            source, key_path, "give either positions (explicit starts) or count (random starts), not both"
        )
    # count = 0, written, is an empty group (a sweep over crowd sizes may include none); left out, nothing says where.
    if not supplies_starts and not group.positions and "count" not in item:
        raise ConfigError(
            source,
            key_path,
            f"expected positions = [[x, y], ...] or count = N; motion model {motion.name!r} needs starts",
        )
    if supplies_starts and (group.positions or "count" in item):
        raise ConfigError(
            source, key_path, f"motion model {motion.name!r} supplies its own starts: remove positions and count"
        )
    return ObstacleGroup(motion, group.radius_m, group.positions, group.count, spawn, group.min_start_gap_m)


@dataclass(frozen=True)
class _GroupFields:
    radius_m: float = 0.15
    positions: tuple[tuple[float, float], ...] = ()
    count: int = 0
    min_start_gap_m: float = 1.0

    def __post_init__(self) -> None:
        if not (self.radius_m > 0 and math.isfinite(self.radius_m)):
            raise ValueError(f"radius_m must be a finite positive number, found {self.radius_m!r}")
        if self.count < 0:
            raise ValueError(f"count must be >= 0, found {self.count}")
        if not self.min_start_gap_m >= 0:
            raise ValueError(f"min_start_gap_m must be >= 0, found {self.min_start_gap_m!r}")


def _check_geometry(scenario: Scenario, source: str) -> None:
    robot = scenario.robot
    arena = scenario.arena.polygon
    for key in ("start", "goal"):
        point = shapely.Point(getattr(robot, key))
        if not arena.contains(point):
            raise ConfigError(
                source,
                f"robot.{key}",
                f"expected a point inside the arena x={list(scenario.arena.x)}, y={list(scenario.arena.y)}, "
                f"found {list(getattr(robot, key))}",
            )
    if np.hypot(*(np.asarray(robot.start) - np.asarray(robot.goal))) <= scenario.goal_tolerance_m:
        raise ConfigError(
            source,
            "robot.goal",
            f"the goal {list(robot.goal)} lies within goal_tolerance_m = {scenario.goal_tolerance_m} m "
            f"of the start {list(robot.start)}: nothing to drive",
        )
    geometry = scenario.static_geometry
    if geometry is not None:
        for key in ("start", "goal"):
            point = shapely.Point(getattr(robot, key))
            if shapely.distance(point, geometry) <= robot.radius_m:
                raise ConfigError(
                    source, f"robot.{key}", f"the robot at {list(getattr(robot, key))} overlaps static geometry"
                )
    starts: list[tuple[str, np.ndarray, float]] = []
    for g, group in enumerate(scenario.obstacles):
        for j, position in enumerate(group.positions):
            where = f"obstacles[{g}].positions[{j}]"
            p = np.asarray(position)
            if not np.all(np.isfinite(p)):
                raise ConfigError(source, where, f"expected a finite position [x, y] in metres, found {list(position)}")
            gap = float(np.hypot(*(p - np.asarray(robot.start)))) - robot.radius_m - group.radius_m
            if gap <= 0:
                raise ConfigError(
                    source,
                    where,
                    f"obstacle at {list(position)} overlaps the robot's start {list(robot.start)} "
                    f"(surface gap {gap:.3f} m)",
                )
            gap = float(np.hypot(*(p - np.asarray(robot.goal)))) - robot.radius_m - group.radius_m
            if gap <= 0:
                raise ConfigError(
                    source,
                    where,
                    f"obstacle at {list(position)} overlaps the robot's goal {list(robot.goal)} "
                    f"(surface gap {gap:.3f} m)",
                )
            for other_where, q, radius in starts:
                gap = float(np.hypot(*(p - q))) - radius - group.radius_m
                if gap <= 0:
                    raise ConfigError(
                        source,
                        where,
                        f"obstacle at {list(position)} overlaps the one at {other_where} (surface gap {gap:.3f} m)",
                    )
            starts.append((where, p, group.radius_m))
        if group.spawn is not None and not arena.contains(group.spawn.polygon):
            raise ConfigError(source, f"obstacles[{g}].spawn", "expected a region inside the arena")
        region = group.spawn or scenario.arena
        if group.count and min(region.x[1] - region.x[0], region.y[1] - region.y[0]) <= 2 * group.radius_m:
            where = f"obstacles[{g}].spawn" if group.spawn is not None else "arena"
            raise ConfigError(
                source,
                where,
                f"expected a region wider than an obstacle ({2 * group.radius_m} m) on both axes "
                f"to place random starts in, found x = {list(region.x)}, y = {list(region.y)}",
            )


def shipped_scenario_dir() -> Path:
    """The folder of the scenario files shipped with navkit."""
    return Path(str(importlib.resources.files(_SCENARIO_PACKAGE)))
