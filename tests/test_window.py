"""The dynamic window (Fox et al. 1997; SPEC section 4): what one control period reaches."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.window import DynamicWindow

# Defaults: v in [0, 1.5] m/s, |omega| <= 1 rad/s, 1.5 m/s^2, 3 rad/s^2.
LIMITS = RobotLimits()
PERIOD = 0.1


def window_from(v: float, omega: float, limits: RobotLimits = LIMITS, period: float = PERIOD) -> DynamicWindow:
    return DynamicWindow.reachable(RobotState(0.0, 0.0, 0.0, v=v, omega=omega), limits, period)


# --- reachable -------------------------------------------------------------------------


def test_speed_window_spans_one_period_of_acceleration_either_side():
    w = window_from(1.0, 0.0)
    # 1.5 m/s^2 * 0.1 s = 0.15 m/s either side of 1.0.
    assert (w.v_low, w.v_high) == pytest.approx((0.85, 1.15), abs=1e-12)


def test_turn_rate_window_spans_one_period_of_angular_acceleration_either_side():
    w = window_from(1.0, 0.0)
    # 3 rad/s^2 * 0.1 s = 0.3 rad/s either side of 0.
    assert (w.omega_low, w.omega_high) == pytest.approx((-0.3, 0.3), abs=1e-12)


def test_speed_window_is_clipped_at_v_max():
    w = window_from(1.45, 0.0)
    # 1.45 - 0.15 = 1.3; 1.45 + 0.15 = 1.6 exceeds v_max = 1.5.
    assert (w.v_low, w.v_high) == pytest.approx((1.3, 1.5), abs=1e-12)


def test_speed_window_is_clipped_at_v_min_zero():
    w = window_from(0.1, 0.0)
    # 0.1 - 0.15 < 0 = v_min (no reversing); 0.1 + 0.15 = 0.25.
    assert (w.v_low, w.v_high) == pytest.approx((0.0, 0.25), abs=1e-12)


def test_speed_window_is_clipped_at_a_negative_v_min():
    limits = RobotLimits(v_min=-0.2)
    w = window_from(-0.1, 0.0, limits)
    # -0.1 - 0.15 = -0.25 is below v_min = -0.2; -0.1 + 0.15 = 0.05.
    assert (w.v_low, w.v_high) == pytest.approx((-0.2, 0.05), abs=1e-12)


def test_turn_rate_window_is_clipped_at_plus_omega_max():
    w = window_from(0.5, 0.9)
    # 0.9 - 0.3 = 0.6; 0.9 + 0.3 = 1.2 exceeds omega_max = 1.
    assert (w.omega_low, w.omega_high) == pytest.approx((0.6, 1.0), abs=1e-12)


def test_turn_rate_window_is_clipped_at_minus_omega_max():
    w = window_from(0.5, -0.8)
    # -0.8 - 0.3 = -1.1 is below -omega_max = -1; -0.8 + 0.3 = -0.5.
    assert (w.omega_low, w.omega_high) == pytest.approx((-1.0, -0.5), abs=1e-12)


def test_window_scales_with_the_control_period():
    w = window_from(1.0, 0.0, period=0.2)
    # 1.5 m/s^2 * 0.2 s = 0.3 m/s; 3 rad/s^2 * 0.2 s = 0.6 rad/s.
    assert (w.v_low, w.v_high, w.omega_low, w.omega_high) == pytest.approx((0.7, 1.3, -0.6, 0.6), abs=1e-12)


def test_speed_above_v_max_beyond_one_period_collapses_onto_v_max():
    w = window_from(2.0, 0.0)
    # [2.0 - 0.15, 2.0 + 0.15] = [1.85, 2.15] misses [0, 1.5] entirely: nearest bound is 1.5.
    assert (w.v_low, w.v_high) == (1.5, 1.5)


def test_speed_below_v_min_beyond_one_period_collapses_onto_v_min():
    w = window_from(-1.0, 0.0)
    # [-1.15, -0.85] misses [0, 1.5]: nearest bound is v_min = 0.
    assert (w.v_low, w.v_high) == (0.0, 0.0)


def test_turn_rate_beyond_omega_max_collapses_onto_the_bound():
    w = window_from(0.5, -1.5)
    # [-1.8, -1.2] misses [-1, 1]: nearest bound is -1.
    assert (w.omega_low, w.omega_high) == (-1.0, -1.0)


def test_speed_just_above_v_max_is_clipped_not_collapsed():
    w = window_from(1.6, 0.0)
    # 1.6 - 0.15 = 1.45 is still within the limits, so the window is [1.45, 1.5].
    assert (w.v_low, w.v_high) == pytest.approx((1.45, 1.5), abs=1e-12)


@pytest.mark.parametrize("period", [0.0, -0.1, float("nan")])
def test_non_positive_control_period_raises(period):
    with pytest.raises(ValueError):
        window_from(1.0, 0.0, period=period)


@settings(max_examples=150, deadline=None)
@given(
    v=st.floats(-5.0, 5.0),
    omega=st.floats(-5.0, 5.0),
    period=st.floats(0.01, 1.0),
    v_min=st.floats(-1.0, 0.0),
)
def test_window_always_lies_within_the_limits_and_is_non_empty(v, omega, period, v_min):
    limits = RobotLimits(v_min=v_min)
    w = window_from(v, omega, limits, period)
    assert limits.v_min <= w.v_low <= w.v_high <= limits.v_max
    assert -limits.omega_max <= w.omega_low <= w.omega_high <= limits.omega_max


@settings(max_examples=150, deadline=None)
@given(v=st.floats(0.0, 1.5), omega=st.floats(-1.0, 1.0), period=st.floats(0.01, 1.0))
def test_window_from_a_state_within_the_limits_contains_that_state_and_stays_within_one_period(v, omega, period):
    w = window_from(v, omega, period=period)
    # Keeping the current velocity needs no acceleration, so it is always reachable.
    assert w.contains(v, omega)
    # Nothing beyond one period's acceleration is reachable.
    assert w.v_low >= v - 1.5 * period - 1e-12 and w.v_high <= v + 1.5 * period + 1e-12
    assert w.omega_low >= omega - 3.0 * period - 1e-12 and w.omega_high <= omega + 3.0 * period + 1e-12


# --- sample ----------------------------------------------------------------------------


def test_sample_grid_has_every_combination_ordered_by_v_then_omega():
    w = DynamicWindow(0.85, 1.15, -0.3, 0.3)
    grid = w.sample(3, 3)
    # Three speeds (ends and midpoint) times three turn rates, v-major.
    expected = np.array(
        [
            [0.85, -0.3],
            [0.85, 0.0],
            [0.85, 0.3],
            [1.0, -0.3],
            [1.0, 0.0],
            [1.0, 0.3],
            [1.15, -0.3],
            [1.15, 0.0],
            [1.15, 0.3],
        ]
    )
    np.testing.assert_allclose(grid, expected, atol=1e-12)


def test_sample_grid_size_is_the_product_of_samples_per_axis():
    grid = DynamicWindow(0.0, 1.0, -1.0, 1.0).sample(11, 21)
    # A non-degenerate window gives 11 * 21 distinct pairs.
    assert grid.shape == (231, 2)


def test_sample_includes_the_window_corners():
    w = DynamicWindow(0.2, 0.7, -0.4, 0.1)
    grid = w.sample(4, 5)
    corners = {(0.2, -0.4), (0.2, 0.1), (0.7, -0.4), (0.7, 0.1)}
    present = {(round(a, 12), round(b, 12)) for a, b in grid.tolist()}
    assert corners <= present
    # And nothing outside the window.
    assert grid[:, 0].min() == 0.2 and grid[:, 0].max() == 0.7
    assert grid[:, 1].min() == -0.4 and grid[:, 1].max() == 0.1


def test_sample_removes_duplicates_of_a_collapsed_speed_axis():
    grid = DynamicWindow(1.5, 1.5, -0.3, 0.3).sample(5, 3)
    # Five identical speeds are one speed: 1 * 3 rows.
    np.testing.assert_allclose(grid, [[1.5, -0.3], [1.5, 0.0], [1.5, 0.3]], atol=1e-12)


def test_sample_removes_duplicates_of_a_collapsed_turn_rate_axis():
    grid = DynamicWindow(0.0, 0.2, -1.0, -1.0).sample(3, 7)
    # Seven identical turn rates are one: 3 * 1 rows.
    np.testing.assert_allclose(grid, [[0.0, -1.0], [0.1, -1.0], [0.2, -1.0]], atol=1e-12)


def test_sample_of_a_point_window_is_one_pair():
    grid = DynamicWindow(0.0, 0.0, 0.0, 0.0).sample(11, 21)
    assert grid.tolist() == [[0.0, 0.0]]


@pytest.mark.parametrize("counts", [(0, 3), (3, 0), (-1, 5)])
def test_sample_with_fewer_than_one_sample_per_axis_raises(counts):
    with pytest.raises(ValueError):
        DynamicWindow(0.0, 1.0, -1.0, 1.0).sample(*counts)


@settings(max_examples=100, deadline=None)
@given(
    v=st.floats(-3.0, 3.0),
    omega=st.floats(-3.0, 3.0),
    nv=st.integers(1, 12),
    nw=st.integers(1, 12),
)
def test_every_sample_lies_in_the_window_and_is_unique(v, omega, nv, nw):
    w = window_from(v, omega)
    grid = w.sample(nv, nw)
    # nv speeds; nw turn rates plus omega = 0 when the window holds it.
    assert grid.shape[0] <= nv * (nw + 1)
    assert all(w.contains(a, b, tolerance=0.0) for a, b in grid)
    assert len(np.unique(grid, axis=0)) == len(grid)


# --- brake -----------------------------------------------------------------------------


def test_brake_slows_down_at_the_deceleration_limit():
    v, _ = window_from(1.0, 0.0).brake()
    # One period of full deceleration: 1.0 - 1.5 * 0.1.
    assert v == pytest.approx(0.85, abs=1e-12)


def test_brake_reduces_the_turn_rate_as_fast_as_allowed():
    _, omega = window_from(1.0, 0.5).brake()
    # 0 is out of reach from 0.5 in one period; the nearest reachable is 0.5 - 3 * 0.1.
    assert omega == pytest.approx(0.2, abs=1e-12)


def test_brake_reduces_a_negative_turn_rate_towards_zero():
    _, omega = window_from(1.0, -0.8).brake()
    # -0.8 + 3 * 0.1 = -0.5 is the reachable turn rate nearest 0.
    assert omega == pytest.approx(-0.5, abs=1e-12)


def test_brake_stops_turning_when_zero_turn_rate_is_reachable():
    _, omega = window_from(1.0, 0.1).brake()
    # The window [-0.2, 0.4] contains 0.
    assert omega == 0.0


def test_brake_stops_when_rest_is_within_one_period():
    v, _ = window_from(0.1, 0.0).brake()
    # 0.1 m/s is less than one period's deceleration (0.15 m/s): the robot stops.
    assert v == 0.0


# --- contains --------------------------------------------------------------------------


def test_contains_accepts_interior_and_boundary_points():
    w = DynamicWindow(0.85, 1.15, -0.3, 0.3)
    assert w.contains(1.0, 0.0)
    assert w.contains(0.85, -0.3)
    assert w.contains(1.15, 0.3)


@pytest.mark.parametrize("v, omega", [(0.8, 0.0), (1.2, 0.0), (1.0, -0.31), (1.0, 0.31)])
def test_contains_rejects_points_outside_either_axis(v, omega):
    assert not DynamicWindow(0.85, 1.15, -0.3, 0.3).contains(v, omega)


def test_contains_tolerance_admits_points_just_outside():
    w = DynamicWindow(0.85, 1.15, -0.3, 0.3)
    # 1e-6 beyond the top speed: outside with the default 1e-9, inside with 1e-5.
    assert not w.contains(1.15 + 1e-6, 0.0)
    assert w.contains(1.15 + 1e-6, 0.0, tolerance=1e-5)


# --- what the grid always contains -------------------------------------------------------


def test_one_sample_per_axis_takes_the_middle_of_the_window():
    # Window [0.85, 1.15] x [-0.3, 0.3]: middle (1.0, 0.0), not the lower edge (0.85, -0.3).
    grid = DynamicWindow(0.85, 1.15, -0.3, 0.3).sample(1, 1)
    np.testing.assert_allclose(grid, [[1.0, 0.0]])


def test_an_even_turn_rate_count_still_offers_driving_straight():
    # linspace(-0.3, 0.3, 10) misses 0; the grid adds it.
    grid = DynamicWindow(0.85, 1.15, -0.3, 0.3).sample(3, 10)
    assert np.any(grid[:, 1] == 0.0)
    assert len(np.unique(grid[:, 1])) == 11


def test_turning_straight_is_not_added_when_the_window_excludes_it():
    # A robot turning at 0.9 rad/s with 3 rad/s^2 reaches only [0.6, 1.0] in 0.1 s.
    grid = DynamicWindow(0.85, 1.15, 0.6, 1.0).sample(3, 5)
    assert grid[:, 1].min() == pytest.approx(0.6)


def test_the_current_velocity_is_always_a_candidate():
    # With 2 samples per axis the grid is the window's corners; the current (0.93, 0.07) is added.
    grid = DynamicWindow(0.85, 1.15, -0.3, 0.3).sample(2, 2, current=(0.93, 0.07))
    assert any(np.allclose(row, [0.93, 0.07]) for row in grid)


def test_brake_of_a_reversing_robot_slows_towards_standstill():
    # Reversing at -0.3 m/s with v_min = -0.5: the window is [-0.45, -0.15]; braking is -0.15.
    limits = RobotLimits(v_min=-0.5)
    w = DynamicWindow.reachable(RobotState(0.0, 0.0, 0.0, v=-0.3), limits, 0.1)
    assert w.brake()[0] == pytest.approx(-0.15)


def test_brake_at_rest_with_reverse_allowed_stays_at_rest():
    # At rest the window is [-0.15, 0.15]; braking must not start reversing.
    w = DynamicWindow.reachable(RobotState(0.0, 0.0, 0.0), RobotLimits(v_min=-0.5), 0.1)
    assert w.brake() == (0.0, 0.0)


# --- the whole box (Hahn 2025's Eq. 4 as printed) ------------------------------------------


def test_whole_box_is_the_limits_whatever_the_state():
    from navkit.plugin.robot import RobotLimits, RobotState
    from navkit.plugin.window import DynamicWindow

    limits = RobotLimits()
    box = DynamicWindow.whole_box(limits)
    assert (box.v_low, box.v_high, box.omega_low, box.omega_high) == (0.0, 1.5, -1.0, 1.0)
    # From rest the reachable window is only [0, 0.15] m/s x [-0.3, 0.3] rad/s.
    reach = DynamicWindow.reachable(RobotState(0.0, 0.0, 0.0), limits, 0.1)
    assert (reach.v_high, reach.omega_high) == pytest.approx((0.15, 0.3))


def test_a_planner_on_the_whole_box_reaches_full_speed_at_once(registry):
    import tomllib

    import navkit
    from navkit.assembly.composition import composition_from_table, resolve_composition_source

    # Conventional (heading + velocity + clearance), no obstacle, goal straight ahead: the
    # best command is full speed straight on. With bounds = "limits" it is available from
    # rest; with the acceleration window the robot gets 0.15 m/s in the first tick.
    table = tomllib.loads(resolve_composition_source("conventional").read_text())
    table["trajectories"]["bounds"] = "limits"
    planner = navkit.LocalPlanner(composition_from_table(table, registry), registry, navkit.RobotLimits(), 0.1)
    at_rest = navkit.RobotState(0.0, 0.0, 0.0)
    assert planner.plan(at_rest, (10.0, 0.0), navkit.observations([], 0.15, time_s=0.0)).command == (1.5, 0.0)
    stepwise = navkit.build_local_planner("conventional", registry=registry)
    assert stepwise.plan(at_rest, (10.0, 0.0), navkit.observations([], 0.15, time_s=0.0)).command == pytest.approx(
        (0.15, 0.0)
    )


def test_a_window_that_stays_put_is_sampled_once_and_shared_read_only():
    window = DynamicWindow(0.0, 1.0, -1.0, 1.0)
    first = window.sample(3, 3, (0.5, 0.25))
    again = DynamicWindow(0.0, 1.0, -1.0, 1.0).sample(3, 3, (0.5, 0.25))
    assert again is first and not first.flags.writeable
    # v: 0, 0.5, 1; omega: -1, 0, 0.25, 1 (the current 0.25 added)
    assert first.tolist() == [[v, w] for v in (0.0, 0.5, 1.0) for w in (-1.0, 0.0, 0.25, 1.0)]
    moved = window.sample(3, 3, (0.5, 0.5))
    assert moved is not first and [0.0, 0.5] in moved.tolist()
