"""Built-in constraints: ``collision`` (current positions, conventional DWA) and
``predicted_collision`` (time-aligned predicted positions, SPEC section 4 / Eq. 5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navkit.testing import make_context
from navkit_builtins.constraints import CollisionConstraint, PredictedCollisionConstraint

# Robot radius 0.1 m (Table 1) + obstacle radius 0.15 m: contact at a centre distance of 0.25 m.
CONTACT = 0.25
STILL = [[0.0, 0.0]]  # a candidate that stays at the origin
STRAIGHT = [[1.0, 0.0]]  # 1 m/s along +x: at x = t, for t = 0.1 .. 2.0 s

BOTH = [CollisionConstraint, PredictedCollisionConstraint]


# --- current vs predicted --------------------------------------------------------------


def test_collision_rejects_a_rollout_through_the_current_position_of_a_receding_obstacle():
    # The obstacle sits at (2, 0) now but moves away at 1.5 m/s; the robot reaches x = 2 at t = 2.
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[2.0, 0.0]], obstacle_velocities=[[1.5, 0.0]])
    assert CollisionConstraint().evaluate(ctx).admissible.tolist() == [False]


def test_predicted_collision_admits_a_rollout_behind_a_receding_obstacle():
    # Time-aligned gap: (2 + 1.5 t) - t = 2 + 0.5 t >= 2 m, never below contact.
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[2.0, 0.0]], obstacle_velocities=[[1.5, 0.0]])
    assert PredictedCollisionConstraint().evaluate(ctx).admissible.tolist() == [True]


def test_collision_admits_a_rollout_that_an_obstacle_will_cross():
    # Obstacle now at (2, 2): the straight rollout stays >= 2 m from that point.
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[2.0, 2.0]], obstacle_velocities=[[0.0, -1.0]])
    assert CollisionConstraint().evaluate(ctx).admissible.tolist() == [True]


def test_predicted_collision_rejects_a_rollout_that_meets_the_obstacle_where_it_will_be():
    # Obstacle at (2, 2 - t), robot at (t, 0): both at (2, 0) at t = 2 s.
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[2.0, 2.0]], obstacle_velocities=[[0.0, -1.0]])
    assert PredictedCollisionConstraint().evaluate(ctx).admissible.tolist() == [False]


def test_predicted_collision_is_time_aligned_not_against_the_whole_predicted_track():
    # Obstacle ahead at (1, 0) moving +x at 1 m/s, same as the robot: the gap stays 1 m
    # at every instant, although the robot passes through points the obstacle occupied earlier.
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[1.0, 0.0]], obstacle_velocities=[[1.0, 0.0]])
    assert PredictedCollisionConstraint().evaluate(ctx).admissible.tolist() == [True]


# --- contact threshold ------------------------------------------------------------------


@pytest.mark.parametrize("constraint", BOTH)
def test_admissible_just_beyond_contact(constraint):
    # Centre distance 0.25 + 1e-6 m > 0.1 + 0.15 m.
    ctx = make_context(candidates=STILL, obstacle_positions=[[CONTACT + 1e-6, 0.0]])
    assert constraint().evaluate(ctx).admissible.tolist() == [True]


@pytest.mark.parametrize("constraint", BOTH)
def test_rejected_just_inside_contact(constraint):
    # Centre distance 0.25 - 1e-6 m < 0.1 + 0.15 m: the discs overlap.
    ctx = make_context(candidates=STILL, obstacle_positions=[[CONTACT - 1e-6, 0.0]])
    assert constraint().evaluate(ctx).admissible.tolist() == [False]


@pytest.mark.parametrize("constraint", BOTH)
def test_contact_threshold_uses_each_obstacle_radius(constraint):
    # Obstacle of radius 0.4 m at 0.45 m: contact at 0.1 + 0.4 = 0.5 m, so this overlaps,
    # though it would be clear of a 0.15 m obstacle.
    ctx = make_context(candidates=STILL, obstacle_positions=[[0.45, 0.0]], obstacle_radii=0.4)
    assert constraint().evaluate(ctx).admissible.tolist() == [False]


def test_passing_obstacle_just_clear_of_the_swept_path_is_admissible():
    # Obstacle at (1, 0.26): the straight rollout passes at 0.26 m > 0.25 m.
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[1.0, 0.26]])
    assert CollisionConstraint().evaluate(ctx).admissible.tolist() == [True]


def test_passing_obstacle_just_inside_the_swept_path_is_rejected():
    # Obstacle at (1, 0.24): the rollout at x = 1 passes at 0.24 m < 0.25 m.
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[1.0, 0.24]])
    assert CollisionConstraint().evaluate(ctx).admissible.tolist() == [False]


@settings(max_examples=60, deadline=None)
@given(distance=st.floats(0.01, 3.0), bearing=st.floats(-math.pi, math.pi))
def test_a_still_robot_is_admissible_exactly_when_the_centre_distance_exceeds_contact(distance, bearing):
    ctx = make_context(
        candidates=STILL, obstacle_positions=[[distance * math.cos(bearing), distance * math.sin(bearing)]]
    )
    centre = math.hypot(distance * math.cos(bearing), distance * math.sin(bearing))
    if abs(centre - CONTACT) < 1e-9:
        return  # too close to call in floating point
    assert CollisionConstraint().evaluate(ctx).admissible[0] == (centre > CONTACT)


# --- violation time and obstacle --------------------------------------------------------


def obstacles_in_the_way():
    # Obstacle 7 at (1, 0.24): inside contact where (x - 1)^2 + 0.24^2 <= 0.25^2, |x - 1| <= 0.07,
    # first at the step x = 1.0 (t = 1.0 s; x = 0.9 is 0.1 m off). Obstacle 3 at (1.5, 0):
    # inside contact for |x - 1.5| <= 0.25, first at x = 1.3 (t = 1.3 s).
    return make_context(candidates=STRAIGHT + STILL, obstacle_positions=[[1.5, 0.0], [1.0, 0.24]], obstacle_ids=[3, 7])


@pytest.mark.parametrize("constraint", BOTH)
def test_violation_time_is_the_first_rollout_instant_in_contact(constraint):
    result = constraint().evaluate(obstacles_in_the_way())
    # t = 1.0 s for the moving candidate (see above).
    assert result.violation_time_s[0] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("constraint", BOTH)
def test_obstacle_id_names_the_obstacle_touched_first(constraint):
    result = constraint().evaluate(obstacles_in_the_way())
    # Obstacle 7 is touched at t = 1.0 s, before obstacle 3 at t = 1.3 s.
    assert result.obstacle_id[0] == 7


@pytest.mark.parametrize("constraint", BOTH)
def test_admissible_candidate_has_no_violation_time_and_no_obstacle(constraint):
    result = constraint().evaluate(obstacles_in_the_way())
    # The still candidate at the origin is 1.02 m and 1.5 m from the two obstacles.
    assert result.admissible[1]
    assert math.isnan(result.violation_time_s[1])
    assert result.obstacle_id[1] == -1


def test_predicted_violation_time_is_when_the_paths_meet():
    # Obstacle at (2, 2 - t) of radius 0.15, robot at (t, 0): the centre distance at t is
    # sqrt((2 - t)^2 + (2 - t)^2) = sqrt(2) (2 - t) <= 0.25 once t >= 2 - 0.25 / sqrt(2) = 1.823,
    # i.e. first at the step t = 1.9 s.
    ctx = make_context(
        candidates=STRAIGHT, obstacle_positions=[[2.0, 2.0]], obstacle_velocities=[[0.0, -1.0]], obstacle_ids=[42]
    )
    result = PredictedCollisionConstraint().evaluate(ctx)
    assert result.violation_time_s[0] == pytest.approx(1.9, abs=1e-12)
    assert result.obstacle_id[0] == 42


# --- margin -----------------------------------------------------------------------------


@pytest.mark.parametrize("constraint", BOTH)
def test_margin_rejects_a_candidate_that_clears_contact_by_less_than_the_margin(constraint):
    # Surface gap 0.28 - 0.25 = 0.03 m: admissible at margin 0, rejected at margin 0.05 m.
    ctx = make_context(candidates=STILL, obstacle_positions=[[0.28, 0.0]])
    assert constraint().evaluate(ctx).admissible.tolist() == [True]
    assert constraint(margin_m=0.05).evaluate(ctx).admissible.tolist() == [False]


@pytest.mark.parametrize("constraint", BOTH)
def test_margin_admits_a_candidate_that_clears_contact_by_more_than_the_margin(constraint):
    # Surface gap 0.32 - 0.25 = 0.07 m > 0.05 m.
    ctx = make_context(candidates=STILL, obstacle_positions=[[0.32, 0.0]])
    assert constraint(margin_m=0.05).evaluate(ctx).admissible.tolist() == [True]


@pytest.mark.parametrize("constraint", BOTH)
@pytest.mark.parametrize("margin", [-0.01, float("nan"), float("inf")])
def test_invalid_margin_raises(constraint, margin):
    with pytest.raises(ValueError):
        constraint(margin_m=margin)


# --- no obstacles -----------------------------------------------------------------------


@pytest.mark.parametrize("constraint", BOTH)
def test_no_obstacles_makes_every_candidate_admissible(constraint):
    ctx = make_context()  # the default 11 x 21 grid, no obstacles
    result = constraint().evaluate(ctx)
    k = len(ctx.candidates)
    assert result.admissible.shape == (k,) and result.admissible.all()
    assert np.isnan(result.violation_time_s).all()
    assert (result.obstacle_id == -1).all()


# --- contacts between rollout samples ----------------------------------------------------

FAST = [[1.5, 0.0]]  # 1.5 m/s along +x: 0.15 m per 0.1 s step


def crossing_between_samples():
    # Obstacle 0.22 m off the robot's line closing head-on at 1.05 m/s: relative speed
    # 2.55 m/s, 0.255 m per step. Started at x0 = 1.4025 m its relative x is +0.1275 m at
    # t = 0.5 s and -0.1275 m at t = 0.6 s: centre distance hypot(0.1275, 0.22) = 0.2543 m
    # > 0.25 m at both samples, but 0.22 m < 0.25 m at t = 0.55 s.
    return make_context(candidates=FAST, obstacle_positions=[[1.4025, 0.22]], obstacle_velocities=[[-1.05, 0.0]])


def test_predicted_collision_catches_a_contact_between_two_samples():
    result = PredictedCollisionConstraint().evaluate(crossing_between_samples())
    assert not result.admissible[0]
    # The contact lies in the step from 0.5 s to 0.6 s, reported by its end.
    assert result.violation_time_s[0] == pytest.approx(0.6, abs=1e-9)


def test_predicted_collision_on_samples_only_misses_it():
    result = PredictedCollisionConstraint(between_steps=False).evaluate(crossing_between_samples())
    assert result.admissible[0]


def test_collision_catches_a_still_obstacle_grazed_between_two_samples():
    # Obstacle at (0.525, 0.249): samples at x = 0.45 and 0.60 are hypot(0.075, 0.249) =
    # 0.260 m away, but the path passes 0.249 m < 0.25 m from it at x = 0.525.
    ctx = make_context(candidates=FAST, obstacle_positions=[[0.525, 0.249]])
    assert not CollisionConstraint().evaluate(ctx).admissible[0]
    assert CollisionConstraint(between_steps=False).evaluate(ctx).admissible[0]


# --- inflating predicted obstacles by their uncertainty ------------------------------------


def uncertain_obstacle_beside_the_path(sigma):
    # Still obstacle at (1.0, 0.4): the straight 1 m/s rollout passes 0.4 m from its centre,
    # 0.15 m from its surface; its predicted position has standard deviation sigma each way.
    h = 20
    cov = np.broadcast_to(np.eye(2) * sigma**2, (1, h, 2, 2))
    return make_context(candidates=STRAIGHT, obstacle_positions=[[1.0, 0.4]], covariance=cov)


def test_inflation_by_two_sigmas_rejects_a_pass_inside_the_uncertainty():
    ctx = uncertain_obstacle_beside_the_path(0.1)
    # 0.15 m of surface gap is less than 2 x 0.1 m of inflation.
    assert PredictedCollisionConstraint().evaluate(ctx).admissible[0]
    assert not PredictedCollisionConstraint(inflation_sigmas=2.0).evaluate(ctx).admissible[0]


def test_inflation_by_one_sigma_admits_a_pass_outside_it():
    # 0.15 m of surface gap exceeds 1 x 0.1 m.
    assert (
        PredictedCollisionConstraint(inflation_sigmas=1.0)
        .evaluate(uncertain_obstacle_beside_the_path(0.1))
        .admissible[0]
    )


def test_inflation_uses_the_covariances_worst_direction():
    # Variances 0.01 and 0.0001 m^2 with no correlation: the worst direction has sigma 0.1 m.
    h = 20
    cov = np.broadcast_to(np.diag([0.0001, 0.01]), (1, h, 2, 2))
    ctx = make_context(candidates=STRAIGHT, obstacle_positions=[[1.0, 0.4]], covariance=cov)
    np.testing.assert_allclose(ctx.predicted_sigma, 0.1, rtol=1e-12)


# --- a margin that grows with look-ahead time (growth, growth_max_m) ----------------------


def approaching_walker(start_x: float = 2.0):
    """A robot standing at the origin (its one candidate is (0, 0)) and a walker of radius
    0.15 m predicted to come straight at it at 1 m/s from (start_x, 0)."""
    from navkit.testing import make_context

    return make_context(candidates=[[0.0, 0.0]], obstacle_positions=[[start_x, 0.0]], obstacle_velocities=[[-1.0, 0.0]])


def test_growth_rejects_sooner_by_the_widened_radius():
    # Surface distance at t: 2 - t - 0.25 = 1.75 - t. Without growth it reaches 0 at
    # t = 1.75 s: first rollout step 1.8 s. With growth 0.5 (of 1 m/s) the margin is 0.5 t:
    # 1.75 - 1.5 t <= 0 from t = 1.167 s: first step 1.2 s.
    ctx = approaching_walker()
    assert PredictedCollisionConstraint().evaluate(ctx).violation_time_s[0] == pytest.approx(1.8)
    assert PredictedCollisionConstraint(growth=0.5).evaluate(ctx).violation_time_s[0] == pytest.approx(1.2)


def test_growth_is_capped_by_growth_max_m():
    # Margin min(0.5 t, 0.2): 0.2 from t = 0.4 s, so 1.75 - t - 0.2 <= 0 from t = 1.55 s.
    ctx = approaching_walker()
    assert PredictedCollisionConstraint(growth=0.5, growth_max_m=0.2).evaluate(ctx).violation_time_s[
        0
    ] == pytest.approx(1.6)


def test_growth_gives_a_still_obstacle_no_margin():
    from navkit.testing import make_context

    # 0.05 m of surface clearance to an obstacle that stays put: admissible at any growth.
    ctx = make_context(candidates=[[0.0, 0.0]], obstacle_positions=[[0.3, 0.0]])
    assert PredictedCollisionConstraint(growth=1.0).evaluate(ctx).admissible[0]


@pytest.mark.parametrize(
    ("key", "value"), [("growth", -0.1), ("growth", math.inf), ("growth_max_m", -1.0), ("growth_max_m", math.nan)]
)
def test_invalid_growth_raises(key, value):
    with pytest.raises(ValueError, match=key):
        PredictedCollisionConstraint(**{key: value})
