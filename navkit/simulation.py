"""The simulator: one episode of a robot and its planner in a scenario.

The robot follows the commanded (v, omega), which the planner draws from the dynamic
window (so the acceleration limits hold), with the discrete unicycle update of Hahn 2025,
Eq. 14: within one control period it moves along a straight segment. Obstacles replay
trajectories generated once per trial (:func:`generate_obstacle_motion`), sampled at the
control period and straight between samples. Collisions are tested continuously over
each tick: the closest approach of the robot's and each obstacle's segments (relative
motion is linear within a tick, so the closest approach is exact), and the distance of
the robot's swept segment to the static geometry (shapely). A fast crossing cannot pass
through an obstacle between two ticks.

Besides the outcome, an episode's metrics diagnose how it went: the time with nothing
admissible, the time the robot stood (nearly) still, and one record per contact (what
was touched, when, from which side, who closed the gap, what the planner was doing and
whether the obstacle had just changed its course). docs/formats.md defines each field.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from navkit.angles import wrap_angle
from navkit.budget import UNTIMED, Budget, BudgetAlarm, EpisodeWatch, Untimed
from navkit.components import CrowdView, MotionModel, Sensor
from navkit.config import build
from navkit.errors import ConfigError, NavkitError, PluginError, is_stop, plugin_failure
from navkit.local_planner import LocalPlanner
from navkit.obstacles import ObstacleObservations
from navkit.plugin_manager import Plugins
from navkit.registry import ComponentRegistry
from navkit.robot import RobotState
from navkit.scenario import Scenario, seed_range_problem

OUTCOMES = ("goal", "collision", "timeout")

STATIONARY_BELOW_M_S = 0.05
"""The robot counts as stationary while its speed |v| [m/s] is below this: ``time_stationary_s``
counts the ticks that start so, and a contact at a commanded speed below it is at standstill."""

MOVING_ABOVE_M = 1e-9
"""An obstacle moves during a tick when its true displacement over the tick exceeds this [m]."""

HEADING_CHANGE_ABOVE_RAD = 1e-3
"""An obstacle's direction of motion changes between two consecutive ticks when their
displacement directions differ by more than this [rad] (see :func:`motion_changes`)."""


@dataclass(frozen=True, eq=False)
class ObstacleMotion:
    """The true motion of every obstacle in one trial.

    ids: (M,) obstacle ids (0..M-1 in scenario order). radii: (M,) [m].
    times_s: (T,) sample instants [s], one per control period from 0.
    positions: (M, T, 2) [m]; NaN where an obstacle is absent.
    """

    ids: NDArray[np.int64]
    radii: NDArray[np.float64]
    times_s: NDArray[np.float64]
    positions: NDArray[np.float64]
    reactive: tuple[ReactiveGroup, ...] = ()
    """The groups stepped inside each episode (:class:`ReactiveGroup`): their rows of
    ``positions`` hold the start (column 0) and NaN after, filled by each episode in a
    copy of its own (:func:`run_episode`), or without a robot by :func:`open_loop`."""


@dataclass(frozen=True, eq=False)
class ReactiveGroup:
    """A reactive group of one trial: the rows ``rows`` of the motion, its model (a
    :class:`navkit.components.ReactiveMotionModel`, built), its starts (M, 2) [m] and radii
    (M,) [m], and ``stream``, the seed key of its random stream, the same for every planner."""

    group: int
    label: str
    rows: slice
    model: Any
    starts: NDArray[np.float64]
    radii: NDArray[np.float64]
    stream: tuple[int, ...]
    plugin: str

    @property
    def who(self) -> str:
        """How errors name its model: ``"motion model 'orca' (plugin 'navkit')"``."""
        return f"motion model {self.model.name!r} (plugin {self.plugin!r})"


def trial_seed(base_seed: int, trial: int) -> int:
    """The seed of trial ``trial`` (1-based) of a comparison with base seed ``base_seed``."""
    return base_seed + trial - 1


def base_seed(scenario: Scenario, seed: int | None, trials: int) -> int:
    """The base seed of ``trials`` trials: ``seed``, or the scenario's when None. Raises
    NavkitError, before any trial, when a trial's seed would fall outside [0, MAX_SEED]
    (:func:`navkit.scenario.seed_range_problem`)."""
    base = scenario.seed if seed is None else seed
    problem = seed_range_problem(base, trials)
    if problem is not None:
        where = "--seed" if seed is not None else f"{scenario.source}: seed"
        raise NavkitError(f"{where}: {problem}")
    return base


def _plugin_call(who: str, method: str, now: float | None, fn: Callable[..., Any], *args: Any,
                 passes: tuple[type[BaseException], ...] = (PluginError,)) -> Any:
    """``fn(*args)``: a plugin's code, named ``who`` in errors (``"sensor 'noisy' (plugin
    'navkit')"``), in ``method`` at ``now`` [s] (None: before the episode's ticks). A stop
    goes on (:func:`navkit.errors.is_stop`), and so do the errors of ``passes``; anything
    else it raises, ``sys.exit`` and BaseExceptions included, is a PluginError naming it
    (:func:`navkit.errors.plugin_failure`)."""
    try:
        return fn(*args)
    except passes:
        raise
    except BaseException as exc:
        if is_stop(exc):
            raise
        raise plugin_failure(who, method, exc, "" if now is None else f" at t={now:.3f} s")


def _rng(seed: int, *stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, *stream]))


def generate_obstacle_motion(scenario: Scenario, registry: ComponentRegistry, seed: int) -> ObstacleMotion:
    """Obstacle trajectories of one trial, from its ``seed``: identical for every planner.

    Random starts are drawn in each group's spawn region, keeping ``min_start_gap_m``
    between surfaces (to the robot's start and goal, to every other obstacle) and clear
    of static geometry.
    """
    times = scenario.control_period_s * np.arange(scenario.n_ticks + 1)
    arena = scenario.arena.polygon
    geometry = scenario.static_geometry
    # Random starts keep clear of every explicit start, whichever group comes first.
    placed: list[tuple[NDArray[np.float64], float]] = [
        (np.asarray(p, dtype=float), g.radius_m) for g in scenario.obstacles for p in g.positions
    ]
    all_positions, all_radii = [], []
    reactive: list[ReactiveGroup] = []
    offset = 0  # the first row of the next group
    for g, group in enumerate(scenario.obstacles):
        where = f"obstacles[{g}]"
        info = registry.get("motion_model", group.motion.name)
        model: MotionModel = build(info.target, group.motion.params, scenario.source, f"{where}.motion", f"motion model {group.motion.name!r}")
        if info.target.supplies_starts:
            starts = None
        elif group.positions:
            starts = np.asarray(group.positions, dtype=float)
        else:
            starts = _spawn(scenario, group, placed, _rng(seed, g, 0), geometry, where)
        if starts is not None and len(starts) == 0:
            continue  # an empty group (count = 0): no obstacle; the later groups keep their indices g and streams
        m_hint = 0 if starts is None else len(starts)
        world = {
            "arena": arena, "radii": np.full(m_hint, group.radius_m), "scenario_dir": str(Path(scenario.source).parent),
            "robot_start": scenario.robot.start,
        }
        if info.target.reactive:  # stepped inside each episode: the start now, the rest then
            if starts is None:
                raise PluginError(f"motion model {group.motion.name!r} (plugin {info.plugin!r}) is reactive and supplies its own starts: "
                                  "not supported (a reactive group starts from positions or count)")
            positions = np.full((len(starts), len(times), 2), np.nan)
            positions[:, 0] = starts
            if not group.positions:
                placed.extend((p, group.radius_m) for p in starts)
            reactive.append(ReactiveGroup(g, f"{where}.motion", slice(offset, offset + len(starts)), model, starts,
                                          np.full(len(starts), group.radius_m), (seed, g, 1), info.plugin))
            all_positions.append(positions)
            all_radii.append(np.full(len(starts), group.radius_m))
            offset += len(starts)
            continue
        rng = _rng(seed, g, 1)
        positions = np.asarray(_plugin_call(
            f"motion model {group.motion.name!r} (plugin {info.plugin!r}) at {scenario.source}: {where}", "generate", None,
            lambda: model.generate(starts, times, rng, **world), passes=(ConfigError, PluginError),
        ), dtype=float)
        m = positions.shape[0] if positions.ndim == 3 else -1
        if positions.shape != (m, len(times), 2) or (starts is not None and m != len(starts)):
            raise PluginError(f"motion model {group.motion.name!r} (plugin {info.plugin!r}) returned shape {positions.shape}, expected ({m_hint or 'M'}, {len(times)}, 2)")
        if starts is not None and not group.positions:
            placed.extend((p, group.radius_m) for p in starts)
        all_positions.append(positions)
        all_radii.append(np.full(m, group.radius_m))
        offset += m
    if all_positions:
        positions = np.concatenate(all_positions)
        radii = np.concatenate(all_radii)
    else:
        positions, radii = np.zeros((0, len(times), 2)), np.zeros(0)
    for a in (positions, radii):
        a.setflags(write=False)
    return ObstacleMotion(np.arange(len(radii)), radii, times, positions, tuple(reactive))


class Crowds:
    """The reactive groups of one episode, stepped tick by tick into ``positions`` (an
    episode's own copy of the motion's): every group sees the robot, the other groups
    (scripted and reactive) and the static geometry as they are at the tick, and all move
    at once."""

    def __init__(self, scenario: Scenario, motion: ObstacleMotion, positions: NDArray[np.float64], geometry: Any) -> None:
        self.scenario, self.motion, self.positions, self.geometry = scenario, motion, positions, geometry
        self.period = scenario.control_period_s
        self.arena = scenario.arena.polygon  # built once: the property makes a new polygon each call
        everyone = np.arange(positions.shape[0])
        self.crowds = []
        for group in motion.reactive:
            who = f"{group.who} at {scenario.source}: {group.label}"  # in errors
            crowd = _plugin_call(who, "start", None, lambda: group.model.start(
                group.starts.copy(), _rng(*group.stream), radii=group.radii, period_s=self.period, arena=self.arena,
                static_geometry=geometry, scenario_dir=str(Path(scenario.source).parent),
            ), passes=(ConfigError, PluginError))
            others = np.setdiff1d(everyone, everyone[group.rows])  # the rows of every other group, fixed for the episode
            self.crowds.append((group, crowd, others, self.motion.radii[others], who, f"{group.who} at {group.label}"))

    def step(self, tick: int, robot: RobotState | None, watch: EpisodeWatch | Untimed = UNTIMED) -> None:
        """Fill column ``tick + 1`` of every reactive group's rows from the state at ``tick``
        (each group's step timed by ``watch``, if given)."""
        now = tick * self.period
        here = self.positions[:, tick]
        before = self.positions[:, tick - 1] if tick > 0 else here
        velocities = np.where(np.isfinite(before), (here - before) / self.period, 0.0)
        for group, crowd, others, others_radii, who, part in self.crowds:
            view = CrowdView(
                now, self.period, here[group.rows], velocities[group.rows], robot, self.scenario.robot.radius_m,
                here[others], velocities[others], others_radii, self.geometry, self.arena,
            )
            moved = np.asarray(_plugin_call(who, "step", now, watch.call, part, crowd.step, view), dtype=float)
            if moved.shape != (group.rows.stop - group.rows.start, 2):
                raise PluginError(f"{group.who}: step returned shape {moved.shape}, expected "
                                  f"({group.rows.stop - group.rows.start}, 2)")
            self.positions[group.rows, tick + 1] = moved


def open_loop(scenario: Scenario, motion: ObstacleMotion) -> ObstacleMotion:
    """The motion with its reactive groups run without a robot, every tick (for work that
    needs the whole motion beforehand: prediction accuracy); the motion itself if none."""
    if not motion.reactive:
        return motion
    positions = np.array(motion.positions)
    crowds = Crowds(scenario, motion, positions, scenario.static_geometry)
    for tick in range(len(motion.times_s) - 1):  # each step needs the one before
        crowds.step(tick, None)
    positions.setflags(write=False)
    return dataclasses.replace(motion, positions=positions, reactive=())


def _spawn(scenario, group, placed, rng, geometry, where) -> NDArray[np.float64]:
    region = group.spawn or scenario.arena
    robot = scenario.robot
    keep_clear = [(np.asarray(robot.start), robot.radius_m), (np.asarray(robot.goal), robot.radius_m)] + list(placed)
    # Everything a new start must keep clear of, as arrays that grow with each start placed:
    # one vectorised test per attempt instead of a Python loop over every disc placed so far
    # (the same values, the same draws, so the same starts as that loop gave).
    centres = np.empty((len(keep_clear) + group.count, 2))
    radii = np.empty(len(keep_clear) + group.count)
    for i, (q, r) in enumerate(keep_clear):
        centres[i], radii[i] = q, r
    n = len(keep_clear)
    starts: list[NDArray[np.float64]] = []
    lo = np.array([region.x[0] + group.radius_m, region.y[0] + group.radius_m])
    hi = np.array([region.x[1] - group.radius_m, region.y[1] - group.radius_m])
    attempts = 0
    while len(starts) < group.count:
        attempts += 1
        if attempts > 20000:
            raise ConfigError(
                scenario.source, where,
                f"could not place {group.count} obstacles of radius {group.radius_m} m with min_start_gap_m = {group.min_start_gap_m} in the spawn region; "
                f"placed {len(starts)}: enlarge the region or lower the count or the gap",
            )
        p = rng.uniform(lo, hi)
        gap = np.hypot(p[0] - centres[:n, 0], p[1] - centres[:n, 1]) - radii[:n] - group.radius_m
        if np.any(gap < group.min_start_gap_m):
            continue
        if geometry is not None and shapely.distance(shapely.Point(p), geometry) < group.radius_m + group.min_start_gap_m:
            continue
        starts.append(p)
        centres[n], radii[n] = p, group.radius_m
        n += 1
    return np.array(starts).reshape(-1, 2)


def closest_approach(
    robot_start: NDArray[np.float64], robot_end: NDArray[np.float64], obstacle_start: NDArray[np.float64], obstacle_end: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Least centre distance during one tick between the robot and each obstacle, both moving
    linearly: robot (2,) -> (2,), obstacles (M, 2) -> (M, 2). Returns the distances (M,) [m]
    and the fraction of the tick (M,) in [0, 1] at which each occurs."""
    d0 = robot_start - obstacle_start  # (M, 2)
    dd = (robot_end - robot_start) - (obstacle_end - obstacle_start)
    denom = np.einsum("ij,ij->i", dd, dd)
    s = np.where(denom > 0, -np.einsum("ij,ij->i", d0, dd) / np.where(denom > 0, denom, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    closest = d0 + s[:, None] * dd
    return np.hypot(closest[:, 0], closest[:, 1]), s


def first_contact_fraction(
    robot_start: NDArray[np.float64], robot_end: NDArray[np.float64], obstacle_start: NDArray[np.float64], obstacle_end: NDArray[np.float64],
    contact_m: float,
) -> float:
    """The first fraction of a tick in [0, 1] at which the centre distance of the robot and one
    obstacle, both moving linearly (all (2,)), drops to ``contact_m`` [m] (the sum of the radii):
    the smaller root of |d0 + s dd|^2 = contact_m^2. 0 if they already overlap at the tick's
    start; the closest approach's fraction if they never come that close."""
    r0, r1 = np.asarray(robot_start, dtype=float), np.asarray(robot_end, dtype=float)
    o0, o1 = np.asarray(obstacle_start, dtype=float), np.asarray(obstacle_end, dtype=float)
    d0, dd = r0 - o0, (r1 - r0) - (o1 - o0)
    c = float(d0 @ d0) - contact_m**2
    if c <= 0:
        return 0.0
    a, b = float(dd @ dd), float(d0 @ dd)
    disc = b * b - a * c
    if a == 0 or b >= 0 or disc < 0:
        return float(closest_approach(r0, r1, o0[None], o1[None])[1][0])
    # The smaller root (-b - sqrt(disc)) / a, written as c / (-b + sqrt(disc)) (no cancellation; b < 0).
    return min(1.0, c / (-b + math.sqrt(disc)))


def arena_exit_fraction(
    start: NDArray[np.float64], end: NDArray[np.float64], low: NDArray[np.float64], high: NDArray[np.float64]
) -> float | None:
    """The first fraction of a tick in [0, 1] at which the robot's centre, moving straight
    from ``start`` (2,) inside the rectangle [low, high] (each (2,) x, y [m]) to ``end`` (2,),
    reaches the side it leaves by; None if ``end`` lies inside too (a rectangle is convex,
    so the segment stays inside)."""
    below, above = end < low, end > high
    if not (below.any() or above.any()):
        return None
    step = end - start
    # Per axis, the fraction at which the centre crosses the side it is heading out of.
    fractions = np.concatenate([(low - start)[below] / step[below], (high - start)[above] / step[above]])
    return float(np.clip(fractions.min(), 0.0, 1.0))


def _static_contact_fraction(start: NDArray[np.float64], end: NDArray[np.float64], radius_m: float, geometry: Any) -> float:
    """The first fraction of a tick at which the robot, moving start -> end, comes within
    ``radius_m`` of the static geometry: the first of 65 evenly spaced fractions (and the swept
    segment's closest point) inside, refined by bisection against the one before it."""

    def inside(s: float) -> bool:
        return float(shapely.distance(shapely.Point(start + s * (end - start)), geometry)) < radius_m

    if inside(0.0) or not np.any(end != start):
        return 0.0
    swept = shapely.LineString([start, end])
    closest = shapely.get_coordinates(shapely.shortest_line(swept, geometry))[0]
    s_min = float(shapely.line_locate_point(swept, shapely.Point(closest), normalized=True))
    grid = np.array(sorted({*np.linspace(0.0, 1.0, 65).tolist(), s_min}))
    points = shapely.points(start[None, :] + grid[:, None] * (end - start)[None, :])
    hits = np.flatnonzero(shapely.distance(points, geometry) < radius_m)
    if not hits.size:
        return s_min
    lo, hi = float(grid[hits[0] - 1]), float(grid[hits[0]])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if inside(mid) else (mid, hi)
    return hi


def motion_changes(positions: NDArray[np.float64]) -> NDArray[np.int64]:
    """The samples at which one obstacle's true motion changes course: positions (T, 2), its
    samples, one per control period (NaN where absent). Tick k moves it by d_k = p_{k+1} - p_k;
    it moves during tick k if |d_k| > MOVING_ABOVE_M (an absent sample counts as not moving).
    Its motion changes at sample k (1 <= k <= T - 2) when tick k moves and tick k - 1 did not,
    or the other way round, or both move in directions more than HEADING_CHANGE_ABOVE_RAD
    apart. Motion as it begins at t = 0 is no change. Returns the sample indices k, ascending."""
    d = np.diff(np.asarray(positions, dtype=float), axis=0)  # (T-1, 2)
    length = np.hypot(d[:, 0], d[:, 1])
    moving = np.isfinite(length) & (length > MOVING_ABOVE_M)
    angle = np.where(moving, np.arctan2(np.where(moving, d[:, 1], 0.0), np.where(moving, d[:, 0], 1.0)), 0.0)
    turned = moving[1:] & moving[:-1] & (np.abs(wrap_angle(angle[1:] - angle[:-1])) > HEADING_CHANGE_ABOVE_RAD)
    switched = moving[1:] != moving[:-1]
    return np.flatnonzero(turned | switched) + 1


def since_motion_change_s(motion: ObstacleMotion, obstacle: int, tick: int, time_s: float) -> float | None:
    """Time [s] from the last change of course (:func:`motion_changes`) of obstacle row
    ``obstacle`` at or before the start of tick ``tick`` until ``time_s`` (an instant within
    that tick); None if its motion had not changed since t = 0.

    Searches backwards in windows of samples that grow fourfold from 64, so that the work
    and the temporary arrays of a contact late in a long episode scale with the time since
    the last change, not with the tick: a change at sample k depends on samples k - 1..k + 1
    only, so every change a window finds after its first sample is one of the whole motion's."""
    positions = motion.positions[obstacle]
    end = tick + 2  # samples 0..tick + 1: changes at samples 1..tick
    window = 64
    while True:
        first = max(0, end - window)
        changes = motion_changes(positions[first:end])
        if changes.size:
            return time_s - float(motion.times_s[first + changes[-1]])
        if first == 0:
            return None
        window *= 4


def trailing_run(flags: Sequence[bool]) -> int:
    """How many entries at the end of ``flags`` are true in a row (0 if the last is false)."""
    run = 0
    for flag in reversed(flags):
        if not flag:
            break
        run += 1
    return run


FAULT_CLOSING_ABOVE_M_S = 0.1
"""A moving robot drove into what it touched when its closing speed at contact,
``robot_closing_m_s`` [m/s], exceeds this (:func:`contact_fault`). 0.1 m/s separates a robot
that drives into an obstacle from one that is merely not moving away from it (a closing
speed near 0: side-on or from behind)."""

FAULTS = ("at_rest", "at_fault", "not_closing")
"""The fault classes of a contact (:func:`contact_fault`), in the order its rule tries them."""


def contact_fault(robot_speed_m_s: float, robot_closing_m_s: float) -> str:
    """The fault class of a contact (one of :data:`FAULTS`), from the commanded speed of the
    contact tick ``robot_speed_m_s`` [m/s] and the robot's velocity towards what it touched at
    the contact ``robot_closing_m_s`` [m/s] (the contact record's fields, docs/formats.md):

    - ``"at_rest"`` if |robot_speed_m_s| < :data:`STATIONARY_BELOW_M_S`: the robot stood and
      was hit (rammed at rest; passive safety holds);
    - else ``"at_fault"`` if robot_closing_m_s > :data:`FAULT_CLOSING_ABOVE_M_S`: the robot drove
      into the obstacle (or into static geometry);
    - else ``"not_closing"``: the robot was moving, but not into the obstacle (hit side-on or
      from behind)."""
    if abs(robot_speed_m_s) < STATIONARY_BELOW_M_S:
        return "at_rest"
    if robot_closing_m_s > FAULT_CLOSING_ABOVE_M_S:
        return "at_fault"
    return "not_closing"


def _contact_record(
    *, now: float, dt: float, tick: int, theta: float, v: float, start: NDArray[np.float64], end: NDArray[np.float64],
    radius_m: float, motion: ObstacleMotion, obstacle: int | None, geometry: Any, decision: Any, ticks_without_admissible: int,
) -> dict[str, Any]:
    """The record of a contact that began during tick ``tick``: with obstacle row ``obstacle``,
    or with the static geometry if None (see docs/formats.md, ``contacts``).
    ticks_without_admissible: the run of ticks with nothing admissible ending with this one
    (:func:`trailing_run` of the episode's flags so far). Its ``fault`` is :func:`contact_fault`
    of the record's own (rounded) speed and closing speed, so the record reclassifies to itself."""
    if obstacle is not None:
        p0, p1 = motion.positions[obstacle, tick], motion.positions[obstacle, tick + 1]
        s = first_contact_fraction(start, end, p0, p1, radius_m + float(motion.radii[obstacle]))
        time_s = now + s * dt
        towards = (p0 + s * (p1 - p0)) - (start + s * (end - start))  # robot -> obstacle
        velocity = (p1 - p0) / dt
        obstacle_id: int | None = int(motion.ids[obstacle])
        since = since_motion_change_s(motion, obstacle, tick, time_s)
    else:
        s = _static_contact_fraction(start, end, radius_m, geometry)
        time_s = now + s * dt
        here = start + s * (end - start)
        nearest = shapely.get_coordinates(shapely.shortest_line(shapely.Point(here), geometry))[-1]
        towards = nearest - here
        velocity = np.zeros(2)
        obstacle_id, since = None, None
    heading = np.array([math.cos(theta), math.sin(theta)])
    length = float(np.hypot(*towards))
    unit = towards / length if length > 0 else heading
    robot_closing = float(v * heading @ unit)
    obstacle_closing = float(-(velocity @ unit))
    bearing = float(wrap_angle(math.atan2(unit[1], unit[0]) - theta))
    record = {
        "time_s": round(time_s, 9),
        "obstacle_id": obstacle_id,
        "robot_speed_m_s": round(float(v), 9),
        "braking": bool(decision.braking),
        "fallback": str(decision.fallback),
        "ticks_without_admissible": int(ticks_without_admissible),
        "robot_closing_m_s": round(robot_closing, 9),
        "obstacle_closing_m_s": round(obstacle_closing, 9),
        "closed_by": "robot" if robot_closing > obstacle_closing else "obstacle",
        "bearing_rad": round(bearing, 9),
        "since_heading_change_s": None if since is None else round(since, 9),
    }
    record["fault"] = contact_fault(record["robot_speed_m_s"], record["robot_closing_m_s"])
    return record


TRACE_FIELDS = (
    "time_s", "robot", "command", "braking", "fallback", "admissible",
    "true_positions", "observed_positions", "predicted_positions", "nearest_surface_m",
)
"""The per-tick arrays of an :class:`EpisodeTrace`, in the order of docs/formats.md."""


class EpisodeTrace:
    """Per-tick record of an episode (see docs/formats.md). T ticks, M obstacles, H steps.

    time_s (T,); robot (T, 5) x, y, theta, v, omega at the start of each tick;
    command (T, 2); braking (T,) bool; fallback (T,) str, "" or the fallback that ran
    ("escape", "brake", "manoeuvre"); admissible (T,) candidates admissible;
    true_positions (T, M, 2) NaN where absent; observed_positions (T, M, 2) NaN where
    not observed; predicted_positions (T, M, H, 2) NaN where not predicted;
    nearest_surface_m (T,) least surface distance during the tick; final robot pose
    ``final_robot`` (5,); obstacle_ids (M,) and obstacle_radii (M,) [m].

    The ticks are not kept in memory: each is one fixed-size row (:attr:`row_bytes`),
    appended through a fixed write buffer to an anonymous temporary file
    (``tempfile.TemporaryFile``, in ``TMPDIR``), which is deleted by :meth:`close` or when
    the trace is garbage-collected. So an episode's memory stays flat however long it runs,
    and the file grows by ``row_bytes`` per tick (docs/memory.md). :meth:`arrays` and the
    per-tick attributes (``trace.robot``, ...) map the file back (``numpy.memmap``,
    copy-on-write: writable, with changes private to that call's arrays).
    """

    def __init__(self, obstacle_ids: NDArray[np.int64], obstacle_radii: NDArray[np.float64], horizon: int) -> None:
        m = len(obstacle_ids)
        self.obstacle_ids = obstacle_ids
        self.obstacle_radii = obstacle_radii
        self.final_robot: NDArray[np.float64] | None = None
        self.ticks = 0
        # Floats first, the bool last and the row padded to 8 bytes, so every field of every row is aligned.
        self._dtype = np.dtype([
            ("time_s", "<f8"), ("robot", "<f8", (5,)), ("command", "<f8", (2,)), ("admissible", "<i8"),
            ("nearest_surface_m", "<f8"), ("true_positions", "<f8", (m, 2)), ("observed_positions", "<f8", (m, 2)),
            ("predicted_positions", "<f8", (m, horizon, 2)), ("fallback", "<U6"), ("braking", "?"),
        ], align=True)
        self._row = np.zeros((), self._dtype)
        self._file: Any = tempfile.TemporaryFile(prefix="navkit-trace-")
        self._closer = weakref.finalize(self, self._file.close)

    @property
    def row_bytes(self) -> int:
        """Bytes one tick adds to the trace's file."""
        return self._dtype.itemsize

    def append(
        self, *, time_s: float, robot: NDArray[np.float64], command: tuple[float, float], braking: bool, fallback: str,
        admissible: int, true_positions: NDArray[np.float64], observed_ids: NDArray[np.int64], observed_positions: NDArray[np.float64],
        predicted_ids: NDArray[np.int64], predicted_positions: NDArray[np.float64], nearest_surface_m: float,
    ) -> None:
        """Write one tick: observations and predictions by id into rows of ``obstacle_ids``, NaN elsewhere."""
        row = self._row
        row["time_s"] = time_s
        row["robot"] = robot
        row["command"] = command
        row["braking"] = braking
        row["fallback"] = fallback
        row["admissible"] = admissible
        row["true_positions"] = true_positions
        observed, predicted = row["observed_positions"], row["predicted_positions"]
        observed.fill(np.nan)
        observed[np.searchsorted(self.obstacle_ids, observed_ids)] = observed_positions
        predicted.fill(np.nan)
        predicted[np.searchsorted(self.obstacle_ids, predicted_ids)] = predicted_positions
        row["nearest_surface_m"] = nearest_surface_m
        self._file.write(row.tobytes())
        self.ticks += 1

    def _rows(self) -> NDArray[Any]:
        if not self.ticks:
            return np.zeros(0, self._dtype)
        self._file.flush()
        return np.memmap(self._file, dtype=self._dtype, mode="c", shape=(self.ticks,))

    def arrays(self) -> dict[str, NDArray[Any]]:
        """The trace as arrays, ready for ``numpy.savez_compressed`` (which writes them in chunks)."""
        rows = self._rows()
        return {
            **{name: rows[name] for name in TRACE_FIELDS},
            "final_robot": np.asarray(self.final_robot),
            "obstacle_ids": np.asarray(self.obstacle_ids), "obstacle_radii": np.asarray(self.obstacle_radii),
        }

    def close(self) -> None:
        """Delete the trace's file now rather than when the trace is collected (arrays already
        mapped stay readable; the trace's attributes and :meth:`arrays` no longer are)."""
        self._closer()

    def __getattr__(self, name: str) -> NDArray[Any]:
        if name in TRACE_FIELDS:
            return self._rows()[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


class _ExactSum:
    """A running sum of floats, correctly rounded whatever their number and order: Shewchuk's
    non-overlapping partials (those of ``math.fsum``), a handful of floats however many are
    added. Non-finite terms are summed apart and dominate, as they would in any float sum."""

    __slots__ = ("_partials", "_special")

    def __init__(self) -> None:
        self._partials: list[float] = []
        self._special = 0.0

    def add(self, x: float) -> None:
        x = float(x)
        if not math.isfinite(x):
            self._special += x
            return
        i = 0
        partials = self._partials
        for y in partials:
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo:
                partials[i] = lo
                i += 1
            x = hi
        partials[i:] = [x]

    def value(self) -> float:
        return self._special if self._special else math.fsum(self._partials)  # NaN is true


class PlanningTimes:
    """Median and 95th percentile of an episode's ``plan()`` times in fixed memory: a
    histogram of logarithmic bins 1% wide from 0.1 us to 1000 s (2,315 counts, whatever the
    episode's length; times outside go to the end bins). A quantile is that of
    ``numpy.percentile`` (linear between order statistics) with each order statistic taken
    as its bin's geometric centre: within 0.5% of the exact figure."""

    LOW_S = 1e-7
    HIGH_S = 1e3
    RATIO = 1.01

    def __init__(self) -> None:
        self._log_ratio = math.log(self.RATIO)
        self._bins = math.ceil(math.log(self.HIGH_S / self.LOW_S) / self._log_ratio)
        self._counts = np.zeros(self._bins, dtype=np.int64)
        self.count = 0

    def add(self, seconds: float) -> None:
        k = math.floor(math.log(seconds / self.LOW_S) / self._log_ratio) if seconds > self.LOW_S else 0
        self._counts[min(max(k, 0), self._bins - 1)] += 1
        self.count += 1

    def quantile_s(self, q: float) -> float:
        """The ``q``-th percentile (0..100) [s]; 0 without a time."""
        if not self.count:
            return 0.0
        h = (self.count - 1) * q / 100.0
        lo = math.floor(h)
        occupied = np.flatnonzero(self._counts)  # a few hundred bins at most: no array of every bin's cumulative count
        bins = occupied[np.searchsorted(np.cumsum(self._counts[occupied]), [lo, min(lo + 1, self.count - 1)], side="right")]
        x_lo, x_hi = (self.LOW_S * self.RATIO ** (int(k) + 0.5) for k in bins)
        return x_lo + (h - lo) * (x_hi - x_lo)


@dataclass(frozen=True)
class EpisodeResult:
    """Metrics of one episode (``metrics``, reproducible to the bit for one seed and
    configuration), wall-clock planning times (``timing``, which are not), and the trace."""

    metrics: dict[str, Any]
    timing: dict[str, float]
    trace: EpisodeTrace | None
    motion: ObstacleMotion


def _sensor_chain(scenario: Scenario, registry: ComponentRegistry) -> list[tuple[str, Sensor]]:
    chain = []
    for spec in scenario.sensors:
        info = registry.get("sensor", spec.name)
        chain.append((spec.label, build(info.target, spec.params, scenario.source, spec.key_path, f"sensor {spec.name!r}")))
    return chain


def run_episode(
    scenario: Scenario,
    planner: LocalPlanner,
    registry: ComponentRegistry,
    *,
    seed: int,
    motion: ObstacleMotion | None = None,
    plugins: Plugins | None = None,
    planner_name: str = "",
    record: bool = True,
    progress: Callable[[int, int], None] | None = None,
    budget: Budget | None = None,
) -> EpisodeResult:
    """Run one episode of ``planner`` in ``scenario`` with the trial's ``seed``.

    motion: the trial's obstacle motion (generated from ``seed`` if not given; pass the
    same object to every planner of a paired comparison). plugins: if given, its
    observers receive the lifecycle hooks. record: keep the per-tick trace (streamed to a
    temporary file, see :class:`EpisodeTrace`). progress: called after every tick with
    (ticks run, the time limit's ticks), and once more with (ticks run, ticks run) when
    the episode ends before its time limit (:class:`navkit.progress.Progress`).
    budget: wall-clock budgets of each tick and of the episode (:class:`navkit.budget.Budget`;
    default: none). One exceeded raises :class:`navkit.budget.BudgetExceeded` naming the
    part that took the time; a budget never changes a result. While the episode runs,
    ``planner.stage_clock`` is ``time.perf_counter`` (the planner's own is put back after).

    Memory stays flat however many ticks run: every metric is a running count, sum or
    extreme, the planning times go into a fixed histogram (:class:`PlanningTimes`), the
    trace is written out tick by tick, and a tick's decision is dropped at the next. Only
    ``contacts`` grows, by one record per contact begun (docs/memory.md).
    """
    arguments = dict(seed=seed, motion=motion, plugins=plugins, planner_name=planner_name, record=record, progress=progress)
    if budget is None or not budget.active:
        return _run_episode(scenario, planner, registry, watch=UNTIMED, **arguments)
    from navkit import kernels

    kernels.warm_up()  # loading the compiled kernel (about half a second, once a process) is no tick's time
    watch = EpisodeWatch(budget, f"{scenario.name}, planner {planner_name or '(unnamed)'!r}, seed {seed}")
    own_clock = planner.stage_clock
    planner.stage_clock = watch.clock
    try:
        try:
            watch.start()
            return _run_episode(scenario, planner, registry, watch=watch, **arguments)
        finally:
            watch.stop()  # first thing: an alarm that comes later is ignored
            planner.stage_clock = own_clock
    except BudgetAlarm as alarm:  # the timer signal, wherever it struck (the stop above included)
        watch.stop()
        planner.stage_clock = own_clock
        raise watch.overrun(alarm) from None


def _run_episode(
    scenario: Scenario, planner: LocalPlanner, registry: ComponentRegistry, *, seed: int, motion: ObstacleMotion | None,
    plugins: Plugins | None, planner_name: str, record: bool, progress: Callable[[int, int], None] | None,
    watch: EpisodeWatch | Untimed,
) -> EpisodeResult:
    """:func:`run_episode`, its parts timed by ``watch`` (:data:`navkit.budget.UNTIMED`: not timed)."""
    if motion is None:
        motion = watch.call("the motion models generating the obstacle motion", generate_obstacle_motion, scenario, registry, seed)
    robot = scenario.robot
    limits = robot.limits
    dt = scenario.control_period_s
    goal = np.asarray(robot.goal, dtype=float)
    geometry = scenario.static_geometry
    if geometry is not None:
        shapely.prepare(geometry)
    sensors = _sensor_chain(scenario, registry)
    for s, (_, sensor) in enumerate(sensors):
        sensor.reset(_rng(seed, 1000 + s))
    planner.reset(seed)
    crowds = None
    if motion.reactive:  # this episode's own copy, filled tick by tick
        motion = dataclasses.replace(motion, positions=np.array(motion.positions))
        crowds = Crowds(scenario, motion, motion.positions, geometry)
    if planner.predictor.needs_truth:
        if crowds is not None:
            labels = ", ".join(f"{g.label} ({g.model.name})" for g in motion.reactive)
            raise NavkitError(f"predictor {planner.predictor.name!r} reads the true future, which {scenario.source} does not have "
                              f"before the episode: {labels} react to the robot as it drives")
        planner.predictor.use_truth(motion)
    if plugins is not None:
        plugins.episode_start(scenario=scenario.name, planner=planner_name, seed=seed)

    state = RobotState(robot.start[0], robot.start[1], robot.heading_rad, 0.0, 0.0)
    horizon = len(planner.time_axis)
    trace = EpisodeTrace(motion.ids, motion.radii, horizon) if record else None
    plan_times = PlanningTimes()
    outcome, arrival = "timeout", None
    path_length = 0.0
    min_clearance = math.inf
    time_near = 0.0
    collisions = 0
    in_contact = False
    ticks = 0
    omega_before = 0.0  # the robot starts at rest
    # The sum of |omega_k - omega_{k-1}| / dt, correctly rounded. (The mean of the whole list
    # by numpy, as before, sums pairwise; the two can differ in the last bit, 1e-16 relative,
    # far below the 9 decimals the metric keeps; see docs/memory.md.)
    angular_acceleration = _ExactSum()
    braking_ticks = 0
    fallback_ticks = 0
    no_admissible_ticks = 0
    no_admissible_run = 0  # consecutive ticks with nothing admissible, ending with this one
    stationary_ticks = 0
    stationary_admissible_ticks = 0
    contacts: list[dict[str, Any]] = []
    left_arena: float | None = None
    arena_low = np.array([scenario.arena.x[0], scenario.arena.y[0]])
    arena_high = np.array([scenario.arena.x[1], scenario.arena.y[1]])

    # How each sensor is named, in an error and in a budget's message.
    sensor_names = [f"sensor {spec.label!r} (plugin {registry.get('sensor', spec.name).plugin!r})" for spec in scenario.sensors]
    observer_name = "the observers' tick hook"
    if plugins is not None and watch is not UNTIMED:  # named with their plugins in a budget's message
        observers = sorted({impl.plugin_name for impl in plugins.manager.hook.tick.get_hookimpls()})
        observer_name = f"the observers' tick hook (plugin{'s' if len(observers) > 1 else ''} {', '.join(map(repr, observers))})"

    for i in range(scenario.n_ticks):
        now = i * dt
        watch.begin_tick(now)
        present = np.isfinite(motion.positions[:, i, 0])
        truth = ObstacleObservations(motion.ids[present], motion.positions[present, i], motion.radii[present], now)
        observed = truth
        for (label, sensor), name in zip(sensors, sensor_names):
            observed = _plugin_call(name, "sense", now, watch.call, name, sensor.sense, observed)
        watch.planning(planner)
        t0 = time.perf_counter()
        decision = planner.plan(state, goal, observed, now_s=now)
        plan_times.add(time.perf_counter() - t0)
        watch.planned(planner)
        if plugins is not None:
            watch.call(observer_name, lambda: plugins.tick(now_s=now, state=state, decision=decision))
        v, omega = decision.command
        braking_ticks += decision.braking
        fallback_ticks += decision.fallback != ""
        n_admissible = int(decision.explanation.admissible.sum())
        no_admissible_ticks += n_admissible == 0
        no_admissible_run = no_admissible_run + 1 if n_admissible == 0 else 0
        stationary_ticks += abs(state.v) < STATIONARY_BELOW_M_S
        stationary_admissible_ticks += abs(state.v) < STATIONARY_BELOW_M_S and n_admissible > 0

        start = np.array([state.x, state.y])
        end = start + v * dt * np.array([math.cos(state.theta), math.sin(state.theta)])
        next_state = RobotState(end[0], end[1], state.theta + omega * dt, v, omega)
        if left_arena is None:
            s_out = arena_exit_fraction(start, end, arena_low, arena_high)
            if s_out is not None:
                left_arena = round(now + s_out * dt, 9)

        if crowds is not None:  # the reactive groups move on, seeing the robot as it is now
            crowds.step(i, state, watch)

        # Continuous collision test over the tick.
        nearest = nearest_obstacle = nearest_static = math.inf
        closest_row = -1
        both = present & np.isfinite(motion.positions[:, i + 1, 0])
        if both.any():
            distance, _ = closest_approach(start, end, motion.positions[both, i], motion.positions[both, i + 1])
            surface = distance - limits.radius_m - motion.radii[both]
            closest = int(np.argmin(surface))
            nearest_obstacle = float(surface[closest])
            closest_row = int(np.flatnonzero(both)[closest])
        if geometry is not None:
            swept = shapely.LineString([start, end]) if v != 0 else shapely.Point(start)
            nearest_static = float(shapely.distance(swept, geometry)) - limits.radius_m
        nearest = min(nearest_obstacle, nearest_static)
        min_clearance = min(min_clearance, nearest)
        if nearest < limits.d_safe:
            time_near += dt
        touching = nearest < 0
        if touching and not in_contact:
            collisions += 1
            contacts.append(_contact_record(
                now=now, dt=dt, tick=i, theta=state.theta, v=v, start=start, end=end, radius_m=limits.radius_m, motion=motion,
                obstacle=closest_row if nearest_obstacle <= nearest_static else None, geometry=geometry,
                decision=decision, ticks_without_admissible=no_admissible_run,
            ))
        in_contact = touching

        if trace is not None:
            trace.append(
                time_s=now, robot=np.array([state.x, state.y, state.theta, state.v, state.omega]), command=(v, omega),
                braking=decision.braking, fallback=decision.fallback, admissible=n_admissible, true_positions=motion.positions[:, i],
                observed_ids=observed.ids, observed_positions=observed.positions,
                predicted_ids=decision.prediction.ids, predicted_positions=decision.prediction.positions, nearest_surface_m=nearest,
            )

        path_length += abs(v) * dt
        ticks += 1
        watch.end_tick()
        if progress is not None:
            progress(ticks, scenario.n_ticks)
        angular_acceleration.add(abs(omega - omega_before) / dt)
        omega_before = omega
        state = next_state
        if touching and scenario.stop_on_collision:
            outcome = "collision"
            break
        # Goal reached if the segment passes within the tolerance.
        seg = end - start
        length2 = float(np.dot(seg, seg))
        s = float(np.clip(np.dot(goal - start, seg) / length2, 0.0, 1.0)) if length2 > 0 else 0.0
        if np.hypot(*(start + s * seg - goal)) <= scenario.goal_tolerance_m:
            outcome, arrival = "goal", round(now + s * dt, 9)
            break

    if progress is not None and ticks < scenario.n_ticks:
        progress(ticks, ticks)
    if trace is not None:
        trace.final_robot = np.array([state.x, state.y, state.theta, state.v, state.omega])
    metrics = {
        "outcome": outcome,
        "arrival_time_s": arrival,
        "path_length_m": round(path_length, 9),
        "min_clearance_m": None if math.isinf(min_clearance) else round(min_clearance, 9),
        "time_near_s": round(time_near, 9),
        "collisions": collisions,
        "collisions_at_fault": sum(contact["fault"] == "at_fault" for contact in contacts),
        "collisions_at_rest": sum(contact["fault"] == "at_rest" for contact in contacts),
        "mean_abs_angular_acceleration": round(angular_acceleration.value() / ticks if ticks else 0.0, 9),
        "ticks": ticks,
        "braking_ticks": int(braking_ticks),
        "fallback_ticks": int(fallback_ticks),
        "time_no_admissible_s": round(no_admissible_ticks * dt, 9),
        "time_stationary_s": round(int(stationary_ticks) * dt, 9),
        "time_stationary_admissible_s": round(int(stationary_admissible_ticks) * dt, 9),
        "contacts": contacts,
        "left_arena_s": left_arena,
    }
    timing = {"planning_median_ms": plan_times.quantile_s(50) * 1e3, "planning_p95_ms": plan_times.quantile_s(95) * 1e3}
    if plugins is not None:
        plugins.episode_end(scenario=scenario.name, planner=planner_name, seed=seed, outcome=outcome)
    return EpisodeResult(metrics, timing, trace, motion)
