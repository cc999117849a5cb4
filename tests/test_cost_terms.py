"""Built-in cost terms (SPEC section 5, Eq. 6-12), on tick contexts worked out by hand.

Unless stated otherwise: robot at the origin facing +x, robot radius 0.1 m, obstacle
radius 0.15 m (contact at a centre distance of 0.25 m), v_max 1.5 m/s so
d_safe = v_max / 4 = 0.375 m, horizon 2 s in steps of 0.1 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navkit.plugin.robot import RobotLimits, RobotState
from navkit.testing import make_context
from navkit_builtins.cost_terms import (
    ClearanceCost,
    CountCost,
    FutureClearanceCost,
    GoalDistanceCost,
    HeadingCost,
    RiskCost,
    RiskRule,
    VelocityCost,
    risk_table,
)

D_SAFE = 0.375  # 1.5 m/s / 4
CONTACT = 0.25  # 0.1 m + 0.15 m
STILL = [[0.0, 0.0]]  # stays at the origin: final pose (0, 0, 0)
STRAIGHT = [[1.0, 0.0]]  # 1 m/s along +x: final pose (2, 0, 0)
DEG = math.pi / 180


def polar(distance, bearing_deg):
    return [distance * math.cos(bearing_deg * DEG), distance * math.sin(bearing_deg * DEG)]


def test_default_safety_distance_is_a_quarter_of_v_max():
    # 1.5 m/s / 4.
    assert make_context().d_safe == pytest.approx(0.375, abs=1e-15)


# --- heading ---------------------------------------------------------------------------


def test_heading_cost_is_zero_for_a_goal_straight_ahead():
    ctx = make_context(candidates=STILL, goal=(5.0, 0.0))
    assert HeadingCost().cost(ctx)[0] == pytest.approx(0.0, abs=1e-15)


def test_heading_cost_is_pi_for_a_goal_behind():
    ctx = make_context(candidates=STILL, goal=(-5.0, 0.0))
    # Facing +x, the goal bearing is 180 degrees.
    assert HeadingCost().cost(ctx)[0] == pytest.approx(math.pi, abs=1e-12)


@pytest.mark.parametrize("goal", [(0.0, 5.0), (0.0, -5.0)])
def test_heading_cost_is_half_pi_for_a_goal_at_ninety_degrees(goal):
    ctx = make_context(candidates=STILL, goal=goal)
    # Goal abeam, to the left or the right: |+-90 degrees|.
    assert HeadingCost().cost(ctx)[0] == pytest.approx(math.pi / 2, abs=1e-12)


def test_heading_cost_is_measured_at_the_end_of_the_rollout():
    ctx = make_context(candidates=[[0.0, 0.5]], goal=(5.0, 0.0))
    # Turning on the spot at 0.5 rad/s for 2 s ends facing 1 rad; the goal lies at 0 rad.
    assert HeadingCost().cost(ctx)[0] == pytest.approx(1.0, abs=1e-12)


def test_heading_cost_uses_the_bearing_from_the_final_position():
    ctx = make_context(candidates=STRAIGHT, goal=(2.0, 3.0))
    # Final pose (2, 0) facing +x; the goal (2, 3) is straight to the left from there.
    assert HeadingCost().cost(ctx)[0] == pytest.approx(math.pi / 2, abs=1e-9)


@settings(max_examples=80, deadline=None)
@given(
    theta=st.floats(-10.0, 10.0),
    gx=st.floats(-20.0, 20.0),
    gy=st.floats(-20.0, 20.0),
    v=st.floats(0.0, 1.5),
    omega=st.floats(-1.0, 1.0),
)
def test_heading_cost_always_lies_in_zero_to_pi(theta, gx, gy, v, omega):
    ctx = make_context(state=RobotState(0.0, 0.0, theta), candidates=[[v, omega]], goal=(gx, gy))
    cost = HeadingCost().cost(ctx)[0]
    assert 0.0 <= cost <= math.pi


# --- velocity --------------------------------------------------------------------------


def test_velocity_cost_is_the_shortfall_from_v_max():
    ctx = make_context(candidates=[[0.0, 0.0], [0.5, 0.3], [1.5, -1.0]])
    # 1.5 - v for v = 0, 0.5, 1.5; the turn rate does not matter.
    np.testing.assert_allclose(VelocityCost().cost(ctx), [1.5, 1.0, 0.0], atol=1e-15)


# --- goal distance ---------------------------------------------------------------------


def test_goal_distance_from_the_start_for_a_still_candidate():
    ctx = make_context(candidates=STILL, goal=(3.0, 4.0))
    # 3-4-5 triangle.
    assert GoalDistanceCost().cost(ctx)[0] == pytest.approx(5.0, abs=1e-12)


def test_goal_distance_is_from_the_end_of_the_rollout():
    ctx = make_context(candidates=[STRAIGHT[0], [0.5, 0.0]], goal=(5.0, 4.0))
    # Final positions (2, 0) and (1, 0): offsets (3, 4) and (4, 4).
    np.testing.assert_allclose(GoalDistanceCost().cost(ctx), [5.0, math.sqrt(32.0)], atol=1e-9)


# --- clearance -------------------------------------------------------------------------


def test_clearance_cost_from_the_surface_distance():
    ctx = make_context(candidates=STILL, obstacle_positions=[[1.0, 0.0]])
    # Surface distance 1 - 0.25 = 0.75 m: exp(5 (0.375 - 0.75)).
    assert ClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - 0.75)), rel=1e-12)


def test_clearance_cost_is_one_at_the_safety_distance():
    ctx = make_context(candidates=STILL, obstacle_positions=[[CONTACT + D_SAFE, 0.0]])
    # Surface distance exactly d_safe: exp(0).
    assert ClearanceCost().cost(ctx)[0] == pytest.approx(1.0, rel=1e-12)


def test_clearance_cost_takes_the_closest_approach_over_the_rollout():
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[1.0, 0.5]])
    # Passing (1, 0) at t = 1 s, 0.5 m from the centre: surface 0.25 m.
    assert ClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - 0.25)), rel=1e-9)


def test_clearance_cost_final_step_option_uses_only_the_last_pose():
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[1.0, 0.5]])
    # From the final (2, 0): centre distance sqrt(1 + 0.25), surface that minus 0.25.
    d = math.sqrt(1.25) - CONTACT
    assert ClearanceCost(steps="final").cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - d)), rel=1e-9)


def test_clearance_cost_centre_option_ignores_the_radii():
    ctx = make_context(candidates=STILL, obstacle_positions=[[1.0, 0.0]])
    # Centre distance 1 m: exp(5 (0.375 - 1)).
    assert ClearanceCost(distance="centre").cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - 1.0)), rel=1e-12)


def test_clearance_cost_uses_the_nearest_obstacle():
    ctx = make_context(candidates=STILL, obstacle_positions=[[2.0, 0.0], [0.0, -0.8], [-1.5, 1.5]])
    # Nearest centre 0.8 m away: surface 0.55 m.
    assert ClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - 0.55)), rel=1e-12)


def test_clearance_cost_gain_scales_the_exponent():
    ctx = make_context(candidates=STILL, obstacle_positions=[[1.0, 0.0]])
    # gain 2: exp(2 (0.375 - 0.75)).
    assert ClearanceCost(gain=2.0).cost(ctx)[0] == pytest.approx(math.exp(2.0 * (D_SAFE - 0.75)), rel=1e-12)


def test_clearance_cost_uses_an_explicit_safety_distance():
    ctx = make_context(candidates=STILL, obstacle_positions=[[1.0, 0.0]], limits=RobotLimits(safety_distance_m=0.6))
    # d_safe 0.6 m set explicitly: exp(5 (0.6 - 0.75)).
    assert ClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (0.6 - 0.75)), rel=1e-12)


def test_clearance_cost_ignores_where_obstacles_are_predicted_to_go():
    ctx = make_context(candidates=STILL, obstacle_positions=[[1.0, 0.0]], obstacle_velocities=[[-0.3, 0.0]])
    # Current position only: still surface 0.75 m, though the prediction comes to 0.4 m.
    assert ClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - 0.75)), rel=1e-12)


@pytest.mark.parametrize("term", [ClearanceCost, FutureClearanceCost])
def test_clearance_costs_are_zero_without_obstacles(term):
    ctx = make_context()
    # exp(gain (d_safe - inf)) = 0 for every candidate.
    np.testing.assert_array_equal(term().cost(ctx), np.zeros(len(ctx.candidates)))


# --- future clearance -------------------------------------------------------------------


def test_future_clearance_uses_the_predicted_position_at_the_same_instant():
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[3.0, 0.0]], obstacle_velocities=[[1.0, 0.0]])
    # Robot at t, obstacle at 3 + t: the time-aligned gap is 3 m (surface 2.75 m) throughout.
    assert FutureClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - 2.75)), rel=1e-9)


def test_future_clearance_sees_an_approaching_obstacle_that_clearance_does_not():
    ctx = make_context(candidates=STILL, obstacle_positions=[[2.0, 0.0]], obstacle_velocities=[[-0.5, 0.0]])
    # At t = 2 s the obstacle is predicted at (1, 0): surface 0.75 m; now it is 1.75 m away.
    assert FutureClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - 0.75)), rel=1e-9)
    assert ClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - 1.75)), rel=1e-9)


def test_future_clearance_takes_the_worst_instant_over_the_horizon():
    ctx = make_context(candidates=STILL, obstacle_positions=[[-1.0, 0.5]], obstacle_velocities=[[1.0, 0.0]])
    # Obstacle at (-1 + t, 0.5): closest at t = 1 s, centre 0.5 m, surface 0.25 m.
    assert FutureClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - 0.25)), rel=1e-9)


def test_future_clearance_final_step_option_uses_the_last_instant_only():
    ctx = make_context(candidates=STILL, obstacle_positions=[[-1.0, 0.5]], obstacle_velocities=[[1.0, 0.0]])
    # At t = 2 s the obstacle is at (1, 0.5): centre sqrt(1.25) m.
    d = math.sqrt(1.25) - CONTACT
    assert FutureClearanceCost(steps="final").cost(ctx)[0] == pytest.approx(math.exp(5.0 * (D_SAFE - d)), rel=1e-9)


def test_future_clearance_centre_option_ignores_the_radii():
    ctx = make_context(candidates=STILL, obstacle_positions=[[2.0, 0.0]], obstacle_velocities=[[-0.5, 0.0]])
    # Predicted centre distance at t = 2 s: 1 m.
    cost = FutureClearanceCost(distance="centre").cost(ctx)[0]
    assert cost == pytest.approx(math.exp(5.0 * (D_SAFE - 1.0)), rel=1e-9)


@settings(max_examples=50, deadline=None)
@given(d1=st.floats(0.3, 5.0), d2=st.floats(0.3, 5.0))
def test_clearance_cost_decreases_with_distance(d1, d2):
    if abs(d1 - d2) < 1e-6:
        return
    near, far = sorted([d1, d2])
    ctx = make_context(candidates=STILL, obstacle_positions=[[near, 0.0]])
    ctx_far = make_context(candidates=STILL, obstacle_positions=[[far, 0.0]])
    # exp(gain (d_safe - d)) is strictly decreasing in d.
    assert ClearanceCost().cost(ctx)[0] > ClearanceCost().cost(ctx_far)[0]


# --- risk ------------------------------------------------------------------------------

# Obstacles are placed around the still robot at (distance in d_safe, bearing in degrees).
# Bearings 10 (< 15 = pi/12), 20 (between pi/12 and pi/6 = 30) and 40 (> 30) degrees.

DEFAULT_CASES = [
    (0.5, 10, 1.6),  # within pi/12 and d_safe: beta5
    (0.5, 20, 0.8),  # within pi/6 and d_safe: beta4
    (1.5, 20, 0.4),  # within pi/6 and 2 d_safe: beta3
    (2.5, 20, 0.2),  # within pi/6 and 3 d_safe: beta2
    (2.5, 10, 0.2),  # within pi/12 but beyond d_safe and 2 d_safe: first match is the beta2 row
    (4.0, 10, 0.1),  # within pi/12 and beyond 3 d_safe: beta1
    (4.0, 20, 0.0),  # beyond 3 d_safe outside pi/12: no rule
    (0.5, 40, 0.0),  # outside pi/6: no rule
    (0.5, -10, 1.6),  # the bearing counts by magnitude: right side as left
    (1.5, -20, 0.4),
]


@pytest.mark.parametrize("d_in_dsafe, bearing_deg, beta", DEFAULT_CASES)
def test_risk_default_table(d_in_dsafe, bearing_deg, beta):
    ctx = make_context(candidates=STILL, obstacle_positions=[polar(d_in_dsafe * D_SAFE, bearing_deg)])
    assert RiskCost().cost(ctx)[0] == pytest.approx(beta, abs=1e-12)


PAPER_LITERAL_CASES = [
    (4.0, 10, 0.1),  # |theta| <= pi/12, d > d_safe: beta1
    (2.5, 10, 0.1),  # first match: still the beta1 row
    (0.5, 10, 0.2),  # |theta| <= pi/12, d <= d_safe: beta2
    (0.5, 20, 0.4),  # |theta| <= pi/6, d <= d_safe: beta3
    (1.5, 20, 0.8),  # |theta| <= pi/6, d <= 2 d_safe: beta4
    (2.5, 20, 1.6),  # |theta| <= pi/6, d <= 3 d_safe: beta5
    (4.0, 20, 0.0),  # no row
    (0.5, 40, 0.0),  # no row
]


@pytest.mark.parametrize("d_in_dsafe, bearing_deg, beta", PAPER_LITERAL_CASES)
def test_risk_paper_literal_table(d_in_dsafe, bearing_deg, beta):
    ctx = make_context(candidates=STILL, obstacle_positions=[polar(d_in_dsafe * D_SAFE, bearing_deg)])
    assert RiskCost(table="paper_literal").cost(ctx)[0] == pytest.approx(beta, abs=1e-12)


def test_risk_distance_bound_is_inclusive_at_exactly_one_safety_distance():
    # Dead ahead at exactly 0.375 m (exact in binary): d <= 1 d_safe holds, beta5.
    ctx = make_context(candidates=STILL, obstacle_positions=[[0.375, 0.0]])
    assert RiskCost().cost(ctx)[0] == pytest.approx(1.6, abs=1e-12)


def test_risk_at_exactly_three_safety_distances_is_the_beta2_row():
    # Dead ahead at 1.125 m = 3 d_safe: the beta2 row (d <= 3) matches, beta1 (d > 3) does not.
    ctx = make_context(candidates=STILL, obstacle_positions=[[1.125, 0.0]])
    assert RiskCost().cost(ctx)[0] == pytest.approx(0.2, abs=1e-12)


def test_risk_sums_over_obstacles():
    positions = [polar(0.5 * D_SAFE, 10), polar(1.5 * D_SAFE, -20), polar(0.5 * D_SAFE, 40)]
    ctx = make_context(candidates=STILL, obstacle_positions=positions)
    # beta5 + beta3 + 0.
    assert RiskCost().cost(ctx)[0] == pytest.approx(1.6 + 0.4, abs=1e-12)


def test_risk_uses_the_given_betas():
    ctx = make_context(candidates=STILL, obstacle_positions=[polar(1.5 * D_SAFE, 20)])
    # The beta3 row with betas (1, 2, 3, 4, 5).
    assert RiskCost(betas=(1.0, 2.0, 3.0, 4.0, 5.0)).cost(ctx)[0] == pytest.approx(3.0, abs=1e-12)


def test_risk_bearing_is_relative_to_the_final_heading():
    state = RobotState(0.0, 0.0, math.pi / 2)
    # Facing +y, an obstacle at (0, 0.3) is dead ahead at 0.8 d_safe: beta5 ...
    ahead = make_context(state=state, candidates=STILL, obstacle_positions=[[0.0, 0.3]])
    assert RiskCost().cost(ahead)[0] == pytest.approx(1.6, abs=1e-12)
    # ... and one at (0.3, 0) is 90 degrees to the right: no rule.
    abeam = make_context(state=state, candidates=STILL, obstacle_positions=[[0.3, 0.0]])
    assert RiskCost().cost(abeam)[0] == 0.0


def test_risk_uses_the_predicted_position_at_the_end_of_the_rollout():
    # Now 3 m ahead (8 d_safe: beta1); at t = 2 s predicted at (3 - 2 * 1.4, 0) = (0.2, 0),
    # 0.53 d_safe dead ahead: beta5.
    ctx = make_context(candidates=STILL, obstacle_positions=[[3.0, 0.0]], obstacle_velocities=[[-1.4, 0.0]])
    assert RiskCost().cost(ctx)[0] == pytest.approx(1.6, abs=1e-12)


def test_risk_custom_table_first_matching_rule_wins():
    rules = (RiskRule(math.pi / 4, 2.0, max_distance_dsafe=2.0), RiskRule(math.pi / 2, 0.5))
    term = RiskCost(table="custom", rules=rules)
    cases = [
        (polar(1.5 * D_SAFE, 30), 2.0),  # both rules match; the first wins
        (polar(3.0 * D_SAFE, 30), 0.5),  # too far for the first, within the second
        (polar(1.5 * D_SAFE, 60), 0.5),  # too wide for the first
        (polar(1.5 * D_SAFE, 100), 0.0),  # neither
    ]
    for position, expected in cases:
        ctx = make_context(candidates=STILL, obstacle_positions=[position])
        assert term.cost(ctx)[0] == pytest.approx(expected, abs=1e-12), position


def test_risk_rule_minimum_distance_is_exclusive():
    term = RiskCost(table="custom", rules=(RiskRule(math.pi, 1.0, min_distance_dsafe=1.0),))
    # d > min_distance: at exactly 1 d_safe (0.375 m) the rule does not apply, at 1.1 it does.
    at = make_context(candidates=STILL, obstacle_positions=[[0.375, 0.0]])
    beyond = make_context(candidates=STILL, obstacle_positions=[[1.1 * D_SAFE, 0.0]])
    assert term.cost(at)[0] == 0.0
    assert term.cost(beyond)[0] == pytest.approx(1.0, abs=1e-12)


def test_risk_is_zero_without_obstacles():
    ctx = make_context()
    np.testing.assert_array_equal(RiskCost().cost(ctx), np.zeros(len(ctx.candidates)))


def test_risk_table_default_betas_rise_towards_the_closest_row():
    # SPEC: beta rising from the far-ahead row (beta1) to the immediate-proximity row (beta5).
    betas = [rule.beta for rule in risk_table("default", (0.1, 0.2, 0.4, 0.8, 1.6))]
    assert betas == [1.6, 0.8, 0.4, 0.2, 0.1]


@pytest.mark.parametrize(
    "make",
    [
        lambda: RiskRule(-0.1, 1.0),  # bearing below 0
        lambda: RiskRule(4.0, 1.0),  # bearing above pi
        lambda: RiskRule(0.5, -1.0),  # negative beta
        lambda: RiskRule(0.5, math.inf),  # infinite beta
        lambda: RiskRule(0.5, 1.0, max_distance_dsafe=1.0, min_distance_dsafe=1.0),  # empty distance band
        lambda: RiskCost(table="custom"),  # custom with no rules
        lambda: RiskCost(rules=(RiskRule(0.5, 1.0),)),  # rules with a named table
        lambda: RiskCost(betas=(0.1, 0.2, 0.4, 0.8)),  # four betas
        lambda: RiskCost(betas=(0.1, 0.2, -0.4, 0.8, 1.6)),  # a negative beta
        lambda: RiskCost(table="nonsense"),  # unknown table
        lambda: risk_table("nonsense", (0.1, 0.2, 0.4, 0.8, 1.6)),
        lambda: ClearanceCost(gain=0.0),
        lambda: FutureClearanceCost(gain=-1.0),
        lambda: ClearanceCost(gain=math.inf),
        lambda: CountCost(cone_rad=0.0),
        lambda: CountCost(cone_rad=4.0),
        lambda: CountCost(max_distance_m=0.0),
    ],
)
def test_invalid_parameters_raise_value_error(make):
    with pytest.raises(ValueError):
        make()


# --- count -----------------------------------------------------------------------------


def count_with(bearings_deg, distances=None, **kwargs):
    distances = distances or [1.0] * len(bearings_deg)
    positions = [polar(d, b) for d, b in zip(distances, bearings_deg, strict=True)]
    ctx = make_context(candidates=STILL, obstacle_positions=positions)
    return CountCost(**kwargs).cost(ctx)[0]


def test_count_obstacles_either_side_cancel():
    # One at +10 degrees (left), one at -10 (right): |1 - 1|.
    assert count_with([10, -10]) == 0.0


def test_count_two_on_one_side_none_on_the_other():
    # +5 and +15 degrees, both inside the 20-degree cone on the left: |2 - 0|.
    assert count_with([5, 15]) == 2.0


def test_count_is_the_imbalance_between_sides():
    # Two left, one right: |2 - 1|.
    assert count_with([5, 15, -10]) == 1.0


@pytest.mark.parametrize("bearing", [25, -25, 90, 180])
def test_count_ignores_obstacles_outside_the_twenty_degree_cone(bearing):
    assert count_with([bearing]) == 0.0


def test_count_dead_ahead_obstacle_does_not_unbalance():
    # Bearing 0 lies on both sides' boundary in SPEC's intervals: it never makes an imbalance.
    assert count_with([0]) == 0.0


def test_count_cone_is_a_parameter():
    # 25 degrees lies inside a 30-degree cone.
    assert count_with([25], cone_rad=math.pi / 6) == 1.0


def test_count_max_distance_excludes_farther_obstacles():
    # Left obstacles at 1 m and 3 m: only the first is within 2 m.
    assert count_with([5, 15], distances=[1.0, 3.0], max_distance_m=2.0) == 1.0
    assert count_with([5, 15], distances=[1.0, 3.0]) == 2.0


def test_count_is_zero_without_obstacles():
    ctx = make_context()
    np.testing.assert_array_equal(CountCost().cost(ctx), np.zeros(len(ctx.candidates)))


@settings(max_examples=50, deadline=None)
@given(bearings=st.lists(st.floats(-170.0, 170.0), min_size=1, max_size=6))
def test_count_is_unchanged_by_mirroring_the_scene(bearings):
    # Swapping left and right leaves |left - right| unchanged; distances kept distinct so
    # obstacles never coincide.
    distances = [1.0 + 0.3 * i for i in range(len(bearings))]
    mirrored = [-b for b in bearings]
    assert count_with(bearings, distances) == count_with(mirrored, distances)


def test_goal_distance_closest_measure_takes_the_closest_approach():
    # Straight at 1 m/s passes through (1, 0) at t = 1 s and ends at (2, 0); goal at (1, 0).
    ctx = make_context(candidates=STRAIGHT, goal=(1.0, 0.0))
    assert GoalDistanceCost().cost(ctx)[0] == pytest.approx(0.0, abs=1e-9)
    assert GoalDistanceCost(measure="final").cost(ctx)[0] == pytest.approx(1.0, abs=1e-9)


def test_heading_cost_is_zero_once_the_rollout_reaches_the_goal():
    # The rollout ends at (2, 0) facing +x, 1 m past the goal at (1, 0): heading error pi
    # unless the arrival radius says the goal was reached on the way.
    ctx = make_context(candidates=STRAIGHT, goal=(1.0, 0.0))
    assert HeadingCost().cost(ctx)[0] == pytest.approx(math.pi, abs=1e-9)
    assert HeadingCost(arrival_radius_m=0.2).cost(ctx)[0] == 0.0


def test_heading_arrival_radius_does_not_apply_to_rollouts_that_miss_the_goal():
    # Goal 0.5 m to the side of the straight path: closest approach 0.5 m > 0.2 m.
    ctx = make_context(candidates=STRAIGHT, goal=(1.0, 0.5))
    expected = abs(math.atan2(0.5, 1.0 - 2.0))  # bearing from (2, 0) to (1, 0.5)
    assert HeadingCost(arrival_radius_m=0.2).cost(ctx)[0] == pytest.approx(expected, abs=1e-9)


def test_future_clearance_inflation_subtracts_sigmas_from_the_distance():
    # Obstacle 1.0 m ahead of a still robot, surface gap 0.75 m, sigma 0.1 m: inflated by 2
    # sigmas the gap is 0.55 m, cost exp(5 (0.375 - 0.55)).
    cov = np.broadcast_to(np.eye(2) * 0.01, (1, 20, 2, 2))
    ctx = make_context(candidates=STILL, obstacle_positions=[[1.0, 0.0]], covariance=cov)
    got = FutureClearanceCost(inflation_sigmas=2.0).cost(ctx)[0]
    assert got == pytest.approx(math.exp(5.0 * (0.375 - 0.55)), rel=1e-9)


def test_future_clearance_growth_subtracts_the_widened_radius():
    from navkit.testing import make_context

    # A robot standing at the origin; a walker (radius 0.15 m) predicted from (3, 0) at
    # 1 m/s towards it. Surface distance at t: 3 - t - 0.25, least at t = 2 s: 0.75 m.
    # With growth 0.5 the margin there is 1.0 m: f = -0.25 m. d_safe = 1.5 / 4 = 0.375 m.
    ctx = make_context(candidates=[[0.0, 0.0]], obstacle_positions=[[3.0, 0.0]], obstacle_velocities=[[-1.0, 0.0]])
    assert FutureClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (0.375 - 0.75)))
    assert FutureClearanceCost(growth=0.5).cost(ctx)[0] == pytest.approx(math.exp(5.0 * (0.375 + 0.25)))


def test_clearance_look_ahead_reads_only_the_near_rollout():
    from navkit.testing import make_context

    # Driving straight at 1 m/s toward an obstacle (radius 0.15 m) whose centre is now at
    # (1.5, 0): over the whole 2 s rollout the robot reaches x = 2 m, overlapping it
    # (it passes through the centre at t = 1.5 s: surface distance -0.25 m); within 0.5 s
    # it reaches x = 0.5 m, 1.0 - 0.25 = 0.75 m of surface distance. d_safe = 0.375 m, gain 5.
    ctx = make_context(candidates=[[1.0, 0.0]], obstacle_positions=[[1.5, 0.0]])
    near = ClearanceCost(look_ahead_s=0.5).cost(ctx)[0]
    assert near == pytest.approx(math.exp(5.0 * (0.375 - 0.75)))
    assert ClearanceCost().cost(ctx)[0] == pytest.approx(math.exp(5.0 * (0.375 + 0.25)))


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_clearance_look_ahead_must_be_positive(value):
    with pytest.raises(ValueError, match="look_ahead_s"):
        ClearanceCost(look_ahead_s=value)


def test_velocity_reads_the_mean_commanded_speed_of_a_changing_sequence():
    # Over 20 steps of 0.1 s: one candidate holds 1.0 m/s; one ramps 0.1, 0.2, ..., 1.5
    # (capped at 1.5 from step 15: mean (0.1 + ... + 1.5 + 5 x 1.5) / 20 = (12 + 7.5) / 20
    # = 0.975 m/s); one slows 1.0 -> 0 by 0.1 a step and stays (mean 5.5 / 20 = 0.275 m/s).
    h = 20
    hold = np.full(h, 1.0)
    ramp = np.minimum(0.1 * np.arange(1, h + 1), 1.5)
    slow = np.maximum(1.0 - 0.1 * np.arange(h), 0.0)
    controls = np.stack([np.column_stack([v, np.zeros(h)]) for v in (hold, ramp, slow)])
    context = make_context(controls=controls, state=RobotState(0.0, 0.0, 0.0, 1.0, 0.0))
    cost = VelocityCost().cost(context)
    np.testing.assert_allclose(cost, [1.5 - 1.0, 1.5 - 0.975, 1.5 - 0.275], rtol=0, atol=1e-12)
