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
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from navkit.components import MotionModel, Sensor
from navkit.config import build
from navkit.errors import ConfigError, PluginError
from navkit.local_planner import LocalPlanner
from navkit.obstacles import ObstacleObservations
from navkit.plugin_manager import Plugins
from navkit.registry import ComponentRegistry
from navkit.robot import RobotState
from navkit.scenario import Scenario

OUTCOMES = ("goal", "collision", "timeout")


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


def trial_seed(base_seed: int, trial: int) -> int:
    """The seed of trial ``trial`` (1-based) of a comparison with base seed ``base_seed``."""
    return base_seed + trial - 1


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
        m_hint = 0 if starts is None else len(starts)
        world = {
            "arena": arena, "radii": np.full(m_hint, group.radius_m), "scenario_dir": str(Path(scenario.source).parent),
        }
        try:
            positions = np.asarray(model.generate(starts, times, _rng(seed, g, 1), **world), dtype=float)
        except ConfigError:
            raise
        except Exception as exc:
            raise PluginError(f"motion model {group.motion.name!r} (plugin {info.plugin!r}) at {scenario.source}: {where} raised: {type(exc).__name__}: {exc}") from exc
        m = positions.shape[0] if positions.ndim == 3 else -1
        if positions.shape != (m, len(times), 2) or (starts is not None and m != len(starts)):
            raise PluginError(f"motion model {group.motion.name!r} (plugin {info.plugin!r}) returned shape {positions.shape}, expected ({m_hint or 'M'}, {len(times)}, 2)")
        if starts is not None and not group.positions:
            placed.extend((p, group.radius_m) for p in starts)
        all_positions.append(positions)
        all_radii.append(np.full(m, group.radius_m))
    if all_positions:
        positions = np.concatenate(all_positions)
        radii = np.concatenate(all_radii)
    else:
        positions, radii = np.zeros((0, len(times), 2)), np.zeros(0)
    for a in (positions, radii):
        a.setflags(write=False)
    return ObstacleMotion(np.arange(len(radii)), radii, times, positions)


def _spawn(scenario, group, placed, rng, geometry, where) -> NDArray[np.float64]:
    region = group.spawn or scenario.arena
    robot = scenario.robot
    keep_clear = [(np.asarray(robot.start), robot.radius_m), (np.asarray(robot.goal), robot.radius_m)] + list(placed)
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
        others = keep_clear + [(s, group.radius_m) for s in starts]
        if any(np.hypot(*(p - q)) - r - group.radius_m < group.min_start_gap_m for q, r in others):
            continue
        if geometry is not None and shapely.distance(shapely.Point(p), geometry) < group.radius_m + group.min_start_gap_m:
            continue
        starts.append(p)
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


@dataclass
class EpisodeTrace:
    """Per-tick record of an episode (see docs/formats.md). T ticks, M obstacles, H steps.

    time_s (T,); robot (T, 5) x, y, theta, v, omega at the start of each tick;
    command (T, 2); braking (T,) bool; admissible (T,) candidates admissible;
    true_positions (T, M, 2) NaN where absent; observed_positions (T, M, 2) NaN where
    not observed; predicted_positions (T, M, H, 2) NaN where not predicted;
    nearest_surface_m (T,) least surface distance during the tick; final robot pose
    ``final_robot`` (5,); obstacle_ids (M,) and obstacle_radii (M,) [m].
    """

    time_s: list[float] = field(default_factory=list)
    robot: list[NDArray[np.float64]] = field(default_factory=list)
    command: list[tuple[float, float]] = field(default_factory=list)
    braking: list[bool] = field(default_factory=list)
    admissible: list[int] = field(default_factory=list)
    true_positions: list[NDArray[np.float64]] = field(default_factory=list)
    observed_positions: list[NDArray[np.float64]] = field(default_factory=list)
    predicted_positions: list[NDArray[np.float64]] = field(default_factory=list)
    nearest_surface_m: list[float] = field(default_factory=list)
    final_robot: NDArray[np.float64] | None = None
    obstacle_ids: NDArray[np.int64] | None = None
    obstacle_radii: NDArray[np.float64] | None = None

    def arrays(self) -> dict[str, NDArray[Any]]:
        """The trace as arrays, ready for ``numpy.savez_compressed``."""
        return {
            "time_s": np.asarray(self.time_s), "robot": np.asarray(self.robot).reshape(-1, 5),
            "command": np.asarray(self.command).reshape(-1, 2), "braking": np.asarray(self.braking, dtype=bool),
            "admissible": np.asarray(self.admissible, dtype=np.int64),
            "true_positions": np.asarray(self.true_positions), "observed_positions": np.asarray(self.observed_positions),
            "predicted_positions": np.asarray(self.predicted_positions), "nearest_surface_m": np.asarray(self.nearest_surface_m),
            "final_robot": np.asarray(self.final_robot),
            "obstacle_ids": np.asarray(self.obstacle_ids), "obstacle_radii": np.asarray(self.obstacle_radii),
        }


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
) -> EpisodeResult:
    """Run one episode of ``planner`` in ``scenario`` with the trial's ``seed``.

    motion: the trial's obstacle motion (generated from ``seed`` if not given; pass the
    same object to every planner of a paired comparison). plugins: if given, its
    observers receive the lifecycle hooks. record: keep the per-tick trace.
    """
    motion = motion or generate_obstacle_motion(scenario, registry, seed)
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
    planner.reset()
    if planner.predictor.needs_truth:
        planner.predictor.use_truth(motion)
    if plugins is not None:
        plugins.episode_start(scenario=scenario.name, planner=planner_name, seed=seed)

    state = RobotState(robot.start[0], robot.start[1], robot.heading_rad, 0.0, 0.0)
    trace = EpisodeTrace() if record else None
    tick_times: list[float] = []
    outcome, arrival = "timeout", None
    path_length = 0.0
    min_clearance = math.inf
    time_near = 0.0
    collisions = 0
    in_contact = False
    omegas = [0.0]
    braking_ticks = 0
    horizon = len(planner.time_axis)
    m = len(motion.ids)

    for i in range(scenario.n_ticks):
        now = i * dt
        present = np.isfinite(motion.positions[:, i, 0])
        truth = ObstacleObservations(motion.ids[present], motion.positions[present, i], motion.radii[present], now)
        observed = truth
        for label, sensor in sensors:
            try:
                observed = sensor.sense(observed)
            except Exception as exc:
                raise PluginError(f"sensor {label!r} raised at t={now:.3f} s: {type(exc).__name__}: {exc}") from exc
        t0 = time.perf_counter()
        decision = planner.plan(state, goal, observed, now_s=now)
        tick_times.append(time.perf_counter() - t0)
        if plugins is not None:
            plugins.tick(now_s=now, state=state, decision=decision)
        v, omega = decision.command
        braking_ticks += decision.braking

        start = np.array([state.x, state.y])
        end = start + v * dt * np.array([math.cos(state.theta), math.sin(state.theta)])
        next_state = RobotState(end[0], end[1], state.theta + omega * dt, v, omega)

        # Continuous collision test over the tick.
        nearest = math.inf
        both = present & np.isfinite(motion.positions[:, i + 1, 0])
        if both.any():
            distance, _ = closest_approach(start, end, motion.positions[both, i], motion.positions[both, i + 1])
            nearest = float(np.min(distance - limits.radius_m - motion.radii[both]))
        if geometry is not None:
            swept = shapely.LineString([start, end]) if v != 0 else shapely.Point(start)
            nearest = min(nearest, float(shapely.distance(swept, geometry)) - limits.radius_m)
        min_clearance = min(min_clearance, nearest)
        if nearest < limits.d_safe:
            time_near += dt
        touching = nearest < 0
        if touching and not in_contact:
            collisions += 1
        in_contact = touching

        if trace is not None:
            trace.time_s.append(now)
            trace.robot.append(np.array([state.x, state.y, state.theta, state.v, state.omega]))
            trace.command.append((v, omega))
            trace.braking.append(decision.braking)
            trace.admissible.append(int(decision.explanation.admissible.sum()))
            trace.true_positions.append(motion.positions[:, i])
            obs_full = np.full((m, 2), np.nan)
            pred_full = np.full((m, horizon, 2), np.nan)
            index = np.searchsorted(motion.ids, observed.ids)
            obs_full[index] = observed.positions
            pred_full[np.searchsorted(motion.ids, decision.prediction.ids)] = decision.prediction.positions
            trace.observed_positions.append(obs_full)
            trace.predicted_positions.append(pred_full)
            trace.nearest_surface_m.append(nearest)

        path_length += abs(v) * dt
        omegas.append(omega)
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

    if trace is not None:
        trace.final_robot = np.array([state.x, state.y, state.theta, state.v, state.omega])
        trace.obstacle_ids = motion.ids
        trace.obstacle_radii = motion.radii
    ticks = len(omegas) - 1
    omega_arr = np.asarray(omegas)
    metrics = {
        "outcome": outcome,
        "arrival_time_s": arrival,
        "path_length_m": round(path_length, 9),
        "min_clearance_m": None if math.isinf(min_clearance) else round(min_clearance, 9),
        "time_near_s": round(time_near, 9),
        "collisions": collisions,
        "mean_abs_angular_acceleration": round(float(np.mean(np.abs(np.diff(omega_arr)) / dt)) if ticks else 0.0, 9),
        "ticks": ticks,
        "braking_ticks": int(braking_ticks),
    }
    times = np.asarray(tick_times) * 1e3
    timing = {
        "planning_median_ms": float(np.median(times)) if times.size else 0.0,
        "planning_p95_ms": float(np.percentile(times, 95)) if times.size else 0.0,
    }
    if plugins is not None:
        plugins.episode_end(scenario=scenario.name, planner=planner_name, seed=seed, outcome=outcome)
    return EpisodeResult(metrics, timing, trace, motion)
