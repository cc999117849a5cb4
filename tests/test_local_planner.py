"""The local planner on hand-worked ticks: explanation arrays, misbehaving plugin
components named in the error, and the enhanced vs conventional verdict on a crossing."""

from __future__ import annotations

import math
import types
from dataclasses import dataclass, fields

import numpy as np
import pytest

import navkit
from navkit.assembly.composition import composition_from_table
from navkit.plugin.components import Constraint, ConstraintResult, CostTerm, Planner, Predictor
from navkit.plugin.explanation import Selection
from navkit.plugin.obstacles import ObstacleObservations, Prediction

GOAL = (5.0, 0.0)
# Both presets sample an 11 x 21 grid; from v = 1 m/s, omega = 0 the window is
# [0.85, 1.15] m/s x [-0.3, 0.3] rad/s (1.5 m/s^2 and 3 rad/s^2 over 0.1 s), no duplicates.
K = 11 * 21
ENHANCED_TERMS = ("heading", "goal_distance", "clearance", "future_clearance", "risk", "count")


def moving_robot() -> navkit.RobotState:
    """At the origin facing +x at 1 m/s, not turning."""
    return navkit.RobotState(0.0, 0.0, 0.0, v=1.0, omega=0.0)


def two_ticks(
    planner: navkit.LocalPlanner, before: tuple[float, float], now: tuple[float, float], obstacle_id: int
) -> navkit.Decision:
    """Observe one obstacle (radius 0.15 m) at t = -0.1 s and t = 0 s; return the decision at t = 0."""
    planner.plan(moving_robot(), GOAL, navkit.observations([before], 0.15, time_s=-0.1, ids=[obstacle_id]))
    return planner.plan(moving_robot(), GOAL, navkit.observations([now], 0.15, time_s=0.0, ids=[obstacle_id]))


# The crossing tick. The obstacle is at (1.0, -1.1) at t = -0.1 s and (1.0, -1.0) at t = 0:
# the linear predictor gives it (0, 1) m/s. Straight ahead at 1 m/s the robot is at (t, 0);
# the obstacle is predicted at (1.0, -1.0 + t). At t = 1 s both are at (1.0, 0.0): contact.
# Their centre distance is sqrt(2) |t - 1|, below r_robot + r_obs = 0.25 m for
# |t - 1| < 0.177 s, so the first rollout step inside is t = 0.9 s (0.141 m; at 0.8 s it is
# 0.283 m). The conventional planner keeps the obstacle at (1.0, -1.0): the straight
# rollout along y = 0 passes it at 1.0 m, far more than 0.25 m.
CROSSING = dict(before=(1.0, -1.1), now=(1.0, -1.0), obstacle_id=7)

# The head-on tick. The obstacle is at (2.5, 0) at t = -0.1 s and (2.45, 0) at t = 0: it
# approaches at 0.5 m/s along the robot's line. Any candidate with omega = 0 and
# v >= 0.85 m/s closes the gap at >= 1.35 m/s: 2.45 - 1.35 t <= 0.25 m by t = 1.63 s,
# inside the 2 s horizon. Turning at |omega| = 0.3 rad/s shifts the robot sideways by
# about v omega t^2 / 2 = 0.34 m by t = 1.5 s, enough to pass.
HEAD_ON = dict(before=(2.5, 0.0), now=(2.45, 0.0), obstacle_id=3)


@pytest.fixture
def enhanced(registry: navkit.ComponentRegistry) -> navkit.LocalPlanner:
    return navkit.build_local_planner("enhanced", registry=registry)


@pytest.fixture
def conventional(registry: navkit.ComponentRegistry) -> navkit.LocalPlanner:
    return navkit.build_local_planner("conventional", registry=registry)


@pytest.fixture
def head_on(enhanced: navkit.LocalPlanner) -> navkit.Decision:
    return two_ticks(enhanced, **HEAD_ON)


# --- the crossing obstacle ----------------------------------------------------------------


def test_enhanced_planner_rejects_straight_ahead_before_a_crossing_obstacle(enhanced: navkit.LocalPlanner) -> None:
    explanation = two_ticks(enhanced, **CROSSING).explanation
    k = explanation.find(1.0, 0.0)
    assert (bool(explanation.admissible[k]), str(explanation.rejected_by[k])) == (False, "predicted_collision")


def test_enhanced_rejection_names_the_constraint_the_obstacle_and_the_first_contact(
    enhanced: navkit.LocalPlanner,
) -> None:
    explanation = two_ticks(enhanced, **CROSSING).explanation
    reason = explanation.reason(explanation.find(1.0, 0.0))
    # First rollout step within contact distance: t = 0.9 s (see CROSSING).
    assert reason.startswith("predicted_collision:") and "obstacle 7" in reason and "t+0.90 s" in reason


def test_enhanced_rejection_records_time_and_obstacle_of_first_contact(enhanced: navkit.LocalPlanner) -> None:
    explanation = two_ticks(enhanced, **CROSSING).explanation
    k = explanation.find(1.0, 0.0)
    assert (explanation.violation_time_s[k], explanation.obstacle_id[k]) == (pytest.approx(0.9), 7)


def test_conventional_planner_accepts_straight_ahead_before_a_crossing_obstacle(
    conventional: navkit.LocalPlanner,
) -> None:
    explanation = two_ticks(conventional, **CROSSING).explanation
    k = explanation.find(1.0, 0.0)
    assert (bool(explanation.admissible[k]), explanation.reason(k)) == (True, "")


def test_straight_ahead_candidate_is_exactly_one_metre_per_second_not_turning(enhanced: navkit.LocalPlanner) -> None:
    # The 11 samples over [0.85, 1.15] m/s include 1.0, the 21 over [-0.3, 0.3] include 0.
    explanation = two_ticks(enhanced, **CROSSING).explanation
    assert explanation.candidates[explanation.find(1.0, 0.0)].tolist() == pytest.approx([1.0, 0.0], abs=1e-12)


# --- an obstacle head-on: the enhanced planner turns away -------------------------------------


def test_enhanced_planner_rejects_every_straight_candidate_before_a_head_on_obstacle(head_on: navkit.Decision) -> None:
    explanation = head_on.explanation
    straight = np.abs(explanation.candidates[:, 1]) < 1e-9
    assert straight.sum() == 11 and not explanation.admissible[straight].any()


def test_enhanced_planner_with_admissible_alternatives_does_not_brake(head_on: navkit.Decision) -> None:
    assert head_on.explanation.admissible.any() and not head_on.braking


def test_enhanced_planner_picks_an_admissible_turning_candidate(head_on: navkit.Decision) -> None:
    v, omega = head_on.command
    assert bool(head_on.explanation.admissible[head_on.index]) and abs(omega) > 0.1


def test_command_is_the_chosen_candidate(head_on: navkit.Decision) -> None:
    assert head_on.command == tuple(head_on.explanation.candidates[head_on.index])


# --- explanation arrays -----------------------------------------------------------------------


def test_explanation_cost_arrays_have_one_row_per_term_and_one_column_per_candidate(head_on: navkit.Decision) -> None:
    e = head_on.explanation
    assert (e.raw_costs.shape, e.normalised_costs.shape, e.weighted_costs.shape) == ((6, K),) * 3


def test_explanation_per_candidate_arrays_have_one_entry_per_candidate(head_on: navkit.Decision) -> None:
    e = head_on.explanation
    shapes = [a.shape for a in (e.admissible, e.rejected_by, e.violation_time_s, e.obstacle_id, e.total_cost)]
    assert (e.candidates.shape, e.trajectories.shape, shapes) == ((K, 2), (K, 20, 3), [(K,)] * 5)


def test_explanation_term_names_and_weights_follow_the_composition(head_on: navkit.Decision) -> None:
    # enhanced.toml lists six terms: weight 0.5 each, but 2.0 for the two clearance terms.
    e = head_on.explanation
    assert (e.term_names, e.weights.tolist()) == (ENHANCED_TERMS, [0.5, 0.5, 2.0, 2.0, 0.5, 0.5])


def test_admissible_is_a_boolean_mask(head_on: navkit.Decision) -> None:
    assert head_on.explanation.admissible.dtype == np.bool_


def test_raw_heading_cost_of_straight_ahead_is_zero_with_the_goal_ahead(head_on: navkit.Decision) -> None:
    # Straight along +x towards a goal on the x-axis: heading and bearing to goal are both 0.
    e = head_on.explanation
    assert e.raw("heading")[e.find(1.0, 0.0)] == pytest.approx(0.0, abs=1e-12)


def test_raw_goal_distance_of_straight_ahead_is_what_remains_after_the_horizon(head_on: navkit.Decision) -> None:
    # 1 m/s for the 2 s horizon ends at (2, 0); the goal (5, 0) is 3 m further.
    e = head_on.explanation
    assert e.raw("goal_distance")[e.find(1.0, 0.0)] == pytest.approx(3.0)


def test_normalised_costs_are_min_max_over_admissible_candidates(head_on: navkit.Decision) -> None:
    # SPEC.md Sec. 5: each term rescaled to [0, 1] over the admissible candidates.
    e = head_on.explanation
    raw = e.raw_costs[:, e.admissible]
    low, high = raw.min(axis=1, keepdims=True), raw.max(axis=1, keepdims=True)
    expected = np.divide(raw - low, high - low, out=np.zeros_like(raw), where=high > low)
    np.testing.assert_allclose(e.normalised_costs[:, e.admissible], expected, atol=1e-12)


def test_normalised_and_weighted_costs_are_nan_where_inadmissible(head_on: navkit.Decision) -> None:
    e = head_on.explanation
    rejected = ~e.admissible
    assert np.isnan(e.normalised_costs[:, rejected]).all() and np.isnan(e.weighted_costs[:, rejected]).all()


def test_weighted_costs_are_weight_times_normalised(head_on: navkit.Decision) -> None:
    e = head_on.explanation
    ok = e.admissible
    weights = np.array([0.5, 0.5, 2.0, 2.0, 0.5, 0.5])[:, None]  # as enhanced.toml sets them
    np.testing.assert_allclose(e.weighted_costs[:, ok], weights * e.normalised_costs[:, ok])


def test_total_cost_is_the_sum_of_weighted_costs(head_on: navkit.Decision) -> None:
    e = head_on.explanation
    np.testing.assert_allclose(e.total_cost[e.admissible], e.weighted_costs[:, e.admissible].sum(axis=0))


def test_chosen_candidate_has_the_least_total_cost(head_on: navkit.Decision) -> None:
    e = head_on.explanation
    assert e.total_cost[head_on.index] == np.nanmin(e.total_cost)


def test_rejected_by_is_empty_exactly_where_admissible(head_on: navkit.Decision) -> None:
    e = head_on.explanation
    assert ((e.rejected_by == "") == e.admissible).all()


def test_rejected_by_names_the_rejecting_constraint(head_on: navkit.Decision) -> None:
    e = head_on.explanation
    assert set(e.rejected_by[~e.admissible].tolist()) == {"predicted_collision"}


def test_reason_of_a_rejected_candidate_names_the_constraint_and_the_obstacle(head_on: navkit.Decision) -> None:
    e = head_on.explanation
    reason = e.reason(e.find(1.0, 0.0))
    assert reason.startswith("predicted_collision:") and "obstacle 3" in reason


def test_reason_of_an_admissible_candidate_is_empty(head_on: navkit.Decision) -> None:
    assert head_on.explanation.reason(head_on.index) == ""


def test_unknown_term_name_in_explanation_lists_the_terms(head_on: navkit.Decision) -> None:
    with pytest.raises(KeyError) as info:
        head_on.explanation.raw("speed")
    assert all(name in str(info.value) for name in ENHANCED_TERMS)


def test_explanation_arrays_are_read_only(head_on: navkit.Decision) -> None:
    # hookspecs.tick: observers receive the decision; "its arrays are read-only".
    e = head_on.explanation
    writable = [
        f.name for f in fields(e) if isinstance(getattr(e, f.name), np.ndarray) and getattr(e, f.name).flags.writeable
    ]
    assert writable == []


def test_observer_writing_to_a_decision_does_not_change_the_planners_weights(enhanced: navkit.LocalPlanner) -> None:
    decision = two_ticks(enhanced, **HEAD_ON)
    try:
        decision.explanation.weights[0] = 99.0  # what a careless observer might do
    except ValueError:
        pass  # read-only: the planner is safe
    after = enhanced.plan(moving_robot(), GOAL, navkit.observations([(2.4, 0.0)], 0.15, time_s=0.1, ids=[3]))
    assert after.explanation.weights[0] == 0.5  # enhanced.toml: heading weight 0.5


def with_fallback(registry: navkit.ComponentRegistry, preset: str, fallback: str) -> navkit.LocalPlanner:
    """``preset`` with its planner's fallback set to ``fallback``."""
    import tomllib

    from navkit.assembly.composition import resolve_composition_source

    table = tomllib.loads(resolve_composition_source(preset).read_text())
    table["selector"]["fallback"] = fallback
    return navkit.LocalPlanner(composition_from_table(table, registry), registry, navkit.RobotLimits(), 0.1)


# An obstacle overlapping the robot now: every rollout starts in contact, nothing is admissible.
OVERLAPPING = navkit.observations([(0.05, 0.0)], 0.15, time_s=0.0)


def test_braking_decision_has_no_chosen_candidate(registry: navkit.ComponentRegistry) -> None:
    decision = with_fallback(registry, "enhanced", "brake").plan(moving_robot(), GOAL, OVERLAPPING)
    assert (decision.braking, decision.index, bool(decision.explanation.admissible.any())) == (True, -1, False)
    assert decision.fallback == "brake"


def test_braking_command_slows_at_the_deceleration_limit_and_stops_turning(registry: navkit.ComponentRegistry) -> None:
    # From 1 m/s, 1.5 m/s^2 for 0.1 s takes 0.15 m/s off; omega = 0 is inside the window.
    decision = with_fallback(registry, "enhanced", "brake").plan(moving_robot(), GOAL, OVERLAPPING)
    assert decision.command == pytest.approx((0.85, 0.0))


def test_escape_decision_drives_a_candidate_and_says_so(enhanced: navkit.LocalPlanner) -> None:
    decision = enhanced.plan(moving_robot(), GOAL, OVERLAPPING)
    e = decision.explanation
    assert not e.admissible.any()
    assert (decision.fallback, decision.braking) == ("escape", False)
    assert decision.command == tuple(e.candidates[decision.index])
    assert e.fallback == "escape" and e.fallback_reason.startswith("no admissible candidate: escaping")


def test_escape_from_an_overlap_turns_away_from_the_obstacle(enhanced: navkit.LocalPlanner) -> None:
    # The obstacle's centre is 0.1 m ahead and 0.1 m to the left: 0.141 m away, inside the
    # contact distance 0.25 m, so every rollout violates at its first step (t+0.1 s) and the
    # escape takes the shallowest intrusion. Straight on, the robot passes the centre 0.1 m
    # off (intrusion 0.15 m); turning left brings it closer; turning right at the window's
    # limit (omega = -0.3 rad/s) takes it furthest away.
    decision = enhanced.plan(moving_robot(), GOAL, navkit.observations([(0.1, 0.1)], 0.15, time_s=0.0))
    assert decision.fallback == "escape"
    assert decision.command[1] == pytest.approx(-0.3)
    assert "t+0.10 s" in decision.explanation.fallback_reason


# --- misbehaving plugin components ------------------------------------------------------------

NOW = 2.5  # the tick's instant: errors must say "t=2.500 s"


def plugin_of(name: str, **registrations: list[type]) -> types.ModuleType:
    """An in-process plugin module registering the given components per hook."""
    module = types.ModuleType(name)
    for hook_name, classes in registrations.items():

        def hook(classes=classes):
            return list(classes)

        hook.__name__ = hook_name
        setattr(module, hook_name, navkit.hookimpl(hook))
    return module


def planner_with(
    plugin: types.ModuleType, *, cost_terms=(), constraints=({"name": "collision"},), planner="dwa", predictor="static"
) -> navkit.LocalPlanner:
    registry = navkit.load_plugins(plugins=[plugin]).registry
    table = {
        "predictor": {"name": predictor},
        "selector": {"name": planner},
        "constraints": list(constraints),
        "cost_terms": [{"name": "heading", "weight": 1.0}, *cost_terms],
    }
    return navkit.LocalPlanner(
        composition_from_table(table, registry, source="test"), registry, navkit.RobotLimits(), 0.1
    )


def plan_once(planner: navkit.LocalPlanner) -> navkit.Decision:
    return planner.plan(moving_robot(), GOAL, navkit.observations([(3.0, 2.0)], 0.15, time_s=NOW))


def plugin_error(planner: navkit.LocalPlanner) -> navkit.PluginError:
    with pytest.raises(navkit.PluginError) as info:
        plan_once(planner)
    return info.value


@dataclass(frozen=True)
class WrongShapeCost(CostTerm):
    """Returns three costs whatever the number of candidates."""

    name = "wrong_shape"

    def cost(self, context):
        return np.zeros(3)


@dataclass(frozen=True)
class NaNCost(CostTerm):
    """NaN for every candidate."""

    name = "nan_cost"

    def cost(self, context):
        return np.full(context.candidates.shape[0], np.nan)


@dataclass(frozen=True)
class NaNWhereRejectedCost(CostTerm):
    """NaN exactly where the rollout touches an obstacle now (where `collision` rejects)."""

    name = "nan_where_rejected"

    def cost(self, context):
        touching = (context.nearest_current <= 0).any(axis=1)
        return np.where(touching, np.nan, 0.0)


@dataclass(frozen=True)
class RaisingCost(CostTerm):
    """Divides by zero."""

    name = "raising"

    def cost(self, context):
        raise ZeroDivisionError("cannot score today")


@dataclass(frozen=True)
class RecklessPlanner(Planner):
    """Always full speed ahead, far beyond any robot's limit."""

    name = "reckless"

    def select(self, context, evaluation):
        k = context.candidates.shape[0]
        nan = np.full(evaluation.raw_costs.shape, np.nan)
        return Selection(0, (10.0, 0.0), False, nan, np.full(k, np.nan))


@dataclass(frozen=True)
class NaNPlanner(Planner):
    """Returns NaN as the command."""

    name = "nan_planner"

    def select(self, context, evaluation):
        k = context.candidates.shape[0]
        return Selection(0, (math.nan, 0.0), False, np.zeros(evaluation.raw_costs.shape), np.zeros(k))


@dataclass(frozen=True)
class ShortConstraint(Constraint):
    """Judges only the first candidate."""

    name = "short"

    def evaluate(self, context):
        return ConstraintResult(np.ones(1, dtype=bool), np.full(1, np.nan), np.full(1, -1, dtype=np.int64))


@dataclass
class ForgetfulPredictor(Predictor):
    """Predicts no obstacle at all, whatever it observed."""

    name = "forgetful"

    def observe(self, observations):
        pass

    def tracked(self, now_s):
        return ObstacleObservations.empty(now_s)

    def predict(self, times_s):
        return Prediction(np.zeros(0, dtype=np.int64), times_s, np.zeros((0, len(times_s), 2)))


def test_cost_of_wrong_shape_is_reported_with_component_plugin_and_tick() -> None:
    error = plugin_error(
        planner_with(
            plugin_of("shape_plugin", register_cost_terms=[WrongShapeCost]),
            cost_terms=[{"name": "wrong_shape", "weight": 1.0}],
        )
    )
    message = str(error)
    assert "'wrong_shape'" in message and "'shape_plugin'" in message and "t=2.500 s" in message
    assert "(3,)" in message and f"({K},)" in message  # found and expected shapes


def test_nan_cost_on_an_admissible_candidate_is_reported_with_component_plugin_and_tick() -> None:
    error = plugin_error(
        planner_with(
            plugin_of("nan_plugin", register_cost_terms=[NaNCost]), cost_terms=[{"name": "nan_cost", "weight": 1.0}]
        )
    )
    message = str(error)
    assert "'nan_cost'" in message and "'nan_plugin'" in message and "t=2.500 s" in message and "nan" in message


def test_nan_cost_only_on_rejected_candidates_is_accepted() -> None:
    # Costs need only be finite where the candidate is admissible (hookspecs.register_cost_terms).
    planner = planner_with(
        plugin_of("lenient_plugin", register_cost_terms=[NaNWhereRejectedCost]),
        cost_terms=[{"name": "nan_where_rejected", "weight": 1.0}],
    )
    decision = planner.plan(moving_robot(), GOAL, navkit.observations([(1.5, 0.0)], 0.15, time_s=NOW))
    assert not decision.braking and np.isfinite(decision.command).all()


def test_cost_term_that_raises_is_reported_with_component_plugin_and_tick() -> None:
    error = plugin_error(
        planner_with(
            plugin_of("raising_plugin", register_cost_terms=[RaisingCost]),
            cost_terms=[{"name": "raising", "weight": 1.0}],
        )
    )
    message = str(error)
    assert "'raising'" in message and "'raising_plugin'" in message and "t=2.500 s" in message
    assert "ZeroDivisionError" in message and "cannot score today" in message


def test_cost_term_that_raises_chains_the_original_exception() -> None:
    error = plugin_error(
        planner_with(
            plugin_of("raising_plugin", register_cost_terms=[RaisingCost]),
            cost_terms=[{"name": "raising", "weight": 1.0}],
        )
    )
    assert isinstance(error.__cause__, ZeroDivisionError)


def test_labelled_cost_term_is_reported_by_its_label() -> None:
    error = plugin_error(
        planner_with(
            plugin_of("raising_plugin", register_cost_terms=[RaisingCost]),
            cost_terms=[{"name": "raising", "label": "my_raiser", "weight": 1.0}],
        )
    )
    assert "'my_raiser'" in str(error)


def test_planner_choosing_outside_the_window_is_reported_with_component_plugin_and_tick() -> None:
    error = plugin_error(
        planner_with(plugin_of("reckless_plugin", register_planners=[RecklessPlanner]), planner="reckless")
    )
    message = str(error)
    assert "'reckless'" in message and "'reckless_plugin'" in message and "t=2.500 s" in message
    # The window from 1 m/s: [0.85, 1.15] m/s; 10 m/s is outside it.
    assert "10.0" in message and "0.85" in message and "1.15" in message


def test_planner_choosing_nan_is_reported_with_component_plugin_and_tick() -> None:
    error = plugin_error(
        planner_with(plugin_of("nan_planner_plugin", register_planners=[NaNPlanner]), planner="nan_planner")
    )
    message = str(error)
    assert "'nan_planner'" in message and "'nan_planner_plugin'" in message and "t=2.500 s" in message


def test_constraint_of_wrong_shape_is_reported_with_component_plugin_and_tick() -> None:
    error = plugin_error(
        planner_with(plugin_of("short_plugin", register_constraints=[ShortConstraint]), constraints=[{"name": "short"}])
    )
    message = str(error)
    assert "'short'" in message and "'short_plugin'" in message and "t=2.500 s" in message and "admissible" in message


def test_predictor_losing_observed_obstacles_is_reported_with_component_plugin_and_tick() -> None:
    error = plugin_error(
        planner_with(plugin_of("forgetful_plugin", register_predictors=[ForgetfulPredictor]), predictor="forgetful")
    )
    message = str(error)
    assert "'forgetful'" in message and "'forgetful_plugin'" in message and "t=2.500 s" in message


# --- a planner's fallback must match what was admissible -------------------------------------


def labelling_planner(index: int, braking: bool, fallback: str) -> type[Planner]:
    """A planner that returns candidate ``index`` (or brakes) with the given fallback label."""

    @dataclass(frozen=True)
    class Labelling(Planner):
        name = "labelling"

        def select(self, context, evaluation):
            k = context.candidates.shape[0]
            command = context.window.brake() if braking else tuple(context.candidates[index])
            return Selection(
                index,
                command,
                braking,
                np.full(evaluation.raw_costs.shape, np.nan),
                np.full(k, np.nan),
                fallback=fallback,
                fallback_reason="test",
            )

    return Labelling


# The obstacle at (3, 2) of plan_once leaves every candidate admissible; one overlapping
# the robot at (0.05, 0) leaves none.
@pytest.mark.parametrize(
    ("index", "braking", "fallback", "obstacle", "expected"),
    [
        (0, False, "escape", (3.0, 2.0), "fallback 'escape' although 231 candidates are admissible"),
        (0, False, "", (0.05, 0.0), "no fallback named although no candidate is admissible"),
        (0, False, "brake", (0.05, 0.0), "braking=False with fallback 'brake'"),
        (-1, True, "escape", (0.05, 0.0), "braking=True with fallback 'escape'"),
        (0, False, "swerve", (0.05, 0.0), "fallback 'swerve' is not one of ''"),
    ],
)
def test_a_fallback_label_that_contradicts_admissibility_is_refused(
    index, braking, fallback, obstacle, expected
) -> None:
    planner = planner_with(
        plugin_of("labelling_plugin", register_planners=[labelling_planner(index, braking, fallback)]),
        planner="labelling",
    )
    with pytest.raises(navkit.PluginError) as info:
        planner.plan(moving_robot(), GOAL, navkit.observations([obstacle], 0.15, time_s=NOW))
    assert expected in str(info.value) and "'labelling_plugin'" in str(info.value)


@dataclass(frozen=True)
class UntimedConstraint(Constraint):
    """Rejects every candidate without saying when the violation happens."""

    name = "untimed"

    def evaluate(self, context):
        k = context.candidates.shape[0]
        return ConstraintResult(np.zeros(k, dtype=bool), np.full(k, np.nan), np.full(k, -1, dtype=np.int64))


def test_a_rejection_without_a_violation_time_is_reported_with_component_plugin_and_tick() -> None:
    # The escape fallback ranks rejected candidates by their violation time: a NaN there
    # would read as "never violates". Candidate 0 is the first rejected.
    error = plugin_error(
        planner_with(
            plugin_of("untimed_plugin", register_constraints=[UntimedConstraint]), constraints=[{"name": "untimed"}]
        )
    )
    message = str(error)
    assert "'untimed'" in message and "'untimed_plugin'" in message and "t=2.500 s" in message
    assert "candidate 0" in message and "violation_time_s nan" in message


def test_stage_times_name_every_stage_and_add_up_to_the_tick():
    import itertools

    import navkit as nk

    planner = nk.build_local_planner("enhanced")
    # A clock that ticks once per reading: each guarded call spans exactly one unit.
    planner.stage_clock = itertools.count().__next__
    planner.plan(nk.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), nk.observations([[2.0, 0.5]], 0.15, time_s=0.0))
    times = planner.stage_times
    assert set(times) == {
        "trajectory_generator",
        "predictor",
        "selector",
        "checks",
        "constraint:predicted_collision",
        *(f"cost_term:{t}" for t in ("heading", "goal_distance", "clearance", "future_clearance", "risk", "count")),
    }
    # One unit per call: the predictor is called three times (observe, tracked, predict).
    assert times["predictor"] == 3 and times["trajectory_generator"] == 1 and times["cost_term:risk"] == 1
    # Readings: 1 at the start, 2 per guarded call (12 calls: generator, 3 predictor, 1
    # constraint, 6 cost terms, planner), 1 at the end; 26 readings span 25 units, 12 of
    # them inside the calls and 13 between them.
    assert sum(times.values()) == 25 and times["checks"] == 13
    planner.stage_clock = None
    planner.plan(nk.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), nk.observations([[2.0, 0.5]], 0.15, time_s=0.1))
    assert planner.stage_times == times  # untouched without a clock
