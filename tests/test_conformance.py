"""Every registered component passes the conformance suite of its kind."""

from __future__ import annotations

import ast
import dataclasses
import inspect

import numpy as np
import pytest

import navkit
from navkit.testing import conformance
from navkit.testing.conformance import (
    check_constraint_rejection_sentence_formats,
    check_cost_term_scores_each_candidate_on_its_own,
    check_predictor_follows_the_observed_tracks,
    check_selector_falls_back_when_nothing_is_admissible,
    checks_for,
    default_instances,
    parametrize_with_checks,
    run_checks,
)

BUILTINS = default_instances(list(navkit.load_plugins().registry))


@parametrize_with_checks(BUILTINS)
def test_builtin_component_conforms(component, check):
    check(component)


def test_every_builtin_is_checked():
    # Every registered component builds with its defaults and is checked, except replay,
    # which needs a recording (checked on one below).
    registered = {(i.kind, i.name) for i in navkit.load_plugins().registry if i.kind != "scenario"}
    checked = {(c.kind, c.name) for c in BUILTINS}
    assert registered - checked == {("motion_model", "replay")}
    assert checked <= registered


def test_replay_conforms_on_a_recording(tmp_path):
    from navkit_builtins.motion_models import Replay

    # Two pedestrians annotated every 0.4 s (frames 10 apart at 25 Hz) over the first 5 s.
    rows = [f"{10 * k} {p} {p + 0.1 * k} 0 {0.05 * k} 0.25 0 0.125" for k in range(13) for p in (1, 2)]
    (tmp_path / "two.txt").write_text("\n".join(rows))
    failures = [o for o in run_checks(Replay(file=str(tmp_path / "two.txt"), annotation_step_s=0.4)) if not o.passed]
    assert failures == []


@dataclasses.dataclass(frozen=True)
class _NormalisingCost(navkit.CostTerm):
    """Scores speed relative to the fastest candidate: breaks the batch-independence rule."""

    name = "normalising"

    def cost(self, context):
        v = context.candidates[:, 0]
        return v / v.max() + np.arange(len(v))  # depends on position in the batch


def test_suite_catches_a_cost_term_that_depends_on_candidate_order():
    with pytest.raises(AssertionError, match="depend on the other candidates"):
        check_cost_term_scores_each_candidate_on_its_own(_NormalisingCost())


def test_run_checks_reports_failures_without_pytest():
    outcomes = {
        o.check: o
        for o in run_checks(_NormalisingCost(), {"check_cost_term_scores_each_candidate_on_its_own": "known"})
    }
    broken = outcomes["check_cost_term_scores_each_candidate_on_its_own"]
    assert not broken.passed and broken.expected_failure == "known"
    assert outcomes["check_name_is_valid"].passed


def test_checks_are_chosen_by_kind():
    names = {c.__name__ for c in checks_for(_NormalisingCost())}
    assert "check_cost_term_is_deterministic" in names
    assert not any("predictor" in n for n in names)
    with pytest.raises(TypeError, match="not an instance of a navkit component kind"):
        checks_for(object())


def test_constant_acceleration_kalman_conforms():
    from navkit_builtins.predictors import KalmanPredictor

    failures = [o for o in run_checks(KalmanPredictor(dynamics="constant_acceleration")) if not o.passed]
    assert failures == []


@dataclasses.dataclass(frozen=True)
class _NanCost(navkit.CostTerm):
    """NaN for every candidate."""

    name = "always_nan"

    def cost(self, context):
        return np.full(len(context.candidates), np.nan)


def test_a_non_finite_cost_is_reported_as_non_finite_only():
    # NaN is not NaN, but two calls giving NaN in the same places agree: determinism holds.
    failed = {o.check: o.error for o in run_checks(_NanCost()) if not o.passed}
    assert list(failed) == ["check_cost_term_returns_one_finite_cost_per_candidate"]
    assert (
        "tick 0: cost is nan for admissible candidate 0; expected finite values"
        in failed["check_cost_term_returns_one_finite_cost_per_candidate"]
    )


@dataclasses.dataclass(frozen=True)
class _DeclaredNanCost(_NanCost):
    """NaN for every candidate, and says so."""

    name = "declared_nan"
    expected_failures = {"check_cost_term_returns_one_finite_cost_per_candidate": "NaN until the map is loaded"}


def test_a_component_declares_its_expected_failures_in_its_class():
    outcomes = {o.check: o for o in run_checks(_DeclaredNanCost())}
    finite = outcomes["check_cost_term_returns_one_finite_cost_per_candidate"]
    assert (finite.result, finite.expected_failure, finite.ok) == ("xfail", "NaN until the map is loaded", True)
    assert all(o.result == "passed" for name, o in outcomes.items() if name != finite.check)


def test_an_expected_failure_that_passes_is_a_failure():
    # Declared to fail a rule it keeps: the declaration is out of date (pytest's strict xfail).
    outcome = {o.check: o for o in run_checks(_DeclaredNanCost(), {"check_name_is_valid": "renamed soon"})}[
        "check_name_is_valid"
    ]
    assert (outcome.passed, outcome.result, outcome.ok) == (True, "xpass", False)


def test_a_declaration_naming_no_check_of_the_kind_is_refused():
    @dataclasses.dataclass(frozen=True)
    class Misspelt(_NanCost):
        """Declares a check that does not exist."""

        name = "misspelt"
        expected_failures = {"check_cost_is_finite": "NaN"}

    with pytest.raises(
        ValueError,
        match="names check_cost_is_finite, which is not a check of its kind; valid checks: check_name_is_valid",
    ):
        run_checks(Misspelt())


@parametrize_with_checks([_DeclaredNanCost()])
def test_declared_expected_failures_become_strict_xfails(component, check):
    check(component)


def test_parametrize_with_checks_marks_declared_failures_strict_xfail():
    params = test_declared_expected_failures_become_strict_xfails.pytestmark[0].args[1]
    marked = {p.id: [(m.name, m.kwargs) for m in p.marks] for p in params if p.marks}
    assert marked == {
        "cost_term-declared_nan-check_cost_term_returns_one_finite_cost_per_candidate": [
            ("xfail", {"reason": "NaN until the map is loaded", "strict": True})
        ],
    }


# --- each failure ends with what to change ---------------------------------------------------


class _ReversedTracks(navkit.Predictor):
    """Keeps the latest observation and lists its tracks last id first."""

    name = "reversed_tracks"

    def __init__(self) -> None:
        self._last = None

    def reset(self) -> None:
        self._last = None

    def observe(self, observations):
        self._last = observations

    def tracked(self, now_s):
        o = self._last
        return navkit.ObstacleObservations(o.ids[::-1], o.positions[::-1], o.radii[::-1], o.time_s)

    def predict(self, times_s):
        t = self.tracked(self._last.time_s)
        positions = np.repeat(t.positions[:, None, :], len(times_s), axis=1)
        return navkit.Prediction(t.ids, np.asarray(times_s), positions, None)


def test_a_predictor_reordering_the_tracks_is_told_to_keep_the_observed_order():
    # The suite's first observation (t = 0.0 s) holds tracks 1 and 2; this predictor lists them 2, 1.
    with pytest.raises(AssertionError) as info:
        check_predictor_follows_the_observed_tracks(_ReversedTracks())
    assert str(info.value) == (
        "predictor 'reversed_tracks' breaks check_predictor_follows_the_observed_tracks: at t=0.0 s tracks [2, 1], "
        "predicted [2, 1], observed [1, 2]: return tracks (tracked) and predictions (predict) in the order of the "
        "observation ids, coasted tracks after them"
    )


def test_a_non_finite_cost_is_told_to_return_finite_costs():
    failed = {o.check: o.error for o in run_checks(_NanCost()) if not o.passed}
    assert failed["check_cost_term_returns_one_finite_cost_per_candidate"].endswith(
        "expected finite values: return a (K,) float array with one finite cost per row of context.candidates"
    )


def test_a_cost_term_normalising_over_the_batch_is_told_the_planner_normalises():
    with pytest.raises(AssertionError) as info:
        check_cost_term_scores_each_candidate_on_its_own(_NormalisingCost())
    assert str(info.value).endswith(
        "costs depend on the other candidates: score each candidate from its own rollout, without normalising over "
        "the batch (the planner does)"
    )


@dataclasses.dataclass(frozen=True)
class _WrongPlaceholder(navkit.Constraint):
    """Admits everything; its sentence names a placeholder navkit does not fill."""

    name = "wrong_placeholder"
    rejection = "too close to {obstacle}"

    def evaluate(self, context):
        k = len(context.candidates)
        return navkit.ConstraintResult(np.ones(k, dtype=bool), np.full(k, np.nan), np.full(k, -1))


def test_a_rejection_sentence_with_an_unknown_placeholder_is_told_which_it_may_use():
    with pytest.raises(AssertionError) as info:
        check_constraint_rejection_sentence_formats(_WrongPlaceholder())
    assert str(info.value) == (
        "constraint 'wrong_placeholder' breaks check_constraint_rejection_sentence_formats: 'too close to {obstacle}': "
        "'obstacle': write the rejection sentence with no placeholders but {obstacle_id} and {time_s}"
    )


def test_every_failure_of_the_suite_says_what_to_change():
    # Each rule's failures are raised by _fail, whose fix= is the instruction; a call without
    # one would only fail (TypeError) when a component broke that rule.
    tree = ast.parse(inspect.getsource(conformance))
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "_fail"]
    assert len(calls) >= 40  # every check of CHECKS raises through _fail
    missing = [n.lineno for n in calls if not any(k.arg == "fix" for k in n.keywords)]
    assert missing == []


@dataclasses.dataclass(frozen=True)
class _BrakesOnARow(navkit.Selector):
    """Chooses candidate 0 whatever the evaluation, and calls it braking when nothing is admissible."""

    name = "brakes_on_a_row"

    def select(self, context, evaluation):
        k = len(context.candidates)
        nothing = not np.any(evaluation.admissible)
        return navkit.Selection(
            0,
            tuple(context.candidates[0]),
            nothing,
            np.full((0, k), np.nan),
            np.full(k, np.nan),
            fallback="brake" if nothing else "",
        )


def test_a_brake_fallback_on_a_candidates_row_is_told_what_a_brake_returns_and_to_say_why():
    # 'brake' must be index -1 with the window's braking command, and every fallback needs a reason.
    with pytest.raises(AssertionError) as info:
        check_selector_falls_back_when_nothing_is_admissible(_BrakesOnARow())
    assert str(info.value).endswith(
        ", braking=True, reason '': with fallback 'brake' return index -1, braking=True and the window's braking "
        "command (context.window.brake()); say why in fallback_reason, a sentence"
    )
