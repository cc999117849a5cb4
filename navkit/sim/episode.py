"""One episode: a robot and its local planner in a scenario, tick by tick.

The robot follows the commanded (v, omega), which the planner draws from the dynamic
window (so the acceleration limits hold), with the discrete unicycle update of Hahn 2025,
Eq. 14: within one control period it moves along a straight segment. Obstacles replay
trajectories generated once per trial (:func:`navkit.sim.motion.generate_obstacle_motion`),
sampled at the control period and straight between samples. Collisions are tested
continuously over each tick (:mod:`navkit.sim.contact`). Besides the outcome, an episode's
metrics (:class:`EpisodeMetrics`) diagnose how it went: the time with nothing admissible,
the time the robot stood (nearly) still, and one record per contact. docs/formats.md
defines each field.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from navkit import kernels
from navkit.assembly.loading import Plugins
from navkit.assembly.parameters import build
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import NavkitError, plugin_call
from navkit.local_planner import LocalPlanner
from navkit.plugin.components import Sensor
from navkit.plugin.obstacles import ObstacleObservations
from navkit.plugin.robot import RobotState
from navkit.sim.budget import UNTIMED, Budget, BudgetAlarm, EpisodeWatch, Untimed
from navkit.sim.contact import (
    arena_exit_fraction,
    contact_record,
    goal_fraction,
    tick_clearance,
)
from navkit.sim.metrics import EpisodeMetrics
from navkit.sim.motion import Crowds, ObstacleMotion, generate_obstacle_motion
from navkit.sim.scenario import Scenario
from navkit.sim.streams import sensor_key, stream
from navkit.sim.trace import EpisodeTrace, PlanningTimes

OUTCOMES = ("goal", "collision", "timeout")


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
        chain.append(
            (spec.label, build(info.target, spec.params, scenario.source, spec.key_path, f"sensor {spec.name!r}"))
        )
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
    the episode ends before its time limit (:class:`navkit.experiments.progress.Progress`).
    budget: wall-clock budgets of each tick and of the episode (:class:`navkit.sim.budget.Budget`;
    default: none). One exceeded raises :class:`navkit.sim.budget.BudgetExceeded` naming the
    part that took the time; a budget never changes a result. While the episode runs,
    ``planner.stage_clock`` is ``time.perf_counter`` (the planner's own is put back after).

    Memory stays flat however many ticks run: every metric is a running count, sum or
    extreme, the planning times go into a fixed histogram (:class:`PlanningTimes`), the
    trace is written out tick by tick, and a tick's decision is dropped at the next. Only
    ``contacts`` grows, by one record per contact begun (docs/memory.md).
    """
    arguments = dict(
        seed=seed, motion=motion, plugins=plugins, planner_name=planner_name, record=record, progress=progress
    )
    if budget is None or not budget.active:
        return _run_episode(scenario, planner, registry, watch=UNTIMED, **arguments)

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
    scenario: Scenario,
    planner: LocalPlanner,
    registry: ComponentRegistry,
    *,
    seed: int,
    motion: ObstacleMotion | None,
    plugins: Plugins | None,
    planner_name: str,
    record: bool,
    progress: Callable[[int, int], None] | None,
    watch: EpisodeWatch | Untimed,
) -> EpisodeResult:
    """:func:`run_episode`, its parts timed by ``watch`` (:data:`navkit.sim.budget.UNTIMED`: not timed)."""
    if motion is None:
        motion = watch.call(
            "the motion models generating the obstacle motion", generate_obstacle_motion, scenario, registry, seed
        )
    robot = scenario.robot
    limits = robot.limits
    dt = scenario.control_period_s
    goal = np.asarray(robot.goal, dtype=float)
    geometry = scenario.static_geometry
    if geometry is not None:
        shapely.prepare(geometry)
    sensors = _sensor_chain(scenario, registry)
    for s, (_, sensor) in enumerate(sensors):
        sensor.reset(stream(seed, sensor_key(s)))
    planner.reset(seed)
    crowds = None
    if motion.reactive:  # this episode's own copy, filled tick by tick
        motion = dataclasses.replace(motion, positions=np.array(motion.positions))
        crowds = Crowds(scenario, motion, motion.positions, geometry)
    if planner.predictor.needs_truth:
        if crowds is not None:
            labels = ", ".join(f"{g.label} ({g.model.name})" for g in motion.reactive)
            raise NavkitError(
                f"predictor {planner.predictor.name!r} reads the true future, which {scenario.source} does not have "
                f"before the episode: {labels} react to the robot as it drives"
            )
        planner.predictor.use_truth(motion)
    if plugins is not None:
        plugins.episode_start(scenario=scenario.name, planner=planner_name, seed=seed)

    state = RobotState(robot.start[0], robot.start[1], robot.heading_rad, 0.0, 0.0)
    horizon = len(planner.time_axis)
    trace = EpisodeTrace(motion.ids, motion.radii, horizon) if record else None
    plan_times = PlanningTimes()
    metrics = EpisodeMetrics(dt)
    arena_low = np.array([scenario.arena.x[0], scenario.arena.y[0]])
    arena_high = np.array([scenario.arena.x[1], scenario.arena.y[1]])

    # How each sensor is named, in an error and in a budget's message.
    sensor_names = [
        f"sensor {spec.label!r} (plugin {registry.get('sensor', spec.name).plugin!r})" for spec in scenario.sensors
    ]
    observer_name = "the observers' tick hook"
    if plugins is not None and watch is not UNTIMED:  # named with their plugins in a budget's message
        observers = sorted({impl.plugin_name for impl in plugins.manager.hook.tick.get_hookimpls()})
        observer_name = (
            f"the observers' tick hook (plugin{'s' if len(observers) > 1 else ''} {', '.join(map(repr, observers))})"
        )

    for i in range(scenario.n_ticks):
        now = i * dt
        watch.begin_tick(now)
        present = np.isfinite(motion.positions[:, i, 0])
        truth = ObstacleObservations(motion.ids[present], motion.positions[present, i], motion.radii[present], now)
        observed = truth
        for (_label, sensor), name in zip(sensors, sensor_names, strict=True):
            observed = plugin_call(name, "sense", now, watch.call, name, sensor.sense, observed)
        watch.planning(planner)
        t0 = time.perf_counter()
        decision = planner.plan(state, goal, observed, now_s=now)
        plan_times.add(time.perf_counter() - t0)
        watch.planned(planner)
        if plugins is not None:
            watch.call(
                observer_name,
                lambda now=now, state=state, decision=decision: plugins.tick(now_s=now, state=state, decision=decision),
            )
        v, omega = decision.command
        n_admissible = int(decision.explanation.admissible.sum())
        metrics.decided(decision.braking, decision.fallback, n_admissible, state.v)

        start = np.array([state.x, state.y])
        end = start + v * dt * np.array([math.cos(state.theta), math.sin(state.theta)])
        next_state = RobotState(end[0], end[1], state.theta + omega * dt, v, omega)
        if metrics.left_arena_s is None:
            s_out = arena_exit_fraction(start, end, arena_low, arena_high)
            if s_out is not None:
                metrics.left_arena_s = round(now + s_out * dt, 9)

        if crowds is not None:  # the reactive groups move on, seeing the robot as it is now
            crowds.step(i, state, watch)

        # Continuous collision test over the tick.
        now_at, next_at = motion.positions[:, i], motion.positions[:, i + 1]
        nearest_obstacle, closest_row, nearest_static = tick_clearance(
            start, end, now_at, next_at, motion.radii, limits.radius_m, geometry, v != 0
        )
        nearest = min(nearest_obstacle, nearest_static)
        if metrics.cleared(nearest, limits.d_safe):
            metrics.touched(
                contact_record(
                    now=now,
                    dt=dt,
                    tick=i,
                    theta=state.theta,
                    v=v,
                    start=start,
                    end=end,
                    radius_m=limits.radius_m,
                    motion=motion,
                    obstacle=closest_row if nearest_obstacle <= nearest_static else None,
                    geometry=geometry,
                    decision=decision,
                    ticks_without_admissible=metrics.no_admissible_run,
                )
            )

        if trace is not None:
            trace.append(
                time_s=now,
                robot=np.array([state.x, state.y, state.theta, state.v, state.omega]),
                command=(v, omega),
                braking=decision.braking,
                fallback=decision.fallback,
                admissible=n_admissible,
                true_positions=motion.positions[:, i],
                observed_ids=observed.ids,
                observed_positions=observed.positions,
                predicted_ids=decision.prediction.ids,
                predicted_positions=decision.prediction.positions,
                nearest_surface_m=nearest,
            )

        metrics.moved(v, omega)
        watch.end_tick()
        if progress is not None:
            progress(metrics.ticks, scenario.n_ticks)
        state = next_state
        if metrics.in_contact and scenario.stop_on_collision:
            metrics.outcome = "collision"
            break
        reached = goal_fraction(start, end, goal, scenario.goal_tolerance_m)
        if reached is not None:
            metrics.outcome, metrics.arrival_time_s = "goal", round(now + reached * dt, 9)
            break

    if progress is not None and metrics.ticks < scenario.n_ticks:
        progress(metrics.ticks, metrics.ticks)
    if trace is not None:
        trace.final_robot = np.array([state.x, state.y, state.theta, state.v, state.omega])
    timing = {"planning_median_ms": plan_times.quantile_s(50) * 1e3, "planning_p95_ms": plan_times.quantile_s(95) * 1e3}
    if plugins is not None:
        plugins.episode_end(scenario=scenario.name, planner=planner_name, seed=seed, outcome=metrics.outcome)
    return EpisodeResult(metrics.as_dict(), timing, trace, motion)
