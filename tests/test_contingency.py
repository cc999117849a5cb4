"""Contingency manoeuvres and where moving obstacles may be (navkit.plugin.contingency): the
manoeuvre library's control rows, branching a candidate into a manoeuvre, the closest
approach during a rollout step, the expected and reachable sets of ObstacleSets, and the
verdicts of judge / ManoeuvrePolicy and contact_risk on situations worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navkit.plugin.contingency import (
    MANOEUVRES,
    REST_BELOW_M_S,
    ManoeuvrePolicy,
    ObstacleSets,
    branch_step,
    branched_controls,
    contact_risk,
    judge,
    manoeuvre_controls,
    manoeuvres_from,
    rest_index,
    swept_surface_distance,
)
from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.rollout import rollout_time_axis
from navkit.plugin.window import DynamicWindow
from navkit.testing import make_context

LIMITS = RobotLimits()  # v in [0, 1.5] m/s, |omega| <= 1 rad/s, 1.5 m/s^2, 3 rad/s^2, radius 0.1 m
AXIS = rollout_time_axis(2.0, 0.1)  # 0.1, 0.2, ..., 2.0 s: H = 20
H = AXIS.shape[0]
DRIVEN = tuple(n for n in MANOEUVRES if n != "hold")
# Robot radius 0.1 m + make_context's default obstacle radius 0.15 m.
CONTACT = 0.25

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def rows_of(
    name: str,
    start: tuple[float, float],
    elapsed: np.ndarray,
    limits: RobotLimits = LIMITS,
    turn_s: float = 0.5,
) -> np.ndarray:
    """(H', 2) the rows of one manoeuvre from one start velocity."""
    return manoeuvre_controls((name,), np.array([start], dtype=float), elapsed, limits, turn_s)[0, 0]


# --- manoeuvre_controls and the library ----------------------------------------------------


def test_brake_reaches_rest_at_the_deceleration_limit():
    v = rows_of("brake", (1.5, 0.5), AXIS)[:, 0]
    # v(t) = 1.5 - 1.5 t until it reaches 0 at t = 1.5 / 1.5 = 1.0 s, then 0.
    expected = np.maximum(1.5 - 1.5 * AXIS, 0.0)
    np.testing.assert_allclose(v, expected, atol=1e-12)
    assert v[8] == pytest.approx(0.15, abs=1e-12)  # t = 0.9 s: 1.5 - 1.35, still moving
    assert v[9] == 0.0 and np.all(v[9:] == 0.0)  # t = 1.0 s on: exactly at rest


def test_brake_stops_turning_at_one_sixth_of_a_second():
    # A fine axis of 1/60 s steps puts t = 1/6 s on row 9.
    elapsed = np.arange(1, 121) / 60.0
    omega = rows_of("brake", (1.5, 0.5), elapsed)[:, 1]
    # omega(t) = 0.5 - 3 t, reaching 0 at t = 0.5 / 3 = 1/6 s.
    assert omega[8] == pytest.approx(0.5 - 3.0 * 9 / 60, abs=1e-12)  # t = 0.15 s: 0.05 rad/s
    assert omega[9] == pytest.approx(0.0, abs=1e-12)
    assert np.all(omega[10:] == 0.0)


def test_brake_turn_rate_on_the_default_axis_is_zero_from_the_second_row():
    omega = rows_of("brake", (1.5, 0.5), AXIS)[:, 1]
    # t = 0.1 s: 0.5 - 0.3 = 0.2; t = 0.2 s is past 1/6 s: 0.
    assert omega[0] == pytest.approx(0.2, abs=1e-12)
    assert np.all(omega[1:] == 0.0)


def test_accelerate_reaches_v_max_at_0_8_s():
    v = rows_of("accelerate", (0.3, 0.0), AXIS)[:, 0]
    # v(t) = 0.3 + 1.5 t, reaching 1.5 at t = 1.2 / 1.5 = 0.8 s (row 7).
    np.testing.assert_allclose(v, np.minimum(0.3 + 1.5 * AXIS, 1.5), atol=1e-12)
    assert v[6] == pytest.approx(1.35, abs=1e-12)
    assert np.all(np.abs(v[7:] - 1.5) < 1e-12)


def test_turn_left_then_go_slows_for_turn_s_then_speeds_up_to_v_max():
    v = rows_of("turn_left_then_go", (1.0, 0.0), AXIS, turn_s=0.5)[:, 0]
    # Turn phase, t <= 0.5 s: 1.0 - 1.5 t, 0.15 per 0.1 s, to 0.25 at 0.5 s.
    # Go phase: 0.25 + 1.5 (t - 0.5), reaching 1.5 at t - 0.5 = 1.25 / 1.5, t = 4/3 s.
    expected = [0.85, 0.70, 0.55, 0.40, 0.25, 0.40, 0.55, 0.70, 0.85, 1.00, 1.15, 1.30, 1.45] + [1.5] * 7
    np.testing.assert_allclose(v, expected, atol=1e-12)


def test_turn_left_then_go_turns_at_omega_max_for_turn_s_then_straightens():
    omega = rows_of("turn_left_then_go", (1.0, 0.0), AXIS, turn_s=0.5)[:, 1]
    # Turn phase: 3 t up to omega_max 1 (from 1/3 s on) until 0.5 s.
    # Go phase: 1 - 3 (t - 0.5), reaching 0 at t = 0.5 + 1/3 s.
    expected = [0.3, 0.6, 0.9, 1.0, 1.0, 0.7, 0.4, 0.1] + [0.0] * 12
    np.testing.assert_allclose(omega, expected, atol=1e-12)


def test_turn_right_then_go_mirrors_the_left_turn():
    left = rows_of("turn_left_then_go", (1.0, 0.0), AXIS)
    right = rows_of("turn_right_then_go", (1.0, 0.0), AXIS)
    # Same speeds, opposite turn rates: e.g. t = 0.4 s: v 0.4, omega -1.
    np.testing.assert_allclose(right[:, 0], left[:, 0], atol=1e-12)
    np.testing.assert_allclose(right[:, 1], -left[:, 1], atol=1e-12)
    assert tuple(right[3]) == pytest.approx((0.4, -1.0), abs=1e-12)


def test_brake_left_ends_turning_in_place_at_omega_max():
    rows = rows_of("brake_left", (1.0, -0.5), AXIS)
    # v: 1 / 1.5 = 2/3 s to rest; omega: -0.5 -> +1 takes 1.5 / 3 = 0.5 s.
    assert tuple(rows[-1]) == pytest.approx((0.0, 1.0), abs=1e-12)
    assert np.all(rows[6:, 0] == 0.0)  # at rest from t = 0.7 s (> 2/3 s)
    assert rows[4, 1] == pytest.approx(1.0, abs=1e-12)  # omega_max from t = 0.5 s
    assert rows[3, 1] == pytest.approx(-0.5 + 3.0 * 0.4, abs=1e-12)  # 0.7 rad/s at 0.4 s


def test_brake_right_ends_turning_in_place_at_minus_omega_max():
    rows = rows_of("brake_right", (1.0, 0.5), AXIS)
    assert tuple(rows[-1]) == pytest.approx((0.0, -1.0), abs=1e-12)


def test_accelerate_left_reaches_full_speed_and_full_left_turn():
    rows = rows_of("accelerate_left", (0.0, 0.0), AXIS)
    # v: 1.5 / 1.5 = 1 s; omega: 1 / 3 s.
    assert tuple(rows[9]) == pytest.approx((1.5, 1.0), abs=1e-12)
    assert tuple(rows[0]) == pytest.approx((0.15, 0.3), abs=1e-12)


def test_brake_with_a_positive_v_min_rests_at_v_min():
    limits = RobotLimits(v_min=0.2)
    v = rows_of("brake", (1.0, 0.0), AXIS, limits=limits)[:, 0]
    # Rest is max(v_min, 0) = 0.2, reached after 0.8 / 1.5 s = 0.533 s.
    np.testing.assert_allclose(v, np.maximum(1.0 - 1.5 * AXIS, 0.2), atol=1e-12)


@st.composite
def manoeuvre_cases(draw: st.DrawFn) -> tuple[RobotLimits, tuple[float, float], np.ndarray, float]:
    """Random limits, a start velocity within them, an increasing elapsed axis and a turn_s."""
    v_max = draw(st.floats(0.2, 3.0))
    v_min = draw(st.floats(-v_max, v_max))
    omega_max = draw(st.floats(0.2, 3.0))
    limits = RobotLimits(
        v_min=v_min,
        v_max=v_max,
        omega_max=omega_max,
        linear_acceleration=draw(st.floats(0.2, 5.0)),
        angular_acceleration=draw(st.floats(0.2, 8.0)),
    )
    start = (draw(st.floats(v_min, v_max)), draw(st.floats(-omega_max, omega_max)))
    steps = draw(st.lists(st.floats(0.01, 0.4), min_size=1, max_size=30))
    return limits, start, np.cumsum(steps), draw(st.floats(0.02, 2.0))


@SETTINGS
@given(case=manoeuvre_cases())
def test_manoeuvre_rows_change_by_at_most_the_acceleration_limits(case):
    limits, start, elapsed, turn_s = case
    rows = manoeuvre_controls(DRIVEN, np.array([start]), elapsed, limits, turn_s)[0]  # (C, H', 2)
    dt = np.diff(np.concatenate([[0.0], elapsed]))  # the first row from the start velocity
    previous = np.concatenate([np.broadcast_to(np.array(start), (len(DRIVEN), 1, 2)), rows[:, :-1]], axis=1)
    change = np.abs(rows - previous)
    assert np.all(change[..., 0] <= limits.linear_acceleration * dt + 1e-9)
    assert np.all(change[..., 1] <= limits.angular_acceleration * dt + 1e-9)


@SETTINGS
@given(case=manoeuvre_cases())
def test_manoeuvre_rows_stay_within_the_speed_and_turn_rate_bounds(case):
    limits, start, elapsed, turn_s = case
    rows = manoeuvre_controls(DRIVEN, np.array([start]), elapsed, limits, turn_s)[0]
    assert not np.isnan(rows).any()
    rest = max(limits.v_min, 0.0)
    # From a start below rest (reversing, v_min < 0) the speed rises towards rest, never below the start.
    low = min(start[0], rest)
    assert np.all(rows[..., 0] >= low - 1e-9) and np.all(rows[..., 0] <= limits.v_max + 1e-9)
    assert np.all(np.abs(rows[..., 1]) <= limits.omega_max + 1e-9)


# --- branched_controls ---------------------------------------------------------------------


def _candidate() -> np.ndarray:
    """(1, 20, 2): v = 0.5 + 0.1 j on row j (capped at 1.5), omega 0.2 throughout."""
    v = np.minimum(0.5 + 0.1 * np.arange(H), 1.5)
    return np.stack([v, np.full(H, 0.2)], axis=-1)[None]


def test_branched_rows_before_the_branch_are_the_candidates_own():
    controls = _candidate()
    out = branched_controls(controls, AXIS, 3, MANOEUVRES, LIMITS, 0.5)  # (1, C, H, 2)
    for c in range(len(MANOEUVRES)):
        np.testing.assert_array_equal(out[0, c, :3], controls[0, :3])


def test_branched_hold_keeps_every_row_of_the_candidate():
    controls = _candidate()
    out = branched_controls(controls, AXIS, 3, MANOEUVRES, LIMITS, 0.5)
    np.testing.assert_array_equal(out[0, MANOEUVRES.index("hold")], controls[0])


def test_branched_brake_starts_from_the_velocity_of_the_last_candidate_row():
    controls = _candidate()
    out = branched_controls(controls, AXIS, 3, ("brake", "accelerate_right"), LIMITS, 0.5)
    brake, right = out[0, 0], out[0, 1]
    # Row 2 (the last of the candidate's): (0.7, 0.2). Braking from it, row 2 + j is 0.1 j s later:
    # v = 0.7 - 0.15 j (rest after 0.7 / 1.5 = 0.467 s: row 7), omega = max(0.2 - 0.3 j, 0).
    j = np.arange(1, H - 2)
    np.testing.assert_allclose(brake[3:, 0], np.maximum(0.7 - 0.15 * j, 0.0), atol=1e-12)
    np.testing.assert_allclose(brake[3:, 1], np.maximum(0.2 - 0.3 * j, 0.0), atol=1e-12)
    # accelerate_right from (0.7, 0.2): v = 0.7 + 0.15 j to 1.5, omega = 0.2 - 0.3 j down to -1.
    np.testing.assert_allclose(right[3:, 0], np.minimum(0.7 + 0.15 * j, 1.5), atol=1e-12)
    np.testing.assert_allclose(right[3:, 1], np.maximum(0.2 - 0.3 * j, -1.0), atol=1e-12)


def test_branched_on_the_last_step_is_the_candidate_itself():
    controls = _candidate()
    out = branched_controls(controls, AXIS, H, ("brake",), LIMITS, 0.5)
    # Nothing is left to branch: every row is the candidate's.
    np.testing.assert_array_equal(out[0, 0], controls[0])


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), branch=st.integers(1, H - 1))
def test_branched_manoeuvres_change_within_the_acceleration_limits_from_the_branch(seed, branch):
    rng = np.random.default_rng(seed)
    controls = np.stack([rng.uniform(0.0, 1.5, (4, H)), rng.uniform(-1.0, 1.0, (4, H))], axis=-1)
    out = branched_controls(controls, AXIS, branch, DRIVEN, LIMITS, 0.5)  # (4, C, H, 2)
    after = out[:, :, branch - 1 :]  # the candidate's last row, then the manoeuvre's
    change = np.abs(np.diff(after, axis=2))
    dt = np.diff(AXIS[branch - 1 :])
    assert np.all(change[..., 0] <= 1.5 * dt + 1e-9)
    assert np.all(change[..., 1] <= 3.0 * dt + 1e-9)


# --- manoeuvres_from -----------------------------------------------------------------------


def test_manoeuvres_from_a_short_period_brakes_by_what_that_period_allows():
    state = RobotState(0.0, 0.0, 0.0, v=1.0, omega=0.5)
    rows = manoeuvres_from(state, ("brake",), AXIS, 0.05, LIMITS, 0.5)[0]
    # The first row is reached 0.05 s after now: v = 1 - 1.5 * 0.05 = 0.925, omega = 0.5 - 3 * 0.05 = 0.35;
    # then each row 0.1 s later: 0.775, 0.625, ...
    assert tuple(rows[0]) == pytest.approx((0.925, 0.35), abs=1e-12)
    assert tuple(rows[1]) == pytest.approx((0.775, 0.05), abs=1e-12)
    window = DynamicWindow.reachable(state, LIMITS, 0.05)  # [0.925, 1.075] x [0.35, 0.65]
    assert window.contains(*rows[0])


def test_manoeuvres_from_hold_keeps_the_current_velocity():
    state = RobotState(0.0, 0.0, 0.0, v=0.8, omega=-0.3)
    rows = manoeuvres_from(state, ("hold", "brake"), AXIS, 0.1, LIMITS, 0.5)
    np.testing.assert_array_equal(rows[0], np.tile([0.8, -0.3], (H, 1)))


@SETTINGS
@given(
    v=st.floats(0.0, 1.5),
    omega=st.floats(-1.0, 1.0),
    period=st.floats(0.01, 0.5),
    step=st.sampled_from([0.05, 0.1, 0.2]),
)
def test_manoeuvres_from_first_row_lies_in_the_dynamic_window(v, omega, period, step):
    state = RobotState(0.0, 0.0, 0.0, v=v, omega=omega)
    axis = rollout_time_axis(1.0, step)
    rows = manoeuvres_from(state, MANOEUVRES, axis, period, LIMITS, 0.5)
    window = DynamicWindow.reachable(state, LIMITS, period)
    for first in rows[:, 0]:
        assert window.contains(float(first[0]), float(first[1]))


def test_manoeuvres_from_first_row_lies_in_the_window_from_a_state_beyond_the_limits():
    state = RobotState(0.0, 0.0, 0.0, v=2.0, omega=1.5)
    window = DynamicWindow.reachable(state, LIMITS, 0.1)  # collapsed: [1.5, 1.5] x [1.0, 1.0]
    rows = manoeuvres_from(state, MANOEUVRES, AXIS, 0.1, LIMITS, 0.5)
    # brake: v 2.0 - 0.15 = 1.85 > 1.5, omega 1.5 - 0.3 = 1.2 > 1.0.
    assert all(window.contains(float(r[0, 0]), float(r[0, 1])) for r in rows)


# --- branch_step ---------------------------------------------------------------------------


def test_branch_step_is_one_without_a_control_period():
    assert branch_step(AXIS, None) == 1


def test_branch_step_of_one_step_long_period_is_one():
    assert branch_step(AXIS, 0.1) == 1


def test_branch_step_of_three_steps_long_period_is_three():
    # 0.3 s on a 0.1 s axis: the instants 0.1, 0.2, 0.3 (0.30000000000000004 in floating point).
    assert branch_step(AXIS, 0.3) == 3


def test_branch_step_runs_to_the_first_instant_at_or_after_the_period():
    # 0.25 s: the first instant at or after it is 0.3 s, the third.
    assert branch_step(AXIS, 0.25) == 3


def test_branch_step_of_a_period_shorter_than_a_step_is_one():
    assert branch_step(AXIS, 0.05) == 1


def test_branch_step_of_a_period_longer_than_the_horizon_leaves_one_step():
    # 5 s > 2 s horizon: H - 1 = 19, so one step is left to branch.
    assert branch_step(AXIS, 5.0) == H - 1


def test_branch_step_on_a_single_step_axis_is_one():
    assert branch_step(np.array([0.5]), 0.1) == 1
    assert branch_step(np.array([0.5]), 5.0) == 1


# --- rest_index ----------------------------------------------------------------------------


def _speeds(v: list[float]) -> np.ndarray:
    """(1, len(v), 2) a sequence of the speeds v, omega 0.3 (turning does not count)."""
    return np.stack([np.array(v, dtype=float), np.full(len(v), 0.3)], axis=-1)[None]


def test_rest_index_is_h_for_a_sequence_never_at_rest():
    assert rest_index(_speeds([1.0, 0.8, 0.6, 0.4, 0.2, 0.1]))[0] == 6


def test_rest_index_is_the_row_from_which_the_sequence_stays_at_rest():
    assert rest_index(_speeds([0.9, 0.6, 0.3, 0.0, 0.0, 0.0]))[0] == 3


def test_rest_index_is_zero_for_a_sequence_at_rest_throughout():
    assert rest_index(_speeds([0.0] * 5))[0] == 0


def test_rest_index_is_h_for_a_sequence_moving_again_on_its_last_row():
    # At rest on rows 1-3, moving again on row 4 (the last): never stays at rest.
    assert rest_index(_speeds([0.5, 0.0, 0.0, 0.0, 0.2]))[0] == 5


def test_rest_index_is_the_later_rest_after_a_pause():
    # At rest on rows 1-2, moving on row 3, at rest from row 4 on: 4.
    assert rest_index(_speeds([0.5, 0.0, 0.0, 0.2, 0.0, 0.0]))[0] == 4


def test_rest_index_counts_reversing_as_moving():
    assert rest_index(_speeds([0.5, 0.0, -0.2, 0.0]))[0] == 3


def test_rest_index_counts_speeds_up_to_the_rest_threshold_as_rest():
    # 1e-10 <= REST_BELOW_M_S (1e-9) is rest; 1e-8 is not.
    assert REST_BELOW_M_S == 1e-9
    assert rest_index(_speeds([0.5, 1e-10, 1e-10]))[0] == 1
    assert rest_index(_speeds([0.5, 1e-10, 1e-8]))[0] == 3


def test_rest_index_is_per_sequence():
    controls = np.concatenate([_speeds([0.5, 0.0, 0.0]), _speeds([0.5, 0.5, 0.5]), _speeds([0.0, 0.0, 0.0])])
    np.testing.assert_array_equal(rest_index(controls), [1, 3, 0])


# --- swept_surface_distance ----------------------------------------------------------------


def brute_swept(positions, here, centres_now, centres, contact, samples=1000):
    """(M, H, N) the least surface distance during each step, by dense sampling: each step
    at ``samples`` sub-steps (robot and centre both moving straight), then refined by
    ternary search between the best sample's neighbours (the centre distance along a step
    is the norm of an affine function of the step's fraction, convex, so that bracket holds
    the minimum)."""
    m, h, _ = positions.shape
    n = centres.shape[0]
    robot_start = np.concatenate([np.broadcast_to(here, (m, 1, 2)), positions[:, :-1]], axis=1)  # (M, H, 2)
    centre_start = np.concatenate([centres_now[:, None], centres[:, :-1]], axis=1)  # (N, H, 2)
    out = np.empty((m, h, n))
    s = np.linspace(0.0, 1.0, samples + 1)
    for i in range(m):
        for k in range(h):
            for j in range(n):
                r0, r1 = robot_start[i, k], positions[i, k]
                c0, c1 = centre_start[j, k], centres[j, k]

                def gap(f, r0=r0, r1=r1, c0=c0, c1=c1):
                    rel = (r0 + f[..., None] * (r1 - r0)) - (c0 + f[..., None] * (c1 - c0))
                    return np.hypot(rel[..., 0], rel[..., 1])

                dense = gap(s)
                best = int(np.argmin(dense))
                lo, hi = s[max(best - 1, 0)], s[min(best + 1, samples)]
                for _ in range(60):
                    a, b = lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0
                    fa, fb = gap(np.array(a)), gap(np.array(b))
                    if fa < fb:
                        hi = b
                    else:
                        lo = a
                out[i, k, j] = min(float(dense[best]), float(gap(np.array(0.5 * (lo + hi))))) - contact[j]
    return out


def test_swept_distance_finds_a_pass_between_samples():
    # The robot crosses from (-1, 0) to (1, 0) in one step past a still obstacle at (0, 0.5):
    # both ends are sqrt(1 + 0.25) = 1.118 m from its centre, the pass 0.5 m: surface 0.5 - 0.25.
    got = swept_surface_distance(
        np.array([[[1.0, 0.0]]]),
        np.array([-1.0, 0.0]),
        np.array([[0.0, 0.5]]),
        np.array([[[0.0, 0.5]]]),
        np.array([0.25]),
        exact_below_m=1.0,
    )
    assert got.shape == (1, 1, 1)
    assert got[0, 0, 0] == pytest.approx(0.25, abs=1e-12)


def test_swept_distance_is_exact_for_a_pass_between_samples_whose_ends_are_far():
    # Robot (-1, 0) -> (1, 0) past a still obstacle at (0, 0.3): the ends are sqrt(1 + 0.09) - 0.25 = 0.794 m
    # of surface distance, above exact_below_m = 0.5, but the pass is 0.3 - 0.25 = 0.05 m, below it: exact.
    got = swept_surface_distance(
        np.array([[[1.0, 0.0]]]),
        np.array([-1.0, 0.0]),
        np.array([[0.0, 0.3]]),
        np.array([[[0.0, 0.3]]]),
        np.array([0.25]),
        exact_below_m=0.5,
    )
    assert got[0, 0, 0] == pytest.approx(0.05, abs=1e-12)


def test_swept_distance_of_two_bodies_moving_together_is_their_constant_gap():
    # Robot from (0, 0) to (0.3, 0), obstacle from (1, 0) to (1.3, 0): 1 m apart throughout, less 0.25.
    got = swept_surface_distance(
        np.array([[[0.3, 0.0]]]),
        np.array([0.0, 0.0]),
        np.array([[1.0, 0.0]]),
        np.array([[[1.3, 0.0]]]),
        np.array([0.25]),
    )
    assert got[0, 0, 0] == pytest.approx(0.75, abs=1e-12)


def test_swept_distance_of_a_crossing_head_on_is_minus_the_contact():
    # Robot (0, 0) -> (1, 0), obstacle (1, 0) -> (0, 0): they meet at (0.5, 0) halfway, centre distance 0.
    got = swept_surface_distance(
        np.array([[[1.0, 0.0]]]),
        np.array([0.0, 0.0]),
        np.array([[1.0, 0.0]]),
        np.array([[[0.0, 0.0]]]),
        np.array([0.25]),
    )
    assert got[0, 0, 0] == pytest.approx(-0.25, abs=1e-12)


@st.composite
def swept_cases(draw: st.DrawFn):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    m, h, n = draw(st.integers(1, 3)), draw(st.integers(1, 6)), draw(st.integers(1, 4))
    here = rng.uniform(-1.0, 1.0, 2)
    reach = draw(st.sampled_from([0.35, 1.5]))  # [m] per step and axis: short steps, and long ones passing between ends
    positions = here + np.cumsum(rng.uniform(-reach, reach, (m, h, 2)), axis=1)
    centres_now = rng.uniform(-2.0, 2.0, (n, 2))
    centres = centres_now[:, None] + np.cumsum(rng.uniform(-reach, reach, (n, h, 2)), axis=1)
    contact = rng.uniform(0.05, 0.5, n)
    exact_below = draw(st.sampled_from([0.0, 0.2, 0.5, 1.0]))
    return positions, here, centres_now, centres, contact, exact_below


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=swept_cases())
def test_swept_distance_is_exact_where_the_closest_approach_is_below_exact_below_m(case):
    positions, here, centres_now, centres, contact, exact_below = case
    got = swept_surface_distance(positions, here, centres_now, centres, contact, exact_below)
    truth = brute_swept(positions, here, centres_now, centres, contact)
    near = truth < exact_below
    np.testing.assert_allclose(got[near], truth[near], rtol=0, atol=1e-9)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=swept_cases())
def test_swept_distance_never_reports_less_than_the_least_distance_nor_more_than_the_nearer_end(case):
    positions, here, centres_now, centres, contact, exact_below = case
    got = swept_surface_distance(positions, here, centres_now, centres, contact, exact_below)
    truth = brute_swept(positions, here, centres_now, centres, contact)
    # The step's end distances, by a plain loop: the reported value is the exact least one or the nearer end.
    m, h, _ = positions.shape
    n = centres.shape[0]
    ends = np.empty((m, h, n))
    for i in range(m):
        for k in range(h):
            for j in range(n):
                start_gap = math.dist(
                    here if k == 0 else positions[i, k - 1], centres_now[j] if k == 0 else centres[j, k - 1]
                )
                end_gap = math.dist(positions[i, k], centres[j, k])
                ends[i, k, j] = min(start_gap, end_gap) - contact[j]
    assert np.all(got >= truth - 1e-9)
    assert np.all(got <= ends + 1e-9)


# --- ObstacleSets.of -----------------------------------------------------------------------


def _context_for_sets(**extra):
    """Now 10 s; obstacle 0 at (1, 2) moving (0.5, -0.2) m/s, holding its course until 10.25 s
    (t0 = 0.25 s, between the instants 0.2 and 0.3 s), bound 1 m/s; obstacle 1 at (3, 0) moving
    (0, 0.4), course not vouched for (-inf: t0 = 0), bound 0.5 m/s; obstacle 2 at (-1, -1) still,
    holding until 9 s (before now: t0 = 0), bound 0.8 m/s."""
    return make_context(
        now_s=10.0,
        obstacle_positions=[[1.0, 2.0], [3.0, 0.0], [-1.0, -1.0]],
        obstacle_velocities=[[0.5, -0.2], [0.0, 0.4], [0.0, 0.0]],
        holds_course_until_s=[10.25, -np.inf, 9.0],
        max_speed_m_s=[1.0, 0.5, 0.8],
        **extra,
    )


def test_reach_centre_follows_the_prediction_up_to_the_steady_time():
    sets = ObstacleSets.of(_context_for_sets())
    # t = 0.1, 0.2 s (<= t0 = 0.25 s): the prediction (1 + 0.5 t, 2 - 0.2 t).
    np.testing.assert_allclose(sets.reach_centres[0, :2], [[1.05, 1.98], [1.10, 1.96]], atol=1e-12)


def test_reach_centre_holds_the_interpolated_position_at_the_steady_time_after_it():
    sets = ObstacleSets.of(_context_for_sets())
    # t0 = 0.25 s falls halfway between the instants 0.2 s (1.10, 1.96) and 0.3 s (1.15, 1.94):
    # 0.5 * (1.10 + 1.15) = 1.125, 0.5 * (1.96 + 1.94) = 1.95, held from 0.3 s to the horizon.
    np.testing.assert_allclose(sets.reach_centres[0, 2:], np.tile([1.125, 1.95], (H - 2, 1)), atol=1e-12)


def test_reach_centre_of_an_obstacle_not_holding_its_course_is_its_position_now():
    sets = ObstacleSets.of(_context_for_sets())
    # Obstacles 1 (-inf) and 2 (9 s, before now): t0 = 0, the centre stays where each is now.
    np.testing.assert_allclose(sets.reach_centres[1], np.tile([3.0, 0.0], (H, 1)), atol=1e-12)
    np.testing.assert_allclose(sets.reach_centres[2], np.tile([-1.0, -1.0], (H, 1)), atol=1e-12)


def test_reach_radius_is_zero_before_the_steady_time_and_grows_at_the_speed_bound_after():
    sets = ObstacleSets.of(_context_for_sets())
    # Obstacle 0: 1 m/s * max(t - 0.25, 0): 0, 0, 0.05, 0.15, ..., 1.75 at 2 s.
    np.testing.assert_allclose(sets.reach_radius[:, 0], 1.0 * np.maximum(AXIS - 0.25, 0.0), atol=1e-12)
    assert sets.reach_radius[1, 0] == 0.0 and sets.reach_radius[2, 0] == pytest.approx(0.05, abs=1e-12)
    # Obstacles 1 and 2 (t0 = 0): 0.5 t and 0.8 t.
    np.testing.assert_allclose(sets.reach_radius[:, 1], 0.5 * AXIS, atol=1e-12)
    np.testing.assert_allclose(sets.reach_radius[:, 2], 0.8 * AXIS, atol=1e-12)


def test_guarded_runs_to_reachable_for_s_after_the_steady_time_for_a_vouched_obstacle():
    sets = ObstacleSets.of(_context_for_sets(), reachable_for_s=0.5, unvouched_for_s=0.4)
    # Obstacle 0: t <= 0.25 + 0.5 = 0.75 s: the instants 0.1 ... 0.7 s, the first 7.
    np.testing.assert_array_equal(sets.guarded[:, 0], np.arange(H) < 7)
    # Obstacle 2 (finite 9 s, vouched; t0 = 0): t <= 0 + 0.5 s: the first 5.
    np.testing.assert_array_equal(sets.guarded[:, 2], np.arange(H) < 5)


def test_guarded_runs_to_unvouched_for_s_from_now_for_an_unvouched_obstacle():
    sets = ObstacleSets.of(_context_for_sets(), reachable_for_s=0.5, unvouched_for_s=0.4)
    # Obstacle 1 (-inf): t <= 0.4 s: the instants 0.1 ... 0.4 s, the first 4 (0.4 itself included).
    np.testing.assert_array_equal(sets.guarded[:, 1], np.arange(H) < 4)


def test_guarded_throughout_by_default():
    sets = ObstacleSets.of(_context_for_sets())
    assert sets.guarded.all()


def test_no_speed_bound_is_never_guarded():
    context = make_context(
        obstacle_positions=[[1.0, 0.0], [2.0, 0.0]],
        obstacle_velocities=[[0.3, 0.0], [0.0, 0.0]],
        holds_course_until_s=[0.5, -np.inf],
    )
    sets = ObstacleSets.of(context, reachable_for_s=1.0, unvouched_for_s=1.0)
    assert not sets.guarded.any()
    assert np.all(sets.reach_radius == 0.0)


def test_an_infinite_speed_bound_is_never_guarded():
    context = make_context(
        obstacle_positions=[[1.0, 0.0], [2.0, 0.0]], holds_course_until_s=[0.5, 0.5], max_speed_m_s=[np.inf, 1.0]
    )
    sets = ObstacleSets.of(context)
    assert not sets.guarded[:, 0].any()
    assert sets.guarded[:, 1].all()


def test_margin_grows_with_growth_after_the_steady_time_up_to_its_cap():
    sets = ObstacleSets.of(_context_for_sets(), growth=2.0, growth_max_m=0.6)
    # Obstacle 0's predicted speed: hypot(0.5, 0.2) = 0.53852 m/s; margin min(2 * 0.53852 * (t - 0.25), 0.6).
    speed = math.hypot(0.5, 0.2)
    np.testing.assert_allclose(
        sets.margin[:, 0], np.minimum(2.0 * speed * np.maximum(AXIS - 0.25, 0.0), 0.6), atol=1e-12
    )
    assert sets.margin[2, 0] == pytest.approx(2.0 * speed * 0.05, abs=1e-12)  # t = 0.3 s: 0.0539
    # Obstacle 1 (0.4 m/s, t0 = 0): min(0.8 t, 0.6), capped from t = 0.75 s; obstacle 2 is still: 0.
    np.testing.assert_allclose(sets.margin[:, 1], np.minimum(0.8 * AXIS, 0.6), atol=1e-12)
    assert np.all(sets.margin[:, 2] == 0.0)


def test_margin_is_zero_without_growth():
    sets = ObstacleSets.of(_context_for_sets())
    assert np.all(sets.margin == 0.0)


# --- ObstacleSets.nearby -------------------------------------------------------------------


def _random_sets(rng: np.random.Generator):
    """Random obstacles (mixed course vouching and speed bounds) on a 1 s horizon, and the ObstacleSets."""
    n = int(rng.integers(1, 7))
    until = rng.choice([-np.inf, 0.0, 0.15, 0.35, 0.8, np.inf], n)
    bound = rng.choice([0.0, 0.5, 1.2, np.inf], n)
    context = make_context(
        horizon_s=1.0,
        obstacle_positions=rng.uniform(-3.5, 3.5, (n, 2)),
        obstacle_velocities=rng.uniform(-1.0, 1.0, (n, 2)),
        obstacle_radii=rng.uniform(0.05, 0.4, n),
        holds_course_until_s=until,
        max_speed_m_s=bound,
    )
    growth = float(rng.choice([0.0, 0.5, 2.0]))
    sets = ObstacleSets.of(
        context,
        growth,
        float(rng.choice([0.3, np.inf])),
        float(rng.choice([0.2, 0.5, np.inf])),
        float(rng.choice([0.0, 0.3, np.inf])),
    )
    return context, sets


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), within_m=st.floats(0.0, 1.5))
def test_nearby_keeps_every_obstacle_within_reach(seed, within_m):
    rng = np.random.default_rng(seed)
    context, sets = _random_sets(rng)
    m, h = int(rng.integers(1, 5)), context.time_axis.shape[0]
    here = rng.uniform(-0.5, 0.5, 2)
    positions = here + np.cumsum(rng.uniform(-0.2, 0.2, (m, h, 2)), axis=1)
    expected, possible = sets.distances(positions, here, exact_below_m=np.inf)  # exact throughout
    within = (np.minimum(expected, possible) <= within_m).any(axis=(0, 1))  # (N,)
    kept = sets.nearby(positions, here, within_m)
    assert set(sets.ids[within].tolist()) <= set(kept.ids.tolist())


def test_nearby_leaves_out_a_far_obstacle():
    # Obstacle 0 at (10, 0) with no speed bound: 9.75 m of surface distance from a robot that
    # drives 1 m along +x (at most 8.75 m away then); obstacle 1 at (1.5, 0) is 0.25 m away at the end.
    context = make_context(obstacle_positions=[[10.0, 0.0], [1.5, 0.0]], obstacle_velocities=[[0.0, 0.0], [0.0, 0.0]])
    sets = ObstacleSets.of(context)
    positions = np.stack([np.linspace(0.05, 1.0, H), np.zeros(H)], axis=-1)[None]
    kept = sets.nearby(positions, np.array([0.0, 0.0]), 0.5)
    assert kept.ids.tolist() == [1]


def test_nearby_keeps_an_obstacle_near_the_start_of_the_first_step():
    # The robot leaves (0, 0) for (2, 0) in one step (then stands); a still obstacle at (-0.3, 0) is
    # 0.3 - 0.25 = 0.05 m from the step's start, though 2.3 - 0.25 = 2.05 m from every later position.
    context = make_context(obstacle_positions=[[-0.3, 0.0]])
    sets = ObstacleSets.of(context)
    positions = np.tile([2.0, 0.0], (1, H, 1))
    kept = sets.nearby(positions, np.array([0.0, 0.0]), 0.1)
    assert kept.ids.tolist() == [0]


def test_nearby_keeps_nothing_when_everything_is_far():
    context = make_context(obstacle_positions=[[10.0, 0.0]])
    sets = ObstacleSets.of(context)
    kept = sets.nearby(np.zeros((1, H, 2)), np.array([0.0, 0.0]), 0.5)
    assert len(kept) == 0


# --- ObstacleSets.distances ----------------------------------------------------------------


def _receding(growth: float):
    """A robot standing at the origin; one obstacle at (2, 0) moving away along +x at 0.5 m/s,
    holding its course until 0.2 s, bound 0.5 m/s, guarded until 0.2 + 0.5 = 0.7 s, on a 1 s horizon."""
    context = make_context(
        horizon_s=1.0,
        obstacle_positions=[[2.0, 0.0]],
        obstacle_velocities=[[0.5, 0.0]],
        holds_course_until_s=[0.2],
        max_speed_m_s=[0.5],
    )
    sets = ObstacleSets.of(context, growth=growth, reachable_for_s=0.5)
    t = context.time_axis
    positions = np.zeros((1, t.shape[0], 2))
    expected, possible = sets.distances(positions, np.array([0.0, 0.0]))
    # By hand, per step ending at t. Both centres move away or stand, so each step's closest approach is at
    # its start, t - 0.1 (the first step's start is the obstacle's position now, (2, 0)).
    prediction = 2.0 + 0.5 * (t - 0.1) - CONTACT  # 1.7 + 0.5 t
    margin = growth * 0.5 * np.maximum(t - 0.2, 0.0)  # growth * speed * (t - t0)
    reachable = 2.0 + 0.5 * np.minimum(t - 0.1, 0.2) - CONTACT - 0.5 * np.maximum(t - 0.2, 0.0)  # centre held at 2.1
    guarded = t <= 0.7 + 1e-9
    return t, expected[0, :, 0], possible[0, :, 0], prediction - margin, reachable, guarded


def test_possible_distance_is_the_distance_to_the_reachable_disc_where_guarded():
    t, _, possible, _, reachable, guarded = _receding(2.0)
    np.testing.assert_allclose(possible[guarded], reachable[guarded], atol=1e-12)
    # e.g. t = 0.5 s: centre 2.1 m away (held since 0.2 s), radius 0.5 * 0.3 = 0.15: 2.1 - 0.25 - 0.15 = 1.7.
    assert possible[4] == pytest.approx(1.7, abs=1e-12)


def test_expected_distance_is_the_reachable_one_where_it_exceeds_the_widened_prediction():
    _, expected, _, widened, reachable, guarded = _receding(2.0)
    # growth 2: the widened prediction 1.9 - 0.5 t after t0 is 0.05 short of the reachable 1.95 - 0.5 t.
    np.testing.assert_allclose(expected[guarded], np.maximum(widened, reachable)[guarded], atol=1e-12)
    assert expected[4] == pytest.approx(1.7, abs=1e-12)  # t = 0.5: max(1.95 - 0.3, 1.7)


def test_expected_distance_is_the_widened_prediction_where_it_exceeds_the_reachable_one():
    _, expected, _, widened, reachable, guarded = _receding(0.5)
    # growth 0.5: the margin 0.25 (t - 0.2); at t = 0.5 s: 1.95 - 0.075 = 1.875 > the reachable 1.7.
    np.testing.assert_allclose(expected[guarded], np.maximum(widened, reachable)[guarded], atol=1e-12)
    assert expected[4] == pytest.approx(1.875, abs=1e-12)


def test_unguarded_distances_are_the_widened_prediction():
    _, expected, possible, widened, _, guarded = _receding(2.0)
    # t = 0.8 ... 1.0 s: both are 1.7 + 0.5 t - (t - 0.2), e.g. 1.7 + 0.5 - 0.8 = 1.4 at 1 s.
    np.testing.assert_allclose(expected[~guarded], widened[~guarded], atol=1e-12)
    np.testing.assert_allclose(possible[~guarded], widened[~guarded], atol=1e-12)
    assert possible[-1] == pytest.approx(1.4, abs=1e-12)


def test_distances_without_a_speed_bound_are_the_widened_prediction_twice():
    context = make_context(
        horizon_s=1.0, obstacle_positions=[[2.0, 0.0]], obstacle_velocities=[[0.5, 0.0]], holds_course_until_s=[0.2]
    )
    sets = ObstacleSets.of(context, growth=2.0)
    t = context.time_axis
    expected, possible = sets.distances(np.zeros((1, t.shape[0], 2)), np.array([0.0, 0.0]))
    widened = 1.7 + 0.5 * t - 2.0 * 0.5 * np.maximum(t - 0.2, 0.0)
    np.testing.assert_allclose(expected[0, :, 0], widened, atol=1e-12)
    np.testing.assert_allclose(possible[0, :, 0], widened, atol=1e-12)


# --- judge and ManoeuvrePolicy.verdict -----------------------------------------------------


def _still_obstacle_ahead(state: RobotState, centre_x: float, max_speed: float):
    """A context with one obstacle at (centre_x, 0) standing still, holding its course from now (t0 = 0)."""
    context = make_context(
        state=state, obstacle_positions=[[centre_x, 0.0]], holds_course_until_s=[0.0], max_speed_m_s=[max_speed]
    )
    return context, ObstacleSets.of(context)


def _brake_after_one_period_at_full_speed() -> np.ndarray:
    """(1, H, 2): the candidate (1.5, 0) for one 0.1 s period, then brake."""
    candidate = np.tile([1.5, 0.0], (1, H, 1))
    return branched_controls(candidate, AXIS, branch_step(AXIS, 0.1), ("brake",), LIMITS, 0.5)[:, 0]


# Distance the branched brake drives. Braking continuously from 1.5 m/s would take v^2 / 2a = 1.5^2 / 3
# = 0.75 m; the discrete rows hold each speed for a whole 0.1 s step: 1.5 * 0.1 = 0.15 m on the candidate's
# row, then the brake's rows 1.35, 1.2, ..., 0.15 (0.15 less each step) before rest on row 10:
# 0.1 * 0.15 * (1 + 2 + ... + 9) = 0.675 m; 0.825 m in all.
BRAKE_TRAVEL_M = 1.5 * 0.1 + 0.1 * sum(0.15 * k for k in range(1, 10))


def test_brake_after_one_period_drives_the_hand_summed_distance():
    assert BRAKE_TRAVEL_M == pytest.approx(0.825, abs=1e-12)
    controls = _brake_after_one_period_at_full_speed()
    np.testing.assert_allclose(
        controls[0, :, 0], [1.5] + [1.5 - 0.15 * k for k in range(1, 10)] + [0.0] * 10, atol=1e-12
    )
    assert rest_index(controls)[0] == 10


def test_robot_at_rest_facing_a_still_obstacle_is_safe_and_clear_of_everything():
    state = RobotState(0.0, 0.0, 0.0)
    _, sets = _still_obstacle_ahead(state, 1.0, 0.0)
    brake = manoeuvres_from(state, ("brake",), AXIS, 0.1, LIMITS, 0.5)  # all rows (0, 0)
    outcome = judge(sets, state, brake, AXIS, 0.0, room_within_m=1.0)
    assert (
        outcome.safe[0]
        and outcome.clear_of_expected[0]
        and outcome.clear_of_possible[0]
        and outcome.clear_of_reachable[0]
    )
    assert outcome.rest[0] == 0
    assert outcome.room[0] == pytest.approx(1.0 - CONTACT, abs=1e-12)  # 0.75 m throughout
    safe, fails_at, row = ManoeuvrePolicy().verdict(outcome)
    assert safe[0] and fails_at[0] == H and row[0] == -1


def test_braking_after_one_period_at_full_speed_stops_short_of_an_obstacle_0_9_m_ahead():
    state = RobotState(0.0, 0.0, 0.0, v=1.5)
    _, sets = _still_obstacle_ahead(state, 0.9 + CONTACT, 0.0)  # surface 0.9 m ahead
    outcome = judge(sets, state, _brake_after_one_period_at_full_speed(), AXIS, 0.0, room_within_m=1.0)
    # The robot stops 0.825 m on: 0.9 - 0.825 = 0.075 m of room left, never in contact.
    assert outcome.room[0] == pytest.approx(0.9 - BRAKE_TRAVEL_M, abs=1e-9)
    assert outcome.first_possible[0] == H
    assert ManoeuvrePolicy().verdict(outcome)[0][0]


def test_braking_after_one_period_at_full_speed_meets_an_obstacle_0_6_m_ahead():
    state = RobotState(0.0, 0.0, 0.0, v=1.5)
    _, sets = _still_obstacle_ahead(state, 0.6 + CONTACT, 0.0)
    outcome = judge(sets, state, _brake_after_one_period_at_full_speed(), AXIS, 0.0, room_within_m=1.0)
    # Cumulative travel 0.15, 0.285, 0.405, 0.51, 0.6 (touching at the end of step 4), 0.675 (0.075 m in)
    # ... while at rest only from step 10: not safe, failing at step 4 (5 if rounding leaves a hair of room).
    safe, fails_at, row = ManoeuvrePolicy().verdict(outcome)
    assert not safe[0]
    assert fails_at[0] in (4, 5) and row[0] == 0
    assert outcome.room[0] == pytest.approx(0.6 - BRAKE_TRAVEL_M, abs=1e-9)  # -0.225 m: the deepest intrusion


def test_a_robot_at_rest_throughout_is_safe_when_reached_in_the_first_step():
    # Surface 0.05 m from a still obstacle bound at 1 m/s from now: its disc (radius 0.1 m at 0.1 s)
    # reaches the robot during step 0, the step from which the robot is at rest (rest index 0).
    state = RobotState(0.0, 0.0, 0.0)
    _, sets = _still_obstacle_ahead(state, 0.05 + CONTACT, 1.0)
    outcome = judge(sets, state, np.zeros((1, H, 2)), AXIS, 0.0)
    assert outcome.first_possible[0] == 0 and outcome.rest[0] == 0
    assert outcome.safe[0]


def _at_rest_in_reach():
    """A robot at rest 0.75 m (surface) from a still obstacle whose bound is 1 m/s from now on:
    its reachable disc (radius t) reaches the robot at 0.75 s, so from the instant 0.8 s (step 7) on."""
    state = RobotState(0.0, 0.0, 0.0)
    _, sets = _still_obstacle_ahead(state, 1.0, 1.0)
    return judge(sets, state, np.zeros((1, H, 2)), AXIS, 0.0)


def test_standing_in_reach_of_a_guarded_disc_is_not_safe_without_stand_in_reach():
    outcome = _at_rest_in_reach()
    assert outcome.first_reachable[0] == 7  # 0.75 - 0.7 = 0.05 m at step 6, 0.75 - 0.8 = -0.05 m at step 7
    safe, fails_at, row = ManoeuvrePolicy(stand_in_reach=False).verdict(outcome)
    assert not safe[0] and fails_at[0] == 7 and row[0] == 0


def test_standing_in_reach_of_a_guarded_disc_is_safe_with_stand_in_reach():
    outcome = _at_rest_in_reach()
    safe, fails_at, _ = ManoeuvrePolicy(stand_in_reach=True).verdict(outcome)
    # At rest from step 0: a contact at step 7 finds it at rest.
    assert safe[0] and fails_at[0] == H


def test_verdict_names_no_obstacle_for_a_safe_sequence():
    outcome = _at_rest_in_reach()  # safe with stand_in_reach: at rest from step 0, reached at step 7
    safe, fails_at, row = ManoeuvrePolicy(stand_in_reach=True).verdict(outcome)
    assert safe[0] and fails_at[0] == H
    assert row[0] == -1


def test_judge_without_any_nearby_obstacle_is_clear_with_infinite_room():
    state = RobotState(0.0, 0.0, 0.0)
    _, sets = _still_obstacle_ahead(state, 10.0, 0.0)
    outcome = judge(sets, state, np.zeros((1, H, 2)), AXIS, 0.0)
    assert outcome.first_possible[0] == H and outcome.possible_row[0] == -1 and np.isinf(outcome.room[0])


# --- contact_risk --------------------------------------------------------------------------


def _risk_at_bearing(
    bearing: float,
    centre_distance: float,
    controls: np.ndarray | None = None,
    bound=1.0,
    reachable_for_s: float = math.inf,
):
    """contact_risk over 16 headings for a robot at the origin standing still, and one still obstacle
    ``centre_distance`` from it, seen from which the robot lies at ``bearing``; t0 = 0, bound 1 m/s."""
    state = RobotState(0.0, 0.0, 0.0)
    context = make_context(
        state=state,
        obstacle_positions=[[-centre_distance * math.cos(bearing), -centre_distance * math.sin(bearing)]],
        holds_course_until_s=[0.0],
        max_speed_m_s=None if bound is None else [bound],
    )
    controls = np.zeros((1, H, 2)) if controls is None else controls
    return contact_risk(ObstacleSets.of(context, reachable_for_s=reachable_for_s), state, controls, AXIS, 0.0, 16)


def _headings_within(bearing: float, centre_distance: float) -> int:
    """By hand: the headings 2 pi k / 16 within asin(contact / centre distance) of the bearing (each ray,
    2 m long by the 2 s horizon at 1 m/s, reaches well past a robot under 1 m away)."""
    half_width = math.asin(CONTACT / centre_distance)
    off = [abs(math.remainder(2 * math.pi * k / 16 - bearing, 2 * math.pi)) for k in range(16)]
    return sum(o < half_width for o in off)


def test_contact_risk_counts_the_one_heading_pointing_at_the_robot():
    # Centre distance 0.75 (surface 0.5): half-width asin(0.25 / 0.75) = 19.47 deg < 22.5 deg: heading 0 only.
    assert _headings_within(0.0, 0.75) == 1
    risk, _ = _risk_at_bearing(0.0, 0.75)
    assert risk[0] == pytest.approx(1 / 16, abs=1e-12)


def test_contact_risk_counts_the_two_headings_either_side_of_the_robot():
    # Bearing 11.25 deg, halfway between headings 0 and 1: both 11.25 deg off, inside 19.47 deg.
    assert _headings_within(math.pi / 16, 0.75) == 2
    risk, _ = _risk_at_bearing(math.pi / 16, 0.75)
    assert risk[0] == pytest.approx(2 / 16, abs=1e-12)


def test_contact_risk_counts_three_headings_for_a_close_robot():
    # Centre distance 0.4 (surface 0.15): half-width asin(0.625) = 38.7 deg: headings -22.5, 0, 22.5 deg.
    assert _headings_within(0.0, 0.4) == 3
    risk, _ = _risk_at_bearing(0.0, 0.4)
    assert risk[0] == pytest.approx(3 / 16, abs=1e-12)


def test_contact_risk_counts_only_the_guarded_instants():
    # Heading 0 at 1 m/s closes the 0.5 m of surface distance at 0.5 s: guarded up to 0.3 s it has not
    # arrived (0 headings); guarded up to 0.6 s it has (1 heading).
    assert _risk_at_bearing(0.0, 0.75, reachable_for_s=0.3)[0][0] == 0.0
    assert _risk_at_bearing(0.0, 0.75, reachable_for_s=0.6)[0][0] == pytest.approx(1 / 16, abs=1e-12)


def test_contact_risk_leaves_out_headings_arriving_after_the_guarded_instants():
    # The robot faces an obstacle 0.75 m ahead (centre (-0.75, 0), robot heading pi), bound 1 m/s from now,
    # guarded up to 0.3 s. Sequence 1 drives at it (so the obstacle is near); sequence 0 stands still:
    # heading 0 (towards the robot) is 0.3 m out by 0.3 s, 0.2 m short of contact: no risk for sequence 0.
    state = RobotState(0.0, 0.0, math.pi)
    context = make_context(
        state=state, obstacle_positions=[[-0.75, 0.0]], holds_course_until_s=[0.0], max_speed_m_s=[1.0]
    )
    sets = ObstacleSets.of(context, reachable_for_s=0.3)
    controls = np.zeros((2, H, 2))
    controls[1, :, 0] = 1.0
    risk, _ = contact_risk(sets, state, controls, AXIS, 0.0, 16)
    assert risk[0] == 0.0


def test_contact_risk_while_moving_is_zero_for_a_robot_at_rest():
    risk, while_moving = _risk_at_bearing(0.0, 0.4)
    assert risk[0] > 0 and while_moving[0] == 0.0


def test_contact_risk_is_zero_without_a_speed_bound():
    risk, while_moving = _risk_at_bearing(0.0, 0.4, bound=None)
    assert risk[0] == 0.0 and while_moving[0] == 0.0
