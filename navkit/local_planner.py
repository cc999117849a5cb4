"""The local planner: one control tick from observations to a velocity command.

    observations --predictor--> prediction (N, H, 2)
    state + limits + previous solution --trajectory generator--> first commands (K, 2),
        control sequences (K, H, 2), trajectories (K, H, 3), dynamic window
    context --constraints--> admissible (K,);  context --cost terms--> costs (T, K)
    selector: normalise, weight, sum, choose -> command; nothing admissible -> a fallback
    (escape: the least-bad candidate; or brake), said in the explanation

Components are called directly, once per tick, on the whole batch. Each component's
output is checked against its contract (:mod:`navkit.plugin.contracts`): every rule, or
only types, shapes, dtypes and finiteness for a component that declares
``per_tick_checks = "light"`` (it passes the conformance suite; ``NAVKIT_CHECKS=full``
checks everything). A misbehaving component is named in the error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from navkit.assembly.composition import (
    ComponentSpec,
    PlannerComposition,
    load_composition,
)
from navkit.assembly.loading import load_plugins
from navkit.assembly.parameters import build
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import ConfigError, NavkitError, PluginError, plugin_call, plugin_failure
from navkit.plugin.components import Predictor, TrajectoryGenerator, TrajectoryRequest
from navkit.plugin.context import TickContext
from navkit.plugin.contracts import (
    batch_problem,
    checked_lightly,
    checks_mode,
    constraint_problem,
    control_sequence_problem,
    cost_problem,
    prediction_problem,
    reachable_window,
    selection_problem,
)
from navkit.plugin.explanation import (
    CandidateEvaluation,
    Decision,
    Selection,
    TickExplanation,
)
from navkit.plugin.obstacles import ObstacleObservations
from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.rollout import rollout_time_axis
from navkit.plugin.window import DynamicWindow


@dataclass(frozen=True)
class _Named:
    label: str
    plugin: str
    component: Any
    #: Whether its output is checked lightly every tick (:func:`checked_lightly`).
    light: bool = False

    @cached_property
    def who(self) -> str:
        """How errors name the component: ``"cost term 'risk' (plugin 'navkit')"``."""
        return f"{self.component.kind.replace('_', ' ')} {self.label!r} (plugin {self.plugin!r})"

    @cached_property
    def stage(self) -> str:
        """Its key in :attr:`LocalPlanner.stage_times`: ``"constraint:<label>"``,
        ``"cost_term:<label>"``, or the kind for the others."""
        kind = self.component.kind
        return f"{kind}:{self.label}" if kind in ("constraint", "cost_term") else kind


@dataclass(frozen=True)
class _Stage:
    """A stage of a tick that is not one component's own method: who errors name, and its
    key in :attr:`LocalPlanner.stage_times`."""

    who: str
    stage: str


class LocalPlanner:
    """A planner assembled from components: call :meth:`plan` once per control tick.

    Build one with :func:`build_local_planner` (from a preset name or TOML path) or
    :meth:`from_composition`. A local planner holds the predictor's tracks, so use one
    per robot and episode, and :meth:`reset` it between episodes.
    """

    def __init__(
        self,
        composition: PlannerComposition,
        registry: ComponentRegistry,
        limits: RobotLimits,
        control_period_s: float,
        static_geometry: Any = None,
        checks: str | None = None,
    ) -> None:
        if not control_period_s > 0:
            raise ValueError(f"control_period_s: expected a positive number of seconds, found {control_period_s!r}")
        try:
            #: ``"declared"`` or ``"full"`` (:func:`navkit.plugin.contracts.checks_mode`).
            self.checks = checks_mode(checks)
        except ValueError as exc:
            raise NavkitError(str(exc)) from None
        self.composition = composition
        self.limits = limits
        self.control_period_s = float(control_period_s)
        self.static_geometry = static_geometry
        self.time_axis = rollout_time_axis(composition.rollout.horizon_s, composition.rollout.step_s)
        self.time_axis.setflags(write=False)
        self._generator = self._instantiate(composition.trajectories, registry)
        try:
            self._generator.component.check(limits, self.control_period_s, self.time_axis)
        except ValueError as exc:
            raise ConfigError(
                composition.source,
                composition.trajectories.key_path,
                f"trajectory generator {composition.trajectories.name!r}: {exc}",
            ) from None
        except Exception as exc:
            raise plugin_failure(self._generator.who, "check", exc) from exc
        self._previous: tuple[np.ndarray, float] | None = None
        self._last_now: float | None = None  # the latest tick's instant [s] this episode
        #: A clock (such as ``time.thread_time_ns``) to time each stage of :meth:`plan` with,
        #: or None (default: no timing). With a clock, each ``plan`` call fills
        #: :attr:`stage_times`: clock units per stage, ``"trajectory_generator"``,
        #: ``"predictor"``, ``"constraint:<label>"``, ``"cost_term:<label>"``, ``"selector"``
        #: and ``"checks"`` (everything else: the host's checks, the context, the explanation).
        self.stage_clock: Any = None
        self.stage_times: dict[str, int] = {}
        self._predictor = self._instantiate(composition.predictor, registry)
        self._selector = self._instantiate(composition.selector, registry)
        self._constraints = [self._instantiate(s, registry) for s in composition.constraints]
        self._cost_terms = [self._instantiate(s, registry) for s in composition.cost_terms]
        self._weights = np.array([s.weight for s in composition.cost_terms], dtype=float)
        self._weights.setflags(write=False)
        self._span_floors = np.array(
            [
                s.span_floor if s.span_floor is not None else t.component.span_floor
                for s, t in zip(composition.cost_terms, self._cost_terms, strict=True)
            ],
            dtype=float,
        )
        self._span_floors.setflags(write=False)
        self._templates = MappingProxyType({c.label: c.component.rejection for c in self._constraints})
        every = (self._generator, self._predictor, self._selector, *self._constraints, *self._cost_terms)
        self._stage_names = {named.stage: named.who for named in every}
        self._stage_names["checks"] = "navkit's checks of the planner's components"
        self._stage_names["fused"] = f"{self._selector.who}'s fused evaluation of the constraints and cost terms"
        #: The selector's fused evaluation (``Selector.fuse``), asked once; never under full checks.
        self._fused: Any = None
        self._fused_stage = _Stage(self._selector.who, "fused")
        if self.checks == "declared":
            self._fused = self._guard(
                self._selector,
                "fuse",
                None,
                self._selector.component.fuse,
                tuple(c.component for c in self._constraints),
                tuple(t.component for t in self._cost_terms),
            )

    @classmethod
    def from_composition(
        cls, composition: PlannerComposition, registry: ComponentRegistry, **kwargs: Any
    ) -> LocalPlanner:
        """Same as the constructor; for symmetry with :func:`build_local_planner`."""
        return cls(composition, registry, **kwargs)

    def _instantiate(self, spec: ComponentSpec, registry: ComponentRegistry) -> _Named:
        info = registry.get(spec.kind, spec.name)
        what = f"{spec.kind.replace('_', ' ')} {spec.name!r}"
        component = build(info.target, spec.params, self.composition.source, spec.key_path, what)
        named = _Named(spec.label, info.plugin, component)
        try:
            light = checked_lightly(component, self.checks)
        except ValueError as exc:
            raise PluginError(f"{named.who} {exc}") from None
        return _Named(spec.label, info.plugin, component, light)

    def stage_component(self, stage: str) -> str:
        """Who a key of :attr:`stage_times` is, as errors name it: ``"cost term 'risk'
        (plugin 'navkit')"``; ``"checks"`` is navkit's own work. Raises KeyError for a key
        that is no stage of this planner."""
        return self._stage_names[stage]

    @property
    def predictor(self) -> Predictor:
        return self._predictor.component

    @property
    def trajectory_generator(self) -> TrajectoryGenerator:
        return self._generator.component

    @property
    def weights(self) -> np.ndarray:
        """(T,) the cost terms' weights, in composition order (read-only)."""
        return self._weights

    @property
    def span_floors(self) -> np.ndarray:
        """(T,) the cost terms' normalisation floors (composition value or the term's default)."""
        return self._span_floors

    @property
    def term_names(self) -> tuple[str, ...]:
        return tuple(t.label for t in self._cost_terms)

    @property
    def constraint_names(self) -> tuple[str, ...]:
        return tuple(c.label for c in self._constraints)

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode: forget the predictor's tracks and the previous solution, and
        restart the trajectory generator (``seed``, the trial's seed, goes to it)."""
        self._guard(self._predictor, "reset", None, self.predictor.reset)
        self._guard(self._generator, "reset", None, self.trajectory_generator.reset, seed)
        self._previous = None
        self._last_now = None

    def plan(
        self,
        state: RobotState,
        goal: ArrayLike,
        obstacles: ObstacleObservations,
        now_s: float | None = None,
    ) -> Decision:
        """Plan one control tick.

        Parameters
        ----------
        state: the robot's current state.
        goal: (2,) goal position x, y [m].
        obstacles: this tick's observations (fed to the predictor).
        now_s: the tick's instant [s]; defaults to ``obstacles.time_s``.

        Returns a :class:`~navkit.plugin.explanation.Decision`: the command (within the dynamic
        window and the robot's limits), whether the robot brakes, and the explanation.
        """
        if self.stage_clock is not None:
            self.stage_times = {}
            started = self.stage_clock()
            decision = self._plan(state, goal, obstacles, now_s)
            self.stage_times["checks"] = self.stage_clock() - started - sum(self.stage_times.values())
            return decision
        return self._plan(state, goal, obstacles, now_s)

    def _plan(
        self, state: RobotState, goal: ArrayLike, obstacles: ObstacleObservations, now_s: float | None
    ) -> Decision:
        now, goal_xy = _check_inputs(state, goal, obstacles, now_s)
        if self._last_now is not None and now < self._last_now:
            # The caller's mistake, named as such before any component sees it.
            raise NavkitError(
                f"plan: now_s = {now} s is before the previous tick's {self._last_now} s: ticks must come in time "
                "order within an episode (call reset() to start a new one)"
            )
        self._last_now = now
        previous, previous_time = self._previous if self._previous is not None else (None, None)
        request = TrajectoryRequest(
            now, state, self.limits, self.control_period_s, self.time_axis, previous, previous_time
        )
        batch = self._guard(self._generator, "generate", now, self.trajectory_generator.generate, request)
        candidates, controls, trajectories, window = self._check_batch(batch, state, now)

        self._guard(self._predictor, "observe", now, self.predictor.observe, obstacles)
        tracked = self._guard(self._predictor, "tracked", now, self.predictor.tracked, now)
        prediction = self._guard(self._predictor, "predict", now, self.predictor.predict, now + self.time_axis)
        self._check_prediction(prediction, tracked, obstacles, now)
        context = TickContext(
            now_s=now,
            state=state,
            limits=self.limits,
            goal=goal_xy,
            candidates=candidates,
            time_axis=self.time_axis,
            trajectories=trajectories,
            obstacles=tracked,
            prediction=prediction,
            window=window,
            static_geometry=self.static_geometry,
            controls=controls,
            control_period_s=self.control_period_s,
        )
        candidates, controls, trajectories = context.candidates, context.controls, context.trajectories
        k = candidates.shape[0]
        admissible = np.ones(k, dtype=bool)
        longest = max((len(c.label) for c in self._constraints), default=1)
        rejected_by = np.full(k, "", dtype=f"<U{longest}")
        violation_time = np.full(k, np.nan)
        obstacle_id = np.full(k, -1, dtype=np.int64)
        # For the fallback: the earliest violation by any constraint about obstacles, and
        # whether a constraint about static geometry rejects the candidate.
        earliest_time = np.full(k, np.nan)
        earliest_obstacle = np.full(k, -1, dtype=np.int64)
        static_violation = np.zeros(k, dtype=bool)
        fused = self._evaluate_fused(context, k, now) if self._fused is not None else None
        for c, named in enumerate(self._constraints):
            if fused is None:
                result = self._guard(named, "evaluate", now, named.component.evaluate, context)
                self._check_constraint(named, result, k, now)
            else:
                result = fused[0][c]
            rejected = ~result.admissible
            newly = rejected & admissible
            rejected_by[newly] = named.label
            violation_time[newly] = result.violation_time_s[newly]
            obstacle_id[newly] = result.obstacle_id[newly]
            admissible &= result.admissible
            if named.component.static:
                static_violation |= rejected
            else:
                sooner = rejected & (np.isnan(earliest_time) | (result.violation_time_s < earliest_time))
                earliest_time[sooner] = result.violation_time_s[sooner]
                earliest_obstacle[sooner] = result.obstacle_id[sooner]

        if fused is None:
            raw = np.empty((len(self._cost_terms), k))
            for t, named in enumerate(self._cost_terms):
                cost = self._guard(named, "cost", now, named.component.cost, context)
                raw[t] = self._check_cost(named, cost, k, admissible, now)
        else:
            raw = np.array(fused[1], dtype=float)
            if not self._selector.light:
                for t, named in enumerate(self._cost_terms):
                    problem = cost_problem(raw[t], k, admissible)
                    if problem is not None:
                        raise self._fail(self._selector, now, f"fused evaluation, {named.who}: {problem}")
        raw.setflags(write=False)
        admissible.setflags(write=False)

        for a in (earliest_time, earliest_obstacle, static_violation):
            a.setflags(write=False)
        evaluation = CandidateEvaluation(
            self.term_names,
            self._weights,
            raw,
            admissible,
            self._span_floors,
            violation_time_s=earliest_time,
            obstacle_id=earliest_obstacle,
            static_violation=static_violation,
        )
        selection = self._guard(self._selector, "select", now, self._selector.component.select, context, evaluation)
        self._check_selection(selection, candidates, len(self._cost_terms), now)
        v, omega = (float(c) for c in selection.command)
        if not (np.isfinite(v) and np.isfinite(omega) and window.contains(v, omega)):
            raise PluginError(
                f"{self._selector.who} at t={now:.3f} s chose "
                f"({v!r}, {omega!r}), outside the dynamic window [{window.v_low:.4g}, {window.v_high:.4g}] m/s x "
                f"[{window.omega_low:.4g}, {window.omega_high:.4g}] rad/s"
            )
        if not self._selector.light:
            self._check_choice(selection, (v, omega), candidates, admissible, now)
        solution = self._solution(selection, controls, (v, omega), now)
        self._previous = (solution, now)
        weighted = self._weights[:, None] * selection.normalised_costs
        explanation = TickExplanation(
            candidates=candidates,
            trajectories=trajectories,
            term_names=self.term_names,
            weights=self._weights.copy(),
            raw_costs=raw,
            normalised_costs=selection.normalised_costs,
            weighted_costs=weighted,
            total_cost=selection.total_cost,
            admissible=admissible,
            rejected_by=rejected_by,
            violation_time_s=violation_time,
            obstacle_id=obstacle_id,
            rejection_templates=self._templates,
            fallback=str(selection.fallback),
            fallback_reason=str(selection.fallback_reason),
            controls=controls,
            solution=solution,
            generator=self._generator.label,
        )
        return Decision((v, omega), bool(selection.braking), int(selection.index), window, explanation, prediction)

    def _evaluate_fused(self, context: TickContext, k: int, now: float) -> tuple[list[Any], Any] | None:
        """The selector's fused evaluation of this tick (``Selector.fuse``), or None where it
        does not apply. A selector checked in full has its results checked as the
        components' own would be: one result per constraint and (T, K) costs."""
        fused = self._guard(self._fused_stage, "evaluate (fused)", now, self._fused.evaluate, context)
        if fused is None:
            return None
        if not self._selector.light:
            problem = None
            try:
                results, raw = fused
                results = list(results)
            except (TypeError, ValueError):
                problem = f"fused evaluation: expected (constraint results, costs), found {type(fused).__name__}"
            else:
                if len(results) != len(self._constraints):
                    problem = (
                        f"fused evaluation: {len(results)} constraint results for {len(self._constraints)} constraints"
                    )
                elif np.shape(raw) != (len(self._cost_terms), k):
                    problem = f"fused evaluation: costs of shape {np.shape(raw)}, expected {(len(self._cost_terms), k)}"
                else:
                    for named, result in zip(self._constraints, results, strict=True):
                        problem = constraint_problem(result, k)
                        if problem is not None:
                            problem = f"fused evaluation, {named.who}: {problem}"
                            break
            if problem is not None:
                raise self._fail(self._selector, now, problem)
            return results, raw
        return list(fused[0]), fused[1]

    # --- checks on what components return ---------------------------------------------

    def _check_batch(
        self, batch: Any, state: RobotState, now: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, DynamicWindow]:
        """The generator's batch, checked against its contract
        (:func:`navkit.plugin.contracts.batch_problem`; only the shape, dtype and
        finiteness rules for a generator checked lightly), its
        arrays made read-only. Returns them with the reachable window, which the context,
        the decision and the braking fallback use."""
        named = self._generator
        bounded = named.component.acceleration_bounded
        reachable = reachable_window(state, self.limits, self.control_period_s, bounded)
        problem = batch_problem(
            batch,
            state,
            self.limits,
            reachable,
            self.time_axis,
            bounded,
            light=named.light,
        )
        if problem is not None:
            raise self._fail(named, now, problem)
        for a in (batch.commands, batch.controls, batch.trajectories):
            a.setflags(write=False)  # fresh arrays of this tick: the context shares rather than copies them
        return batch.commands, batch.controls, batch.trajectories, reachable

    def _solution(
        self, selection: Selection, controls: np.ndarray, command: tuple[float, float], now: float
    ) -> np.ndarray:
        """(H, 2) the plan of this tick: the planner's control sequence, else the chosen
        candidate's, else (braking) the command held."""
        h = self.time_axis.shape[0]
        if selection.control_sequence is not None:
            sequence = np.array(selection.control_sequence, dtype=float)
            problem = control_sequence_problem(sequence, h, command)
            if problem is not None:
                raise self._fail(self._selector, now, problem)
        elif selection.index >= 0:
            sequence = np.array(controls[selection.index])
        else:
            sequence = np.tile(np.asarray(command, dtype=float), (h, 1))
        sequence.setflags(write=False)
        return sequence

    def _guard(self, named: _Named, method: str, now: float | None, fn: Any, *args: Any) -> Any:
        """``fn(*args)``, a component's code, through :func:`navkit.errors.plugin_call`, timed
        into :attr:`stage_times` when a stage clock is set."""
        if self.stage_clock is None:
            return plugin_call(named.who, method, now, fn, *args)
        start = self.stage_clock()
        try:
            return plugin_call(named.who, method, now, fn, *args)
        finally:
            stage = named.stage
            self.stage_times[stage] = self.stage_times.get(stage, 0) + self.stage_clock() - start

    def _fail(self, named: _Named, now: float, problem: str) -> PluginError:
        return PluginError(f"{named.who} at t={now:.3f} s: {problem}")

    def _check_prediction(self, prediction: Any, tracked: Any, obstacles: ObstacleObservations, now: float) -> None:
        problem = prediction_problem(prediction, tracked, obstacles.ids, self.time_axis.shape[0])
        if problem is not None:
            raise self._fail(self._predictor, now, problem)

    def _check_selection(self, selection: Any, candidates: np.ndarray, t: int, now: float) -> None:
        problem = selection_problem(selection, candidates.shape[0], t, light=self._selector.light)
        if problem is not None:
            raise self._fail(self._selector, now, problem)

    def _check_choice(
        self,
        selection: Selection,
        command: tuple[float, float],
        candidates: np.ndarray,
        admissible: np.ndarray,
        now: float,
    ) -> None:
        """The selector's choice against the tick: a fallback exactly when nothing is
        admissible, an admissible candidate without one, and the command of the chosen row."""
        if admissible.any() == bool(selection.fallback):
            problem = (
                f"fallback {selection.fallback!r} although {int(admissible.sum())} candidates are admissible"
                if selection.fallback
                else "no fallback named although no candidate is admissible"
            )
            raise self._fail(self._selector, now, problem)
        if not selection.fallback and selection.index >= 0 and not admissible[selection.index]:
            raise self._fail(
                self._selector, now, f"chose candidate {selection.index}, which is not admissible, without a fallback"
            )
        v, omega = command
        if selection.index >= 0 and not (
            v == candidates[selection.index, 0] and omega == candidates[selection.index, 1]
        ):
            chosen = tuple(float(c) for c in candidates[selection.index])
            raise self._fail(
                self._selector, now, f"command ({v!r}, {omega!r}) is not candidate {selection.index} {chosen}"
            )

    def _check_constraint(self, named: _Named, result: Any, k: int, now: float) -> None:
        problem = constraint_problem(result, k)
        if problem is not None:
            raise self._fail(named, now, problem)

    def _check_cost(self, named: _Named, cost: Any, k: int, admissible: np.ndarray, now: float) -> np.ndarray:
        problem = cost_problem(cost, k, admissible)
        if problem is not None:
            raise self._fail(named, now, problem)
        return np.asarray(cost)  # converted to float by the assignment into the (T, K) cost array


def _check_inputs(state: Any, goal: Any, obstacles: Any, now_s: Any) -> tuple[float, np.ndarray]:
    """The caller's inputs, checked before any component sees them."""
    if not isinstance(state, RobotState):
        raise NavkitError(f"plan: state: expected a navkit.RobotState, found {type(state).__name__}")
    if not isinstance(obstacles, ObstacleObservations):
        raise NavkitError(
            "plan: obstacles: expected navkit.ObstacleObservations (see navkit.observations), found "
            f"{type(obstacles).__name__}"
        )
    try:
        goal_xy = np.asarray(goal, dtype=float)
    except (TypeError, ValueError):
        raise NavkitError(f"plan: goal: expected (x, y) in metres, found {goal!r}") from None
    if goal_xy.shape != (2,) or not np.all(np.isfinite(goal_xy)):
        raise NavkitError(f"plan: goal: expected two finite numbers (x, y) in metres, found {goal!r}")
    now = obstacles.time_s if now_s is None else float(now_s)
    if not np.isfinite(now):
        raise NavkitError(f"plan: now_s: expected a finite time in seconds, found {now_s!r}")
    if now < obstacles.time_s:
        raise NavkitError(f"plan: now_s = {now} s is before the observations' time {obstacles.time_s} s")
    return now, goal_xy


def build_local_planner(
    composition: str | Path | PlannerComposition,
    *,
    limits: RobotLimits | None = None,
    control_period_s: float = 0.1,
    registry: ComponentRegistry | None = None,
    static_geometry: Any = None,
    checks: str | None = None,
) -> LocalPlanner:
    """A local planner from a preset name (``"enhanced"``), a TOML path or a composition.

    limits: the robot's limits (default: Table 1 of Hahn 2025, see :class:`RobotLimits`).
    control_period_s: time between ticks [s]; the dynamic window spans one period.
    registry: components to build from; default: a fresh load of every installed plugin.
    checks: ``"declared"`` or ``"full"`` (:func:`navkit.plugin.contracts.checks_mode`;
    default: ``NAVKIT_CHECKS``, else ``"declared"``).
    """
    if registry is None:
        registry = load_plugins().registry
    if not isinstance(composition, PlannerComposition):
        composition = load_composition(composition, registry)
    return LocalPlanner(composition, registry, limits or RobotLimits(), control_period_s, static_geometry, checks)


def observations(
    positions: ArrayLike, radii: float | ArrayLike, time_s: float, ids: Sequence[int] | None = None
) -> ObstacleObservations:
    """Shorthand for :class:`ObstacleObservations`: ids default to 0..N-1, a scalar radius is shared.

    positions: (N, 2) x, y [m], or an empty sequence for no obstacle; any other shape is an
    error, never reshaped (a flat [x0, y0, x1, y1] is not read as two obstacles).
    radii: one radius [m] for every obstacle, or (N,), one each.
    """
    try:
        pos = np.asarray(positions, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"observations: positions: expected (N, 2) numbers, x, y [m] per obstacle, found {positions!r}"
        ) from None
    if pos.shape == (0,):
        pos = pos.reshape(0, 2)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(
            f"observations: positions: expected shape (N, 2), x, y [m] per obstacle, found shape {pos.shape}"
        )
    n = pos.shape[0]
    try:
        r = np.asarray(radii, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"observations: radii: expected one radius [m] or N = {n} radii, found {radii!r}") from None
    if r.ndim == 0:
        r = np.full(n, r)
    elif r.shape != (n,):
        raise ValueError(
            f"observations: radii: expected one radius [m] or shape ({n},), one per position (positions {pos.shape}), "
            f"found shape {r.shape}"
        )
    return ObstacleObservations(np.arange(n) if ids is None else np.asarray(ids), pos, r, time_s)
