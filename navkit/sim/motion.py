"""The obstacles' true motion in one trial: generated once from the trial's seed, the same
for every planner, and the reactive crowds stepped inside each episode.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from navkit.assembly.parameters import build
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import ConfigError, NavkitError, PluginError, plugin_call
from navkit.plugin.angles import wrap_angle
from navkit.plugin.components import CrowdView, MotionModel
from navkit.plugin.robot import RobotState
from navkit.sim.budget import UNTIMED, EpisodeWatch, Untimed
from navkit.sim.scenario import Scenario, seed_range_problem
from navkit.sim.streams import motion_key, spawn_key, stream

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
    :class:`navkit.plugin.components.ReactiveMotionModel`, built), its starts (M, 2) [m] and radii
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
    (:func:`navkit.sim.scenario.seed_range_problem`)."""
    base = scenario.seed if seed is None else seed
    problem = seed_range_problem(base, trials)
    if problem is not None:
        where = "--seed" if seed is not None else f"{scenario.source}: seed"
        raise NavkitError(f"{where}: {problem}")
    return base


def generate_obstacle_motion(scenario: Scenario, registry: ComponentRegistry, seed: int) -> ObstacleMotion:
    """Obstacle trajectories of one trial, from its ``seed``: identical for every planner.

    Random starts are drawn in each group's spawn region, keeping ``min_start_gap_m``
    between surfaces (to the robot's start and goal, to every other obstacle) and clear
    of static geometry.
    """
    times = sample_times_s(scenario)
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
        info, model = _motion_model(scenario, registry, g)
        if info.target.supplies_starts:
            starts = None
        elif group.positions:
            starts = np.asarray(group.positions, dtype=float)
        else:
            starts = _spawn(scenario, group, placed, stream(seed, spawn_key(g)), geometry, where)
        if starts is not None and len(starts) == 0:
            continue  # an empty group (count = 0): no obstacle; the later groups keep their indices g and streams
        m_hint = 0 if starts is None else len(starts)
        world = _world(scenario, g, m_hint)
        if info.target.reactive:  # stepped inside each episode: the start now, the rest then
            if starts is None:
                starts = _drawn_starts(scenario, group, model, info, stream(seed, spawn_key(g)), where)
            positions = np.full((len(starts), len(times), 2), np.nan)
            positions[:, 0] = starts
            if not group.positions:
                placed.extend((p, group.radius_m) for p in starts)
            reactive.append(
                ReactiveGroup(
                    g,
                    f"{where}.motion",
                    slice(offset, offset + len(starts)),
                    model,
                    starts,
                    np.full(len(starts), group.radius_m),
                    (seed, *motion_key(g)),
                    info.plugin,
                )
            )
            all_positions.append(positions)
            all_radii.append(np.full(len(starts), group.radius_m))
            offset += len(starts)
            continue
        rng = stream(seed, motion_key(g))
        positions = np.asarray(
            plugin_call(
                f"motion model {group.motion.name!r} (plugin {info.plugin!r}) at {scenario.source}: {where}",
                "generate",
                None,
                lambda model=model, starts=starts, rng=rng, world=world: model.generate(starts, times, rng, **world),
                passes=(ConfigError, PluginError),
            ),
            dtype=float,
        )
        m = positions.shape[0] if positions.ndim == 3 else -1
        if positions.shape != (m, len(times), 2) or (starts is not None and m != len(starts)):
            raise PluginError(
                f"motion model {group.motion.name!r} (plugin {info.plugin!r}) returned shape {positions.shape}, "
                f"expected ({m_hint or 'M'}, {len(times)}, 2)"
            )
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

    def __init__(
        self, scenario: Scenario, motion: ObstacleMotion, positions: NDArray[np.float64], geometry: Any
    ) -> None:
        self.scenario, self.motion, self.positions, self.geometry = scenario, motion, positions, geometry
        self.period = scenario.control_period_s
        self.arena = scenario.arena.polygon  # built once: the property makes a new polygon each call
        everyone = np.arange(positions.shape[0])
        self.crowds = []
        for group in motion.reactive:
            who = f"{group.who} at {scenario.source}: {group.label}"  # in errors
            crowd = plugin_call(
                who,
                "start",
                None,
                lambda group=group: group.model.start(
                    group.starts.copy(),
                    stream(group.stream[0], group.stream[1:]),
                    radii=group.radii,
                    period_s=self.period,
                    arena=self.arena,
                    static_geometry=geometry,
                    scenario_dir=str(Path(scenario.source).parent),
                ),
                passes=(ConfigError, PluginError),
            )
            others = np.setdiff1d(
                everyone, everyone[group.rows]
            )  # the rows of every other group, fixed for the episode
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
                now,
                self.period,
                here[group.rows],
                velocities[group.rows],
                robot,
                self.scenario.robot.radius_m,
                here[others],
                velocities[others],
                others_radii,
                self.geometry,
                self.arena,
            )
            moved = np.asarray(plugin_call(who, "step", now, watch.call, part, crowd.step, view), dtype=float)
            if moved.shape != (group.rows.stop - group.rows.start, 2):
                raise PluginError(
                    f"{group.who}: step returned shape {moved.shape}, expected "
                    f"({group.rows.stop - group.rows.start}, 2)"
                )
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
                scenario.source,
                where,
                f"could not place {group.count} obstacles of radius {group.radius_m} m "
                f"with min_start_gap_m = {group.min_start_gap_m} in the spawn region; "
                f"placed {len(starts)}: enlarge the region or lower the count or the gap",
            )
        p = rng.uniform(lo, hi)
        gap = np.hypot(p[0] - centres[:n, 0], p[1] - centres[:n, 1]) - radii[:n] - group.radius_m
        if np.any(gap < group.min_start_gap_m):
            continue
        if (
            geometry is not None
            and shapely.distance(shapely.Point(p), geometry) < group.radius_m + group.min_start_gap_m
        ):
            continue
        starts.append(p)
        centres[n], radii[n] = p, group.radius_m
        n += 1
    return np.array(starts).reshape(-1, 2)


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


def replay_start_times(scenario: Scenario, registry: ComponentRegistry, seed: int) -> dict[int, float]:
    """[s] The recording time that became t = 0 in the trial with ``seed``, for each group
    of ``scenario`` whose motion model replays a recording (one with a ``start_time_s``
    method, as ``replay``), by its index in ``scenario.obstacles``: what
    :func:`generate_obstacle_motion` used, from group g's motion stream
    (:func:`navkit.sim.streams.motion_key`) and the same world."""
    out = {}
    times = sample_times_s(scenario)
    for g, group in enumerate(scenario.obstacles):
        if not callable(getattr(registry.get("motion_model", group.motion.name).target, "start_time_s", None)):
            continue
        _, model = _motion_model(scenario, registry, g)
        # A replay supplies its own starts: the world of generate_obstacle_motion, no start given.
        out[g] = model.start_time_s(times, stream(seed, motion_key(g)), **_world(scenario, g, 0))
    return out


def sample_times_s(scenario: Scenario) -> NDArray[np.float64]:
    """(T,) [s] the instants of a trial's obstacle motion: one per control period from 0,
    the episode's last tick's end included."""
    return scenario.control_period_s * np.arange(scenario.n_ticks + 1)


def _motion_model(scenario: Scenario, registry: ComponentRegistry, g: int) -> tuple[Any, MotionModel]:
    """The registry's entry of obstacle group ``g``'s motion model, and the model built from
    the group's table (a ConfigError naming the scenario file and ``obstacles[g].motion``)."""
    group = scenario.obstacles[g]
    info = registry.get("motion_model", group.motion.name)
    model: MotionModel = build(
        info.target,
        group.motion.params,
        scenario.source,
        f"obstacles[{g}].motion",
        f"motion model {group.motion.name!r}",
    )
    return info, model


def _drawn_starts(scenario: Scenario, group: Any, model: Any, info: Any, rng: np.random.Generator, where: str):
    """(M, 2) [m] the starts a reactive model that supplies them draws (its ``draw_starts``)
    from the group's spawn stream, told the group's radius and the robot's start, goal and
    radius."""
    who = f"motion model {group.motion.name!r} (plugin {info.plugin!r}) at {scenario.source}: {where}"
    draw = getattr(model, "draw_starts", None)
    if draw is None:
        raise PluginError(
            f"{who} is reactive and supplies its own starts, but has no draw_starts(rng, radius_m=..., "
            "robot_start=..., robot_goal=..., robot_radius_m=...) to draw them"
        )
    robot = scenario.robot
    starts = np.asarray(
        plugin_call(
            who,
            "draw_starts",
            None,
            lambda: draw(
                rng,
                radius_m=group.radius_m,
                robot_start=robot.start,
                robot_goal=robot.goal,
                robot_radius_m=robot.limits.radius_m,
            ),
            passes=(ConfigError, PluginError),
        ),
        dtype=float,
    )
    if starts.ndim != 2 or starts.shape[1:] != (2,) or not np.isfinite(starts).all():
        raise PluginError(f"{who}: draw_starts returned {starts.shape} values; expected (M, 2) finite positions [m]")
    return starts


def _world(scenario: Scenario, g: int, m: int) -> dict[str, Any]:
    """What a motion model of group ``g`` is told of the world (MotionModel.generate's
    ``world``), for ``m`` obstacles started by the scenario (0 where the model supplies them)."""
    return {
        "arena": scenario.arena.polygon,
        "radii": np.full(m, scenario.obstacles[g].radius_m),
        "scenario_dir": str(Path(scenario.source).parent),
        "robot_start": scenario.robot.start,
    }
