"""The conformance suite: rules every component of a kind must follow.

One plain function per rule, named for the rule, so ``pytest -k <rule>`` selects it and
a failure names what was broken. Two entry points run the same checks:

* :func:`parametrize_with_checks`, a pytest decorator yielding one test per
  (component, check) pair::

      from navkit.testing.conformance import parametrize_with_checks
      from my_package import MyCost

      @parametrize_with_checks([MyCost()])
      def test_navkit_conformance(component, check):
          check(component)

* :func:`run_checks`, which works without pytest and returns the outcomes.

Checks are chosen by the component's kind. A component that knowingly breaks a rule
declares it as ``{check_name: reason}``: in its class attribute ``expected_failures``
(read wherever the component is checked, ``navkit check-plugin`` included), or in the
``expected_failures`` argument of the two entry points. Such checks are reported as
expected failures (pytest ``xfail``, strict), never silently skipped. Each check
receives a fresh deep copy of the component, so stateful components are not shared.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from shapely.geometry import box

from navkit.assembly.parameters import convert, parameters_of
from navkit.assembly.registry import own_docstring
from navkit.plugin.components import (
    KINDS,
    Component,
    Constraint,
    CostTerm,
    MotionModel,
    Predictor,
    Selector,
    Sensor,
    TrajectoryBatch,
    TrajectoryGenerator,
    TrajectoryRequest,
)
from navkit.plugin.context import TickContext
from navkit.plugin.contracts import (
    acceleration_problem,
    batch_problem,
    constraint_problem,
    cost_problem,
    limits_problem,
    motion_problem,
    reachable_window,
)
from navkit.plugin.explanation import CandidateEvaluation, Selection
from navkit.plugin.obstacles import ObstacleObservations, Prediction
from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.rollout import rollout_time_axis
from navkit.sim.motion import ObstacleMotion
from navkit.testing import make_context

Check = Callable[[Component], None]


class ConformanceError(AssertionError):
    """A component broke a rule of the conformance suite."""


def _fail(component: Component, rule: str, problem: str, *, fix: str) -> ConformanceError:
    """The error for ``component`` breaking ``rule``: what was found (``problem``), then what
    to change (``fix``, an instruction to the component's author)."""
    return ConformanceError(f"{component.kind} {component.name!r} breaks {rule}: {problem}: {fix}")


def _same(a: Any, b: Any) -> bool:
    """Bit-identical arrays, NaN equal to NaN: a non-finite value is the finiteness
    checks' to report, not a determinism check's."""
    a, b = np.asarray(a), np.asarray(b)
    return np.array_equal(a, b, equal_nan=a.dtype.kind in "fc" and b.dtype.kind in "fc")


# --- situations the checks use ------------------------------------------------------------


def sample_contexts() -> list[TickContext]:
    """Hand-built ticks covering: no obstacle; obstacles ahead, beside and behind, moving
    and still; a single candidate; a robot turning at speed; a rejected straight-ahead."""
    return [
        make_context(),
        make_context(
            state=RobotState(0.0, 0.0, 0.0, 0.8, 0.2),
            obstacle_positions=[[2.0, 0.3], [1.0, -1.0], [-1.5, 0.5], [3.0, 2.0]],
            obstacle_velocities=[[-0.5, 0.0], [0.0, 1.0], [0.3, 0.0], [0.0, 0.0]],
            goal=(6.0, 1.0),
        ),
        make_context(candidates=[[0.5, 0.0]], obstacle_positions=[[1.0, 0.0]], obstacle_radii=0.3),
        make_context(
            state=RobotState(1.0, -2.0, math.pi / 2, 1.4, -0.9),
            obstacle_positions=[[1.0, 0.0], [1.5, -1.0]],
            obstacle_velocities=[[0.0, -1.0], [-1.0, 0.0]],
            obstacle_ids=[7, 3],
            goal=(1.0, 5.0),
        ),
        make_context(
            state=RobotState(0.0, 0.0, 0.3, 0.6, 0.0),
            controls=_varying_controls(0.6, 0.0),
            obstacle_positions=[[1.5, 0.5], [2.5, -0.5]],
            obstacle_velocities=[[-0.4, 0.0], [0.0, 0.3]],
            goal=(5.0, 2.0),
        ),
    ]


def _varying_controls(v: float, omega: float, k: int = 24, h: int = 20) -> np.ndarray:
    """(k, h, 2) control sequences that change over the horizon (speeding up, slowing down,
    turning one way then the other), starting at (v, omega), within the default limits and
    acceleration bounds at 0.1 s per step."""
    steps = np.arange(h)[None, :]
    rate_v = np.linspace(-0.1, 0.1, k)[:, None]  # m/s per step, within 1.5 m/s^2 x 0.1 s
    rate_w = np.tile([-0.2, 0.0, 0.2], k // 3 + 1)[:k, None] * np.cos(steps / 5.0)  # rad/s per step
    speed = np.clip(v + rate_v * steps, 0.0, 1.5)
    turn = np.clip(omega + np.cumsum(rate_w, axis=1) - rate_w[:, :1], -1.0, 1.0)
    return np.stack([speed, turn], axis=-1)


def _permuted(context: TickContext, order: np.ndarray) -> TickContext:
    fields = {f.name: getattr(context, f.name) for f in dataclasses.fields(context)}
    fields["candidates"] = context.candidates[order]
    fields["trajectories"] = context.trajectories[order]
    fields["controls"] = context.controls[order]
    return TickContext(**fields)


def _observation_sequence() -> list[ObstacleObservations]:
    """Five ticks, 0.1 s apart: track 1 moves at (1, 0) m/s throughout, track 2 is still and
    vanishes after tick 2, track 5 appears at tick 3."""
    seq = []
    for i in range(5):
        t = 0.1 * i
        ids, pos = [1], [[0.1 * i, 0.0]]
        if i <= 2:
            ids.append(2)
            pos.append([2.0, 2.0])
        if i >= 3:
            ids.append(5)
            pos.append([-1.0, 0.5 - 0.05 * i])
        seq.append(ObstacleObservations(np.array(ids), np.array(pos), np.full(len(ids), 0.15), t))
    return seq


# --- every component ----------------------------------------------------------------------


def check_name_is_valid(component: Component) -> None:
    """The name is a non-empty identifier-like string (what composition files say)."""
    name = getattr(component, "name", None)
    if not (isinstance(name, str) and name and name[0].isalpha() and all(c.isalnum() or c in "_-" for c in name)):
        raise _fail(
            component,
            "check_name_is_valid",
            f"name {name!r} is not letters, digits, '_' or '-'",
            fix='give the class a name attribute that starts with a letter, such as name = "my_term"',
        )


def check_has_docstring(component: Component) -> None:
    """The class says what it does: its docstring's first line is listed by ``navkit plugins``."""
    if not own_docstring(type(component)).strip():
        raise _fail(
            component,
            "check_has_docstring",
            "the class has no docstring of its own",
            fix="write a docstring whose first line says what the component does (navkit plugins lists it)",
        )


def _as_toml(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_as_toml(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        # TOML has no null: a field left at None is left out, as a table that does not set it.
        return {
            f.name: _as_toml(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if f.init and getattr(value, f.name) is not None
        }
    return value


def check_parameters_read_from_toml(component: Component) -> None:
    """Every parameter has a type navkit can read from TOML, and its default, written as
    TOML would hold it, reads back to the same value."""
    try:
        params = parameters_of(type(component))
    except Exception as exc:
        raise _fail(
            component,
            "check_parameters_read_from_toml",
            f"parameters cannot be inspected: {exc}",
            fix="declare the parameters as fields of a dataclass with type annotations navkit can resolve",
        ) from exc
    for p in params.values():
        if p.required or p.default is None:  # TOML has no null: a None default is "not set"
            continue
        try:
            back = convert(_as_toml(p.default), p.annotation, "<check>", p.name)
        except TypeError as exc:
            raise _fail(
                component,
                "check_parameters_read_from_toml",
                str(exc),
                fix="give the parameter a type a TOML file can hold: bool, int, float, str, or a tuple or dataclass of "
                "them",
            ) from exc
        if back != p.default:
            raise _fail(
                component,
                "check_parameters_read_from_toml",
                f"default of {p.name!r} reads back as {back!r}, not {p.default!r}",
                fix=f"give {p.name!r} a default of its declared type, or declare the type its default has",
            )


# --- cost terms -----------------------------------------------------------------------------


def check_cost_term_returns_one_finite_cost_per_candidate(component: CostTerm) -> None:
    """``cost`` keeps the cost term's contract (:func:`navkit.plugin.contracts.cost_problem`)
    on every sample tick, with every candidate admissible: a (K,) array of finite numbers."""
    for i, context in enumerate(sample_contexts()):
        k = context.candidates.shape[0]
        problem = cost_problem(component.cost(context), k, np.ones(k, dtype=bool))
        if problem is not None:
            raise _fail(
                component,
                "check_cost_term_returns_one_finite_cost_per_candidate",
                f"tick {i}: {problem}",
                fix="return a (K,) float array with one finite cost per row of context.candidates",
            )


def check_cost_term_is_deterministic(component: CostTerm) -> None:
    """The same tick gives bit-identical costs."""
    for context in sample_contexts():
        if not _same(component.cost(context), component.cost(context)):
            raise _fail(
                component,
                "check_cost_term_is_deterministic",
                "two calls on one tick differ",
                fix="compute the cost from the context alone: no unseeded randomness, no state changed by cost",
            )


def check_cost_term_scores_each_candidate_on_its_own(component: CostTerm) -> None:
    """Reordering the candidates reorders the costs and changes nothing else: a term scores
    each candidate on its own rollout (normalisation is the planner's job)."""
    rng = np.random.default_rng(0)
    for context in sample_contexts():
        order = rng.permutation(context.candidates.shape[0])
        expected = np.asarray(component.cost(context))[order]
        got = np.asarray(component.cost(_permuted(context, order)))
        if not np.allclose(got, expected, rtol=1e-12, atol=1e-12, equal_nan=True):
            raise _fail(
                component,
                "check_cost_term_scores_each_candidate_on_its_own",
                "costs depend on the other candidates",
                fix="score each candidate from its own rollout, without normalising over the batch (the planner does)",
            )


# --- constraints ------------------------------------------------------------------------------


def check_constraint_result_shapes(component: Constraint) -> None:
    """``evaluate`` keeps the constraint's contract (:func:`navkit.plugin.contracts.constraint_problem`:
    a ConstraintResult of (K,) arrays, bool, float seconds, int ids) and more: NaN time and id -1
    where admissible; a violation time on the rollout's time axis where not."""
    for i, context in enumerate(sample_contexts()):
        result = component.evaluate(context)
        k = context.candidates.shape[0]
        rule = "check_constraint_result_shapes"
        problem = constraint_problem(result, k)  # the contract the local planner checks each tick
        if problem is not None:
            raise _fail(
                component,
                rule,
                f"tick {i}: {problem}",
                fix="return a ConstraintResult of three (K,) arrays: admissible (bool), violation_time_s (float), "
                "obstacle_id (int)",
            )
        ok, time_s, ids = result.admissible, result.violation_time_s, result.obstacle_id
        if not (np.all(np.isnan(time_s[ok])) and np.all(ids[ok] == -1)):
            raise _fail(
                component,
                rule,
                f"tick {i}: admissible candidates carry a violation time or obstacle id",
                fix="give every admissible candidate violation_time_s NaN and obstacle_id -1",
            )
        if np.any(~ok) and not np.all(np.isin(np.round(time_s[~ok], 9), np.round(context.time_axis, 9))):
            raise _fail(
                component,
                rule,
                f"tick {i}: violation times are not instants of the rollout's time axis",
                fix="report each violation at an instant of context.time_axis (the first step that breaks it)",
            )
        known = np.concatenate([context.obstacles.ids, [-1]])
        if not np.all(np.isin(ids, known)):
            raise _fail(
                component,
                rule,
                f"tick {i}: obstacle ids {set(ids.tolist()) - set(known.tolist())} were not observed",
                fix="name an obstacle by its id in context.obstacles.ids, or -1 for none",
            )


def check_constraint_is_deterministic(component: Constraint) -> None:
    """The same tick gives the same verdicts."""
    for context in sample_contexts():
        a, b = component.evaluate(context), component.evaluate(context)
        if not (np.array_equal(a.admissible, b.admissible) and np.array_equal(a.obstacle_id, b.obstacle_id)):
            raise _fail(
                component,
                "check_constraint_is_deterministic",
                "two calls on one tick differ",
                fix="judge from the context alone: no unseeded randomness, no state changed by evaluate",
            )


def check_constraint_judges_each_candidate_on_its_own(component: Constraint) -> None:
    """Reordering the candidates reorders the verdicts."""
    rng = np.random.default_rng(1)
    for context in sample_contexts():
        order = rng.permutation(context.candidates.shape[0])
        expected = np.asarray(component.evaluate(context).admissible)[order]
        got = np.asarray(component.evaluate(_permuted(context, order)).admissible)
        if not np.array_equal(got, expected):
            raise _fail(
                component,
                "check_constraint_judges_each_candidate_on_its_own",
                "verdicts depend on the other candidates",
                fix="judge each candidate from its own rollout, whatever the other candidates are",
            )


def check_constraint_rejection_sentence_formats(component: Constraint) -> None:
    """The ``rejection`` sentence formats with ``obstacle_id`` and ``time_s``."""
    try:
        text = type(component).rejection.format(obstacle_id=3, time_s=1.25)
    except (KeyError, IndexError, ValueError) as exc:
        raise _fail(
            component,
            "check_constraint_rejection_sentence_formats",
            f"{type(component).rejection!r}: {exc}",
            fix="write the rejection sentence with no placeholders but {obstacle_id} and {time_s}",
        ) from exc
    if not text.strip():
        raise _fail(
            component,
            "check_constraint_rejection_sentence_formats",
            "the sentence is empty",
            fix="set the class attribute rejection to a sentence saying why a candidate is rejected",
        )


# --- predictors ---------------------------------------------------------------------------------


def _truth_of(sequence: list[ObstacleObservations]) -> Any:
    """The true motion behind a sequence of observations 0.1 s apart, held still after its
    end, for predictors that read the truth (an oracle)."""

    ids = np.unique(np.concatenate([o.ids for o in sequence]))
    times = 0.1 * np.arange(len(sequence) + 30)
    positions = np.full((len(ids), len(times), 2), np.nan)
    for i, obs in enumerate(sequence):  # builds a test fixture, once per check
        positions[np.searchsorted(ids, obs.ids), i] = obs.positions
    last = positions[:, len(sequence) - 1 : len(sequence)]
    positions[:, len(sequence) :] = last
    radii = np.full(len(ids), 0.15)
    return ObstacleMotion(ids, radii, times, positions)


def _start(component: Predictor, sequence: list[ObstacleObservations]) -> None:
    component.reset()
    if component.needs_truth:
        component.use_truth(_truth_of(sequence))


def _predictions(component: Predictor, times_ahead: np.ndarray) -> list[Prediction]:
    out = []
    _start(component, _observation_sequence())
    for obs in _observation_sequence():
        component.observe(obs)
        out.append(component.predict(obs.time_s + times_ahead))
    return out


_AHEAD = 0.1 * np.arange(1, 21)


def check_predictor_follows_the_observed_tracks(component: Predictor) -> None:
    """Each prediction's ids are the tracks at that instant, which begin with the latest
    observation's ids in its order (coasted tracks may follow); positions (N, H, 2) are
    finite; a covariance, if any, (N, H, 2, 2) is symmetric and positive semi-definite; an
    observed track's estimate at the observation instant is within 1 m of the observation."""
    _start(component, _observation_sequence())
    rule = "check_predictor_follows_the_observed_tracks"
    for obs in _observation_sequence():
        component.observe(obs)
        tracked = component.tracked(obs.time_s)
        pred = component.predict(obs.time_s + _AHEAD)
        if not isinstance(pred, Prediction) or not isinstance(tracked, ObstacleObservations):
            raise _fail(
                component,
                rule,
                f"predict returned {type(pred).__name__}, tracked {type(tracked).__name__}",
                fix="return a Prediction from predict and ObstacleObservations from tracked",
            )
        seen = (
            f"at t={obs.time_s:.1f} s tracks {tracked.ids.tolist()}, predicted {pred.ids.tolist()}, "
            f"observed {obs.ids.tolist()}"
        )
        if not np.array_equal(tracked.ids[: len(obs)], obs.ids):
            raise _fail(
                component,
                rule,
                seen,
                fix="return tracks (tracked) and predictions (predict) in the order of the observation ids, "
                "coasted tracks after them",
            )
        if not np.array_equal(pred.ids, tracked.ids):
            raise _fail(
                component,
                rule,
                seen,
                fix="predict the tracks tracked() returns, in its order",
            )
        if pred.positions.shape != (len(tracked), len(_AHEAD), 2):
            raise _fail(
                component,
                rule,
                f"positions shape {pred.positions.shape}",
                fix=f"return positions of shape (N, H, 2): {len(tracked)} tracks x the {len(_AHEAD)} times asked for",
            )
        if np.any(np.hypot(*(tracked.positions[: len(obs)] - obs.positions).T) > 1.0):
            raise _fail(
                component,
                rule,
                "an observed track's estimate is more than 1 m from its observation",
                fix="let tracked() place each observed track near where it was just observed",
            )
        if pred.covariance is not None:
            cov = pred.covariance
            if not np.allclose(cov, np.swapaxes(cov, -1, -2), atol=1e-12):
                raise _fail(
                    component,
                    rule,
                    "covariance is not symmetric",
                    fix="return covariances (N, H, 2, 2) equal to their transposes",
                )
            if np.any(np.linalg.eigvalsh(cov) < -1e-12):
                raise _fail(
                    component,
                    rule,
                    "covariance is not positive semi-definite",
                    fix="return covariances with no negative eigenvalue (variances >= 0, |correlation| <= 1)",
                )


def check_predictor_keeps_still_obstacles_still(component: Predictor) -> None:
    """An obstacle observed at the same place tick after tick is predicted to stay there (1e-6 m)."""
    still = [ObstacleObservations(np.array([4]), np.array([[1.5, -0.5]]), np.array([0.2]), 0.1 * i) for i in range(5)]
    _start(component, still)
    for obs in still:
        component.observe(obs)
    pred = component.predict(0.4 + _AHEAD)
    if not np.allclose(pred.positions, [1.5, -0.5], atol=1e-6):
        raise _fail(
            component,
            "check_predictor_keeps_still_obstacles_still",
            f"moved to {pred.positions[0, -1]}",
            fix="predict an obstacle seen still at one place to stay there",
        )


def check_predictor_reset_forgets_tracks(component: Predictor) -> None:
    """After ``reset``, the same observations give the same predictions as a fresh copy."""
    fresh = copy.deepcopy(component)
    _predictions(component, _AHEAD)
    for a, b in zip(_predictions(component, _AHEAD), _predictions(fresh, _AHEAD), strict=True):
        if not _same(a.positions, b.positions):
            raise _fail(
                component,
                "check_predictor_reset_forgets_tracks",
                "predictions after reset depend on earlier episodes",
                fix="clear every track and all other state in reset",
            )


def check_predictor_is_deterministic(component: Predictor) -> None:
    """Two copies fed the same observations predict bit-identically."""
    twin = copy.deepcopy(component)
    for a, b in zip(_predictions(component, _AHEAD), _predictions(twin, _AHEAD), strict=True):
        if not _same(a.positions, b.positions):
            raise _fail(
                component,
                "check_predictor_is_deterministic",
                "two copies disagree",
                fix="predict from the observations alone: no unseeded randomness, no state shared between copies",
            )


# --- selectors ------------------------------------------------------------------------------------


def _evaluation(context: TickContext, admissible: np.ndarray) -> CandidateEvaluation:
    k = context.candidates.shape[0]
    heading = np.abs(context.candidates[:, 1])
    speed = context.limits.v_max - context.candidates[:, 0]
    return CandidateEvaluation(
        ("turning", "slowness"), np.array([0.5, 0.5]), np.stack([heading, speed]).reshape(2, k), admissible
    )


def check_selector_chooses_an_admissible_candidate(component: Selector) -> None:
    """With some candidates admissible, the choice is one of them and its command is that
    candidate's velocity pair, or (index -1, a selector's own command such as a weighted
    average) a command within the range of the admissible candidates' commands, with a
    control sequence that begins with it; no
    braking and no fallback named. With exactly one candidate admissible, the command is
    that candidate's: what is rejected never steers the robot."""
    rule = "check_selector_chooses_an_admissible_candidate"
    for context in sample_contexts():
        k = context.candidates.shape[0]
        h = context.time_axis.shape[0]
        for admissible in (np.arange(k) % 3 == 0, np.arange(k) == k // 2):
            selection = component.select(context, _evaluation(context, admissible))
            if not isinstance(selection, Selection):
                raise _fail(
                    component,
                    rule,
                    f"select returned {type(selection).__name__}",
                    fix="return a navkit.plugin.Selection from select",
                )
            if selection.braking or selection.fallback:
                raise _fail(
                    component,
                    rule,
                    f"braking={selection.braking}, fallback {selection.fallback!r} although candidates are admissible",
                    fix='choose an admissible candidate with braking=False and fallback "" while any is admissible',
                )
            command = tuple(float(c) for c in selection.command)
            if selection.index == -1:
                sequence = selection.control_sequence
                if sequence is None or np.shape(sequence) != (h, 2) or tuple(np.asarray(sequence)[0]) != command:
                    raise _fail(
                        component,
                        rule,
                        f"index -1 with command {command} needs a ({h}, 2) control_sequence beginning with it",
                        fix="give a command of your own (index -1) with the control_sequence it begins, or choose a "
                        "candidate's row",
                    )
                chosen_from = context.candidates[admissible]
                low, high = chosen_from.min(axis=0) - 1e-9, chosen_from.max(axis=0) + 1e-9
                if not (np.all(np.asarray(command) >= low) and np.all(np.asarray(command) <= high)):
                    raise _fail(
                        component,
                        rule,
                        f"command {command} lies outside the range of the admissible candidates' commands",
                        fix="build a command of your own from the admissible candidates alone",
                    )
            elif not (0 <= selection.index < k) or not admissible[selection.index]:
                raise _fail(
                    component,
                    rule,
                    f"chose index {selection.index}, not an admissible candidate",
                    fix="choose among the rows where evaluation.admissible is True",
                )
            elif command != tuple(context.candidates[selection.index]):
                raise _fail(
                    component,
                    rule,
                    f"command {command} is not candidate {selection.index}",
                    fix="return the chosen row's context.candidates[index] as the command",
                )
            if admissible.sum() == 1 and command != tuple(context.candidates[k // 2]):
                raise _fail(
                    component,
                    rule,
                    f"with only candidate {k // 2} admissible the command is {command}, "
                    f"not its {tuple(context.candidates[k // 2])}",
                    fix="steer by admissible candidates only: a rejected candidate must not move the command",
                )


#: What each fallback must return, said to a selector's author.
_FALLBACK_FIXES = {
    "brake": "with fallback 'brake' return index -1, braking=True and the window's braking command "
    "(context.window.brake())",
    "escape": "with fallback 'escape' return braking=False and a candidate's row with its command",
    "manoeuvre": "with fallback 'manoeuvre' return braking=False and a finite (H, 2) control_sequence beginning with "
    "the command, inside the window (index -1, or the row of the candidate it begins with)",
}


def check_selector_falls_back_when_nothing_is_admissible(component: Selector) -> None:
    """With no admissible candidate, the selector says which fallback it used and keeps to
    it: ``"brake"`` is index -1, braking True and the window's braking command;
    ``"escape"`` is a candidate row, braking False and that candidate's velocity pair;
    ``"manoeuvre"`` is braking False with a control sequence (H, 2) whose first row is the
    command, inside the window, and whose row, if not -1, is the candidate it begins with.
    Either way the reason is a sentence."""
    rule = "check_selector_falls_back_when_nothing_is_admissible"
    for context in sample_contexts():
        k = context.candidates.shape[0]
        selection = component.select(context, _evaluation(context, np.zeros(k, dtype=bool)))
        if selection.fallback == "brake":
            ok = selection.braking and selection.index == -1 and tuple(selection.command) == context.window.brake()
        elif selection.fallback == "escape":
            ok = (
                not selection.braking
                and 0 <= selection.index < k
                and tuple(selection.command) == tuple(context.candidates[selection.index])
            )
        elif selection.fallback == "manoeuvre":
            sequence = selection.control_sequence
            w = context.window
            low, high = np.array([w.v_low, w.omega_low]), np.array([w.v_high, w.omega_high])
            ok = (
                not selection.braking
                and -1 <= selection.index < k
                and sequence is not None
                and np.shape(sequence) == (context.time_axis.shape[0], 2)
                and bool(np.isfinite(sequence).all())
                and tuple(sequence[0]) == tuple(selection.command)
                and bool(
                    np.all(np.asarray(selection.command) >= low - 1e-9)
                    and np.all(np.asarray(selection.command) <= high + 1e-9)
                )
                and (selection.index < 0 or tuple(selection.command) == tuple(context.candidates[selection.index]))
            )
        else:
            raise _fail(
                component,
                rule,
                f"fallback is {selection.fallback!r}; expected 'escape', 'brake' or 'manoeuvre'",
                fix="name the fallback used when nothing is admissible: 'escape', 'brake' or 'manoeuvre'",
            )
        if not ok or not selection.fallback_reason:
            raise _fail(
                component,
                rule,
                f"fallback {selection.fallback!r} returned {selection.command} at index {selection.index}, "
                f"braking={selection.braking}, reason {selection.fallback_reason!r}",
                fix="; ".join(
                    ([] if ok else [_FALLBACK_FIXES[selection.fallback]])
                    + ([] if selection.fallback_reason else ["say why in fallback_reason, a sentence"])
                ),
            )


def check_selector_is_deterministic(component: Selector) -> None:
    """The same evaluation gives the same choice and command."""
    for context in sample_contexts():
        ev = _evaluation(context, np.ones(context.candidates.shape[0], dtype=bool))
        first, second = component.select(context, ev), component.select(context, ev)
        if first.index != second.index or not _same(first.command, second.command):
            raise _fail(
                component,
                "check_selector_is_deterministic",
                "two calls differ",
                fix="choose from the context and evaluation alone: no unseeded randomness, no state changed by select",
            )


# --- trajectory generators ------------------------------------------------------------------


def sample_requests() -> list[TrajectoryRequest]:
    """Ticks a generator must handle: at rest; at speed and turning; at the speed limit;
    beyond its limits (a robot placed moving too fast); a reversing robot (v_min < 0) at
    rest; a longer horizon; with a previous solution (shifted by one step, and by three);
    a control period shorter (0.05 s) and longer (0.25 s) than the rollout step."""
    axis = rollout_time_axis(2.0, 0.1)
    default, reversing = RobotLimits(), RobotLimits(v_min=-0.5)
    previous = np.column_stack([np.linspace(0.8, 1.2, 20), np.linspace(0.3, -0.3, 20)])
    return [
        TrajectoryRequest(0.0, RobotState(0.0, 0.0, 0.0), default, 0.1, axis),
        TrajectoryRequest(3.0, RobotState(1.0, -1.0, 2.0, 0.9, -0.7), default, 0.1, axis, previous, 2.9),
        TrajectoryRequest(1.0, RobotState(0.0, 0.0, -1.0, 1.5, 1.0), default, 0.1, axis),
        TrajectoryRequest(1.0, RobotState(0.0, 0.0, 0.0, 2.5, 1.8), default, 0.1, axis),
        TrajectoryRequest(0.0, RobotState(2.0, 2.0, math.pi, 0.0, 0.0), reversing, 0.1, axis),
        TrajectoryRequest(
            5.0,
            RobotState(0.0, 0.0, 0.0, 0.4, 0.2),
            reversing,
            0.1,
            rollout_time_axis(2.8, 0.1),
            np.tile([[0.3, 0.1]], (28, 1)),
            4.7,
        ),
        TrajectoryRequest(2.0, RobotState(0.0, 0.0, 0.0, 0.8, 0.5), default, 0.05, axis, previous, 1.95),
        TrajectoryRequest(2.0, RobotState(0.0, 0.0, 0.0, 0.8, -0.5), default, 0.25, axis, previous, 1.75),
    ]


def _batch(component: TrajectoryGenerator, request: TrajectoryRequest, rule: str) -> TrajectoryBatch:
    batch = component.generate(request)
    if not isinstance(batch, TrajectoryBatch):
        raise _fail(
            component,
            rule,
            f"generate returned {type(batch).__name__}, expected a TrajectoryBatch",
            fix="return a navkit.plugin.TrajectoryBatch from generate",
        )
    return batch


def check_trajectory_generator_stays_within_limits(component: TrajectoryGenerator) -> None:
    """On every sample request, the batch's shapes, window and limits
    (:func:`navkit.plugin.contracts.batch_problem` without the motion rule): shapes (K, 2),
    (K, H, 2) and (K, H, 3), float64 and finite; the commands are the sequences' first rows
    and lie in the window, and the window in the one the robot can reach; every command is
    within the robot's limits; and for an acceleration-bounded generator no step changes
    the command by more than the acceleration limits allow."""
    rule = "check_trajectory_generator_stays_within_limits"
    for i, request in enumerate(sample_requests()):
        component.reset(0)
        batch = _batch(component, request, rule)
        problem = (
            batch_problem(
                batch,
                request.state,
                request.limits,
                reachable_window(
                    request.state, request.limits, request.control_period_s, component.acceleration_bounded
                ),
                request.time_axis,
                component.acceleration_bounded,
                light=True,
            )
            or limits_problem(batch.controls, request.limits)
            or (
                acceleration_problem(batch.controls, request.limits, request.time_axis)
                if component.acceleration_bounded
                else None
            )
        )
        if problem is not None:
            raise _fail(
                component,
                rule,
                f"request {i}: {problem}",
                fix="sample commands inside request's reachable window and limits (navkit.plugin.DynamicWindow), "
                "one control sequence (H, 2) per candidate starting with its command",
            )


def check_trajectory_generator_moves_as_commanded(component: TrajectoryGenerator) -> None:
    """Each rollout step moves no further than the fastest command allows and turns no more
    than the turn-rate limit allows (:func:`navkit.plugin.contracts.motion_problem`):
    trajectories are where the robot can get to."""
    rule = "check_trajectory_generator_moves_as_commanded"
    for i, request in enumerate(sample_requests()):
        component.reset(0)
        batch = _batch(component, request, rule)
        problem = motion_problem(
            np.asarray(batch.trajectories, dtype=float), request.state, request.limits, request.time_axis
        )
        if problem is not None:
            raise _fail(
                component,
                rule,
                f"request {i}: {problem}",
                fix="roll the control sequences out with navkit.plugin.rollout_controls from request.state",
            )


def check_trajectory_generator_is_reproducible_from_its_seed(component: TrajectoryGenerator) -> None:
    """After ``reset(seed)`` the same requests give the same batches, on two copies and on one
    copy reset again."""
    rule = "check_trajectory_generator_is_reproducible_from_its_seed"
    other = copy.deepcopy(component)
    runs = []
    for generator in (component, other, component):
        generator.reset(11)
        runs.append([generator.generate(r) for r in sample_requests()])
    for run in runs[1:]:
        for i, (a, b) in enumerate(zip(runs[0], run, strict=True)):
            if not (_same(a.controls, b.controls) and _same(a.trajectories, b.trajectories)):
                raise _fail(
                    component,
                    rule,
                    f"request {i}: batches differ after reset(11)",
                    fix="draw every random number from a generator seeded in reset(seed), and keep no other state",
                )


# --- sensors --------------------------------------------------------------------------------------


def check_sensor_reports_observations(component: Sensor) -> None:
    """``sense`` returns ObstacleObservations no later than its input, with ids it was given."""
    component.reset(np.random.default_rng(0))
    for obs in _observation_sequence():
        out = component.sense(obs)
        if not isinstance(out, ObstacleObservations):
            raise _fail(
                component,
                "check_sensor_reports_observations",
                f"returned {type(out).__name__}",
                fix="return navkit.plugin.ObstacleObservations from sense",
            )
        if out.time_s > obs.time_s + 1e-12 or not np.all(np.isin(out.ids, [1, 2, 5])):
            raise _fail(
                component,
                "check_sensor_reports_observations",
                f"reported time {out.time_s} or ids {out.ids.tolist()}",
                fix="report no later than the true observations' time_s, with ids among those it was given",
            )


def check_sensor_is_reproducible_from_its_seed(component: Sensor) -> None:
    """Reset with the same seed, a sensor reports the same observations."""
    runs = []
    for _ in range(2):
        component.reset(np.random.default_rng(42))
        runs.append([component.sense(obs) for obs in _observation_sequence()])
    for a, b in zip(*runs, strict=True):
        if not (np.array_equal(a.ids, b.ids) and _same(a.positions, b.positions) and a.time_s == b.time_s):
            raise _fail(
                component,
                "check_sensor_is_reproducible_from_its_seed",
                "same seed, different observations",
                fix="draw every random number from the generator given to reset, and clear all other state there",
            )


# --- motion models ---------------------------------------------------------------------------------


def _generate(component: MotionModel, seed: int) -> np.ndarray:

    starts = None if component.supplies_starts else np.array([[0.0, 0.0], [2.0, 1.0], [-2.0, -1.0]])
    times = 0.1 * np.arange(50)
    return np.asarray(
        component.generate(
            starts,
            times,
            np.random.default_rng(seed),
            arena=box(-5, -5, 5, 5),
            radii=np.full(3, 0.15),
            scenario_dir=".",
        )
    )


def check_motion_model_generates_finite_positions(component: MotionModel) -> None:
    """``generate`` returns positions (M, T, 2) that start at the start positions and are
    finite throughout; a model that supplies its own starts may mark absence with NaN (both
    coordinates), but each of its obstacles is present at some instant."""
    rule = "check_motion_model_generates_finite_positions"
    positions = _generate(component, 0)
    if component.supplies_starts:
        present = np.isfinite(positions[..., 0])
        if (
            positions.ndim != 3
            or positions.shape[1:] != (50, 2)
            or not np.array_equal(present, np.isfinite(positions[..., 1]))
        ):
            raise _fail(
                component,
                rule,
                f"shape {positions.shape} or NaN in one coordinate only",
                fix="return positions (M, T, 2) with T the times given, absent obstacles NaN in both coordinates",
            )
        if not present.any(axis=1).all():
            raise _fail(
                component,
                rule,
                "an obstacle is never present",
                fix="leave out an obstacle that never appears, or give it a finite position at some instant",
            )
        return
    if positions.shape != (3, 50, 2) or not np.all(np.isfinite(positions)):
        raise _fail(
            component,
            rule,
            f"shape {positions.shape}",
            fix="return finite positions (M, T, 2): one row per start position, one column per time given",
        )
    if not np.allclose(positions[:, 0], [[0.0, 0.0], [2.0, 1.0], [-2.0, -1.0]]):
        raise _fail(
            component,
            rule,
            "the first positions are not the starts",
            fix="begin each obstacle's trajectory at its start position (or set supplies_starts = True)",
        )


def check_motion_model_is_reproducible_from_its_seed(component: MotionModel) -> None:
    """The same seed generates the same trajectories."""
    if not np.array_equal(_generate(component, 3), _generate(component, 3), equal_nan=True):
        raise _fail(
            component,
            "check_motion_model_is_reproducible_from_its_seed",
            "same seed, different trajectories",
            fix="draw every random number from the generator given to generate",
        )


# --- selection and running -------------------------------------------------------------------------

_COMMON: tuple[Check, ...] = (check_name_is_valid, check_has_docstring, check_parameters_read_from_toml)
CHECKS: dict[str, tuple[Check, ...]] = {
    "cost_term": (
        check_cost_term_returns_one_finite_cost_per_candidate,
        check_cost_term_is_deterministic,
        check_cost_term_scores_each_candidate_on_its_own,
    ),
    "constraint": (
        check_constraint_result_shapes,
        check_constraint_is_deterministic,
        check_constraint_judges_each_candidate_on_its_own,
        check_constraint_rejection_sentence_formats,
    ),
    "predictor": (
        check_predictor_follows_the_observed_tracks,
        check_predictor_keeps_still_obstacles_still,
        check_predictor_reset_forgets_tracks,
        check_predictor_is_deterministic,
    ),
    "selector": (
        check_selector_chooses_an_admissible_candidate,
        check_selector_falls_back_when_nothing_is_admissible,
        check_selector_is_deterministic,
    ),
    "trajectory_generator": (
        check_trajectory_generator_stays_within_limits,
        check_trajectory_generator_moves_as_commanded,
        check_trajectory_generator_is_reproducible_from_its_seed,
    ),
    "sensor": (check_sensor_reports_observations, check_sensor_is_reproducible_from_its_seed),
    "motion_model": (check_motion_model_generates_finite_positions, check_motion_model_is_reproducible_from_its_seed),
}


def checks_for(component: Component) -> tuple[Check, ...]:
    """The checks that apply to ``component``, by its kind."""
    kind = getattr(component, "kind", None)
    if kind not in CHECKS or not isinstance(component, KINDS[kind]):
        raise TypeError(f"{component!r} is not an instance of a navkit component kind ({', '.join(KINDS)})")
    return _COMMON + CHECKS[kind]


def declared_expected_failures(component: Component) -> dict[str, str]:
    """The checks ``component`` declares it knowingly fails, ``{check name: reason}``: its
    class attribute ``expected_failures`` (none when it has no such attribute).

    Raises ValueError if the declaration is not a mapping of check names to non-empty
    reasons, or names a check that does not apply to the component's kind.
    """
    declared = getattr(type(component), "expected_failures", None)
    if declared is None:
        return {}
    what = f"{component.kind} {component.name!r}: expected_failures"
    if not isinstance(declared, Mapping) or not all(
        isinstance(k, str) and isinstance(v, str) and v.strip() for k, v in declared.items()
    ):
        raise ValueError(f"{what} must map check names to reasons (non-empty strings), found {declared!r}")
    valid = [c.__name__ for c in checks_for(component)]
    unknown = sorted(set(declared) - set(valid))
    if unknown:
        raise ValueError(
            f"{what} names {', '.join(unknown)}, which is not a check of its kind; valid checks: {', '.join(valid)}"
        )
    return dict(declared)


@dataclasses.dataclass(frozen=True)
class CheckOutcome:
    """One check's result: ``passed``, or the error; ``expected_failure`` gives the declared reason."""

    component: str
    check: str
    passed: bool
    error: str = ""
    expected_failure: str = ""

    @property
    def result(self) -> str:
        """``"passed"``; ``"failed"``; ``"xfail"``, failed as declared; or ``"xpass"``,
        declared to fail but passed, which counts as a failure (pytest's strict xfail):
        the declaration is out of date."""
        if self.expected_failure:
            return "xpass" if self.passed else "xfail"
        return "passed" if self.passed else "failed"

    @property
    def ok(self) -> bool:
        """True for ``passed`` and ``xfail``."""
        return self.result in ("passed", "xfail")


def run_checks(component: Component, expected_failures: Mapping[str, str] | None = None) -> list[CheckOutcome]:
    """Run every applicable check on ``component`` without pytest.

    expected_failures: ``{check name: reason}``, added to (and overriding) what the
    component declares (:func:`declared_expected_failures`).
    """
    expected_failures = {**declared_expected_failures(component), **(expected_failures or {})}
    outcomes = []
    for check in checks_for(component):
        label = f"{component.kind}:{component.name}"
        try:
            check(copy.deepcopy(component))
        except Exception as exc:  # a check fails by raising; a component may raise anything
            outcomes.append(
                CheckOutcome(
                    label,
                    check.__name__,
                    False,
                    f"{type(exc).__name__}: {exc}",
                    expected_failures.get(check.__name__, ""),
                )
            )
        else:
            outcomes.append(CheckOutcome(label, check.__name__, True, "", expected_failures.get(check.__name__, "")))
    return outcomes


def parametrize_with_checks(
    components: Iterable[Component], expected_failures: Mapping[str, Mapping[str, str]] | None = None
) -> Any:
    """A pytest ``parametrize`` mark over (component, check) pairs, with ids ``<name>-<check>``.

    expected_failures: ``{component name: {check name: reason}}``, added to what each
    component declares (:func:`declared_expected_failures`); those pairs are marked
    ``xfail(strict=True)`` with the reason, so a fixed component is noticed.
    """
    import pytest  # noqa: PLC0415 (optional: pytest, navkit[test])

    expected_failures = expected_failures or {}
    params: list[Any] = []
    for component in components:
        declared = {**declared_expected_failures(component), **expected_failures.get(component.name, {})}
        for check in checks_for(component):
            marks = (
                [pytest.mark.xfail(reason=declared[check.__name__], strict=True)] if check.__name__ in declared else []
            )
            params.append(
                pytest.param(
                    copy.deepcopy(component),
                    check,
                    id=f"{component.kind}-{component.name}-{check.__name__}",
                    marks=marks,
                )
            )
    return pytest.mark.parametrize("component, check", params)


def default_instances(infos: Sequence[Any]) -> list[Component]:
    """Instances with default parameters of registered components (ComponentInfo rows)
    that can be built without arguments; scenarios are skipped."""
    out = []
    for info in infos:
        if info.kind == "scenario":
            continue
        params = parameters_of(info.target)
        if any(p.required for p in params.values()):
            continue
        out.append(info.target())
    return out


__all__ = [
    "CHECKS",
    "CheckOutcome",
    "ConformanceError",
    "checks_for",
    "declared_expected_failures",
    "default_instances",
    "parametrize_with_checks",
    "run_checks",
    "sample_contexts",
    "sample_requests",
]
