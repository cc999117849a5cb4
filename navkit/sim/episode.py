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
from navkit.plugin.explanation import Decision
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


class Episode:
    """One episode's world, stepped tick by tick: the scenario, the trial's obstacle motion
    and sensors, the robot, the collision tests and the metrics. :func:`run_episode` drives
    it with a local planner; a caller with its own policy (``navkit.envs``) drives it the
    same way, so that both follow one set of rules.

    Each tick: :meth:`observe` gives what the robot senses now, then :meth:`step` executes
    a command (v [m/s], omega [rad/s]) over one control period, with the tick's planning
    ``decision`` for the metrics and the trace. :attr:`done` says when the episode has
    ended (goal, collision with ``stop_on_collision``, or the time limit); :meth:`result`
    gives its :class:`EpisodeResult`.

    motion: the trial's obstacle motion (generated from ``seed`` if not given). horizon:
    the rollout steps H of the decisions' predictions, for the trace. record: keep the
    per-tick trace. watch: times the parts (:data:`navkit.sim.budget.UNTIMED`: not timed).
    """

    def __init__(
        self,
        scenario: Scenario,
        registry: ComponentRegistry,
        *,
        seed: int,
        motion: ObstacleMotion | None = None,
        horizon: int = 0,
        record: bool = True,
        watch: EpisodeWatch | Untimed = UNTIMED,
    ) -> None:
        if motion is None:
            motion = watch.call(
                "the motion models generating the obstacle motion", generate_obstacle_motion, scenario, registry, seed
            )
        self.scenario, self.seed, self.watch = scenario, seed, watch
        robot = scenario.robot
        self.limits = robot.limits
        self.dt = scenario.control_period_s
        self.goal = np.asarray(robot.goal, dtype=float)
        self.geometry = scenario.static_geometry
        if self.geometry is not None:
            shapely.prepare(self.geometry)
        self.sensors = _sensor_chain(scenario, registry)
        for s, (_, sensor) in enumerate(self.sensors):
            sensor.reset(stream(seed, sensor_key(s)))
        self.crowds = None
        if motion.reactive:  # this episode's own copy, filled tick by tick
            motion = dataclasses.replace(motion, positions=np.array(motion.positions))
            self.crowds = Crowds(scenario, motion, motion.positions, self.geometry)
        self.motion = motion
        self.state = RobotState(robot.start[0], robot.start[1], robot.heading_rad, 0.0, 0.0)
        self.trace = EpisodeTrace(motion.ids, motion.radii, horizon) if record else None
        self.metrics = EpisodeMetrics(self.dt)
        self.arena_low = np.array([scenario.arena.x[0], scenario.arena.y[0]])
        self.arena_high = np.array([scenario.arena.x[1], scenario.arena.y[1]])
        # How each sensor is named, in an error and in a budget's message.
        self.sensor_names = [
            f"sensor {spec.label!r} (plugin {registry.get('sensor', spec.name).plugin!r})" for spec in scenario.sensors
        ]
        self.tick = 0
        self.done = scenario.n_ticks == 0
        #: [m] the least surface distance to any obstacle or static geometry over the last tick
        self.last_nearest_m = math.inf
        self._observed: ObstacleObservations | None = None

    @property
    def now_s(self) -> float:
        """[s] the instant of the current tick."""
        return self.tick * self.dt

    def observe(self) -> ObstacleObservations:
        """What the robot senses at the current tick: the obstacles present, through the
        scenario's sensors in order. Begins the tick (for the watch)."""
        i, now = self.tick, self.now_s
        self.watch.begin_tick(now)
        motion = self.motion
        present = np.isfinite(motion.positions[:, i, 0])
        observed = ObstacleObservations(motion.ids[present], motion.positions[present, i], motion.radii[present], now)
        for (_label, sensor), name in zip(self.sensors, self.sensor_names, strict=True):
            observed = plugin_call(name, "sense", now, self.watch.call, name, sensor.sense, observed)
        self._observed = observed
        return observed

    def step(self, command: tuple[float, float], decision: Decision) -> None:
        """Execute ``command`` (v [m/s], omega [rad/s]) over this tick's control period:
        the robot moves, the reactive groups move on, contacts are tested over the tick,
        the metrics and the trace take the tick; then the episode ends if the robot
        reached the goal, collided (with ``stop_on_collision``) or ran out of time.
        ``decision``: the tick's planning decision, for the metrics (braking, fallback,
        admissible count), a contact's record and the trace's prediction."""
        if self.done:
            raise NavkitError(f"{self.scenario.name}: the episode has ended ({self.metrics.outcome}); start another")
        observed = self._observed if self._observed is not None else self.observe()
        self._observed = None
        i, now, dt, state, metrics, motion = self.tick, self.now_s, self.dt, self.state, self.metrics, self.motion
        v, omega = command
        n_admissible = int(decision.explanation.admissible.sum())
        metrics.decided(decision.braking, decision.fallback, n_admissible, state.v)

        start = np.array([state.x, state.y])
        end = start + v * dt * np.array([math.cos(state.theta), math.sin(state.theta)])
        next_state = RobotState(end[0], end[1], state.theta + omega * dt, v, omega)
        if metrics.left_arena_s is None:
            s_out = arena_exit_fraction(start, end, self.arena_low, self.arena_high)
            if s_out is not None:
                metrics.left_arena_s = round(now + s_out * dt, 9)

        if self.crowds is not None:  # the reactive groups move on, seeing the robot as it is now
            self.crowds.step(i, state, self.watch)

        # Continuous collision test over the tick.
        now_at, next_at = motion.positions[:, i], motion.positions[:, i + 1]
        radius_m = self.limits.radius_m
        nearest_obstacle, closest_row, nearest_static = tick_clearance(
            start, end, now_at, next_at, motion.radii, radius_m, self.geometry, v != 0
        )
        nearest = min(nearest_obstacle, nearest_static)
        present = np.isfinite(now_at[:, 0])
        surfaces = (
            np.hypot(now_at[present, 0] - start[0], now_at[present, 1] - start[1]) - motion.radii[present] - radius_m
        )
        metrics.near_people(nearest_obstacle, float(surfaces.min()) if surfaces.size else math.inf)
        if metrics.cleared(nearest, self.limits.d_safe):
            metrics.touched(
                contact_record(
                    now=now,
                    dt=dt,
                    tick=i,
                    theta=state.theta,
                    v=v,
                    start=start,
                    end=end,
                    radius_m=radius_m,
                    motion=motion,
                    obstacle=closest_row if nearest_obstacle <= nearest_static else None,
                    geometry=self.geometry,
                    decision=decision,
                    ticks_without_admissible=metrics.no_admissible_run,
                )
            )

        if self.trace is not None:
            self.trace.append(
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
        self.watch.end_tick()
        self.state = next_state
        self.tick += 1
        self.last_nearest_m = nearest
        if metrics.in_contact and self.scenario.stop_on_collision:
            metrics.outcome = "collision"
            self.done = True
            return
        reached = goal_fraction(start, end, self.goal, self.scenario.goal_tolerance_m)
        if reached is not None:
            metrics.outcome, metrics.arrival_time_s = "goal", round(now + reached * dt, 9)
            self.done = True
        elif self.tick >= self.scenario.n_ticks:
            self.done = True

    def result(self, timing: dict[str, float]) -> EpisodeResult:
        """The episode's result, with the wall-clock ``timing`` of its planning."""
        if self.trace is not None:
            s = self.state
            self.trace.final_robot = np.array([s.x, s.y, s.theta, s.v, s.omega])
        return EpisodeResult(self.metrics.as_dict(), timing, self.trace, self.motion)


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
    episode = Episode(
        scenario, registry, seed=seed, motion=motion, horizon=len(planner.time_axis), record=record, watch=watch
    )
    planner.reset(seed)
    check_truth(planner, episode)
    if plugins is not None:
        plugins.episode_start(scenario=scenario.name, planner=planner_name, seed=seed)

    plan_times = PlanningTimes()
    observer_name = "the observers' tick hook"
    if plugins is not None and watch is not UNTIMED:  # named with their plugins in a budget's message
        observers = sorted({impl.plugin_name for impl in plugins.manager.hook.tick.get_hookimpls()})
        observer_name = (
            f"the observers' tick hook (plugin{'s' if len(observers) > 1 else ''} {', '.join(map(repr, observers))})"
        )

    goal = episode.goal
    while not episode.done:
        now, state = episode.now_s, episode.state
        observed = episode.observe()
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
        episode.step(decision.command, decision)
        if progress is not None:
            progress(episode.metrics.ticks, scenario.n_ticks)

    if progress is not None and episode.metrics.ticks < scenario.n_ticks:
        progress(episode.metrics.ticks, episode.metrics.ticks)
    timing = {"planning_median_ms": plan_times.quantile_s(50) * 1e3, "planning_p95_ms": plan_times.quantile_s(95) * 1e3}
    if plugins is not None:
        plugins.episode_end(scenario=scenario.name, planner=planner_name, seed=seed, outcome=episode.metrics.outcome)
    return episode.result(timing)


def check_truth(planner: LocalPlanner, episode: Episode) -> None:
    """Hand a predictor that reads the true future (``needs_truth``) the episode's
    obstacle motion; refuse one in a scenario whose reactive groups have no future before
    the episode."""
    if not planner.predictor.needs_truth:
        return
    motion = episode.motion
    if episode.crowds is not None:
        labels = ", ".join(f"{g.label} ({g.model.name})" for g in motion.reactive)
        raise NavkitError(
            f"predictor {planner.predictor.name!r} reads the true future, which {episode.scenario.source} does not "
            f"have before the episode: {labels} react to the robot as it drives"
        )
    planner.predictor.use_truth(motion)
