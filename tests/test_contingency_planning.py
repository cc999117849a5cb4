"""Contingency planning against hand-worked situations: what a prediction says of its own
reliability (``holds_course_until_s``, ``max_speed_m_s``), how the tick context reads it
(``steady_s``, ``look_ahead_margin``), the linear predictor's course clock, the
``contingency`` constraint, the ``manoeuvre`` fallback, the ``escape`` fallback's ranking by
the unwidened prediction, the planners' ``manoeuvre`` table and the ``enhanced_contingency``
preset.

Unless stated otherwise: robot radius 0.1 m, v_max 1.5 m/s, linear acceleration 1.5 m/s^2,
angular acceleration 3 rad/s^2, omega_max 1 rad/s (``RobotLimits()``); obstacle radius
0.15 m, so robot and obstacle touch at a centre distance of 0.25 m; rollout 2 s in 0.1 s
steps; control period 0.1 s.
"""

from __future__ import annotations

import math
import re
import tomllib

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import navkit
from navkit.assembly.parameters import build
from navkit.errors import ConfigError
from navkit.plugin.contingency import MANOEUVRES, ManoeuvrePolicy
from navkit.plugin.explanation import CandidateEvaluation
from navkit.plugin.fallback import fallback_selection
from navkit.plugin.obstacles import ObstacleObservations, Prediction
from navkit.plugin.window import DynamicWindow
from navkit.sim.contact import FAULTS
from navkit.sim.episode import OUTCOMES, run_episode
from navkit.sim.motion import ObstacleMotion
from navkit.sim.scenario import load_scenario
from navkit.testing import make_context
from navkit_builtins.constraints import ContingencyConstraint
from navkit_builtins.predictors import LinearPredictor, OraclePredictor
from navkit_builtins.selectors import DWASelector, MPPISelector

LIMITS = navkit.RobotLimits()
CONTACT = 0.25  # [m] robot 0.1 + obstacle 0.15


def nothing_admissible(context, violation_time_s=None, static_violation=None, obstacle_id=None):
    """An evaluation of ``context`` in which no candidate is admissible (as tests/test_fallback.py)."""
    k = context.candidates.shape[0]
    return CandidateEvaluation(
        ("t",),
        np.array([1.0]),
        np.zeros((1, k)),
        np.zeros(k, dtype=bool),
        violation_time_s=np.full(k, 1.0) if violation_time_s is None else np.asarray(violation_time_s, dtype=float),
        obstacle_id=np.full(k, 4) if obstacle_id is None else np.asarray(obstacle_id),
        static_violation=np.zeros(k, dtype=bool) if static_violation is None else np.asarray(static_violation),
    )


def fallback(mode, context, evaluation=None, policy=None):
    k = context.candidates.shape[0]
    evaluation = nothing_admissible(context) if evaluation is None else evaluation
    return fallback_selection(mode, context, evaluation, np.full((1, k), np.nan), np.full(k, np.nan), policy)


# --- 1. Prediction's new fields ----------------------------------------------------------------


def prediction(**fields):
    # Two obstacles, two instants.
    return Prediction(np.array([0, 1]), np.array([0.1, 0.2]), np.zeros((2, 2, 2)), **fields)


def test_prediction_accepts_infinite_course_times():
    # -inf: the course is not vouched for; +inf: never off (the oracle).
    p = prediction(holds_course_until_s=[-np.inf, np.inf])
    assert p.holds_course_until_s.tolist() == [-np.inf, np.inf]


def test_prediction_accepts_an_infinite_speed_bound():
    p = prediction(max_speed_m_s=[0.0, np.inf])
    assert p.max_speed_m_s.tolist() == [0.0, np.inf]


def test_prediction_fields_are_read_only_copies():
    until = np.array([0.5, 1.0])
    p = prediction(holds_course_until_s=until, max_speed_m_s=np.array([1.0, 1.0]))
    until[0] = 9.0
    assert p.holds_course_until_s[0] == 0.5
    assert not p.holds_course_until_s.flags.writeable and not p.max_speed_m_s.flags.writeable


def test_prediction_without_the_new_fields_says_none():
    p = prediction()
    assert p.holds_course_until_s is None and p.max_speed_m_s is None


@pytest.mark.parametrize("value", [[0.5, np.nan], [0.5], [0.5, 1.0, 1.5], [[0.5, 1.0]], 0.5])
def test_prediction_refuses_a_bad_course_time_naming_the_field(value):
    with pytest.raises(ValueError, match="holds_course_until_s"):
        prediction(holds_course_until_s=value)


@pytest.mark.parametrize("value", [[1.0, -0.1], [1.0, np.nan], [1.0], [1.0, 1.0, 1.0], [[1.0, 1.0]], 1.0])
def test_prediction_refuses_a_bad_speed_bound_naming_the_field(value):
    with pytest.raises(ValueError, match="max_speed_m_s"):
        prediction(max_speed_m_s=value)


# --- 2. TickContext.steady_s and look_ahead_margin ----------------------------------------------


def test_steady_s_is_the_time_left_on_each_course_and_never_negative():
    # now = 3 s: until 3.25 s -> 0.25 s; 2.5 s (past) -> 0; -inf -> 0; +inf -> inf.
    ctx = make_context(
        now_s=3.0, obstacle_positions=[[1.0, 0.0]] * 4, holds_course_until_s=[3.25, 2.5, -np.inf, np.inf]
    )
    assert ctx.steady_s.tolist() == [0.25, 0.0, 0.0, np.inf]


def test_steady_s_is_zero_without_the_field():
    ctx = make_context(obstacle_positions=[[1.0, 0.0], [2.0, 0.0]])
    assert ctx.steady_s.tolist() == [0.0, 0.0]


def moving_at_one_metre_per_second(**kwargs):
    # Velocity (0.6, 0.8): 1 m/s, so the predicted speed (2 m over the 2 s horizon) is 1 m/s.
    return make_context(obstacle_positions=[[2.0, 2.0]], obstacle_velocities=[[0.6, 0.8]], **kwargs)


def test_predicted_speed_of_the_hand_built_obstacle_is_one_metre_per_second():
    assert moving_at_one_metre_per_second().predicted_speed[0] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(
    "t, expected",
    [
        (0.4, 0.0),  # before the course may change: 1 x 1 x max(0.4 - 0.45, 0) = 0
        (0.6, 0.15),  # 1 x 1 x (0.6 - 0.45)
        (1.2, 0.75),  # 1 x 1 x (1.2 - 0.45), below the 1 m cap
        (1.5, 1.0),  # 1 x 1 x (1.5 - 0.45) = 1.05, capped at 1 m
        (2.0, 1.0),  # 1.55, capped
    ],
)
def test_look_ahead_margin_grows_only_once_the_course_may_change(t, expected):
    ctx = moving_at_one_metre_per_second(holds_course_until_s=0.45)
    step = int(round(t / 0.1)) - 1
    assert ctx.time_axis[step] == pytest.approx(t)
    assert ctx.look_ahead_margin(1.0, 1.0)[0, step, 0] == pytest.approx(expected, abs=1e-12)


def test_look_ahead_margin_without_course_times_is_the_old_growth_to_the_bit():
    # growth 2 (a power of two: growth * speed * t is then the same bits in any order).
    ctx = moving_at_one_metre_per_second()
    margin = ctx.look_ahead_margin(2.0, np.inf)
    expected = 2.0 * ctx.predicted_speed[None, None, :] * ctx.time_axis[None, :, None]
    assert margin.shape == (1, 20, 1)
    assert np.array_equal(margin, expected)


def test_look_ahead_margin_with_unvouched_courses_is_the_old_growth_to_the_bit():
    # holds_course_until_s = -inf: steady 0, so max(t - 0, 0) = t exactly.
    old = moving_at_one_metre_per_second().look_ahead_margin(2.0, 1.0)
    new = moving_at_one_metre_per_second(holds_course_until_s=-np.inf).look_ahead_margin(2.0, 1.0)
    assert np.array_equal(old, new)


@settings(max_examples=40, deadline=None)
@given(
    growth=st.floats(0.0, 3.0),
    cap=st.floats(0.0, 2.0),
    until=st.floats(-1.0, 3.0),
    vx=st.floats(-1.5, 1.5),
    vy=st.floats(-1.5, 1.5),
)
def test_look_ahead_margin_is_zero_until_the_course_ends_then_grows_up_to_its_cap(growth, cap, until, vx, vy):
    ctx = make_context(obstacle_positions=[[1.0, 1.0]], obstacle_velocities=[[vx, vy]], holds_course_until_s=until)
    margin = ctx.look_ahead_margin(growth, cap)[0, :, 0]
    assert np.all(np.isfinite(margin))
    assert np.all(margin[ctx.time_axis <= until] == 0.0)
    assert np.all((margin >= 0.0) & (margin <= cap))
    assert np.all(np.diff(margin) >= 0.0)


# --- 3. LinearPredictor's course clock ----------------------------------------------------------

# An obstacle at 1 m/s that takes a new heading at every turn instant; observations every
# 0.1 s at t = i / 10. A turn at an observation instant t_k shows in the displacement that
# starts at t_k, i.e. in the velocity estimated at t_k + 0.1, and is dated t_k.
HEADINGS = (0.0, 1.0, -0.5, 2.0, 0.3, 1.2, -1.0, 0.7, -2.0, 0.4, 1.8, -0.6, 2.6, 0.1, -1.4)
CLOCK = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)


def turning_path(turns, speed=1.0):
    """Position [m] at t [s] of an obstacle from the origin, heading HEADINGS[k] after the
    k-th of ``turns`` (sorted instants [s])."""

    def at(t):
        position, last = np.zeros(2), 0.0
        for k, turn in enumerate([*turns, math.inf]):
            end = min(t, turn)
            position = position + speed * (end - last) * np.array([math.cos(HEADINGS[k]), math.sin(HEADINGS[k])])
            if t <= turn:
                return position
            last = turn

    return at


def observe_until(predictor, path, last_tick, noise=None, ids=(0,), instant=lambda i: i / 10):
    """Feed ``predictor`` the path at t = instant(0), instant(1), ..., instant(last_tick)
    (default i / 10); return the holds_course_until_s of each tick's prediction (first
    track), None where the prediction gives none."""
    said = []
    for i in range(last_tick + 1):
        t = instant(i)
        position = path(t) if noise is None else path(t) + noise.normal(0.0, 0.01, 2)
        predictor.observe(navkit.observations([position], 0.15, time_s=t, ids=list(ids)))
        until = predictor.predict(np.array([t + 0.1])).holds_course_until_s
        said.append(None if until is None else until[0])
    return said


def test_one_course_change_does_not_confirm_a_clock():
    # Up to t = 1.0 only the turn at 0.5 has shown (the one at 1.0 shows at 1.1): -inf throughout.
    said = observe_until(LinearPredictor(turn_interval_s=0.5), turning_path(CLOCK), 10)
    assert said == [-np.inf] * 11


@pytest.mark.parametrize(
    "last, expected",
    [
        (11, 1.5),  # the turn at 1.0 shows at 1.1: 1.0 - 0.5 is one interval; next tick after 1.1: 1.5
        (12, 1.5),  # observed up to 1.2 -> 1.5
        (14, 1.5),
        (15, 1.5),  # up to 1.5, the turn at 1.5 not shown yet: the clock's tick at 1.5 itself
        (16, 2.0),  # the turn at 1.5 shows at 1.6, on the clock: next tick 2.0
        (23, 2.5),
    ],
)
@pytest.mark.parametrize("instant", [lambda i: i / 10, lambda i: i * 0.1], ids=["i/10", "i*0.1 (as the simulator)"])
def test_two_changes_one_interval_apart_give_the_next_tick_of_the_clock(last, expected, instant):
    said = observe_until(LinearPredictor(turn_interval_s=0.5), turning_path(CLOCK), last, instant=instant)
    assert said[-1] == pytest.approx(expected, abs=1e-9)


def test_at_the_clock_tick_itself_the_course_is_steady_for_no_time():
    # Observed up to 1.5: the course holds until 1.5, so a tick at 1.5 has steady_s = 0.
    predictor = LinearPredictor(turn_interval_s=0.5)
    until = observe_until(predictor, turning_path(CLOCK), 15)[-1]
    assert until == pytest.approx(1.5, abs=1e-9)
    ctx = make_context(now_s=1.5, obstacle_positions=[[0.0, 0.0]], holds_course_until_s=until)
    assert ctx.steady_s[0] == pytest.approx(0.0, abs=1e-9)


def test_one_course_change_off_the_clock_at_an_observation_keeps_the_clock():
    # An extra turn at 1.2 s (a wall): one change off the clock, dated 1.2. The clock confirmed
    # at 1.0 stands: 1.5 until the turn at 1.5 shows (at 1.6) and moves it on to 2.0.
    said = observe_until(LinearPredictor(turn_interval_s=0.5), turning_path(sorted([*CLOCK, 1.2])), 16)
    assert said[13] == pytest.approx(1.5, abs=1e-9)  # t = 1.3: the extra change has shown
    assert said[15] == pytest.approx(1.5, abs=1e-9)
    assert said[16] == pytest.approx(2.0, abs=1e-9)


def test_one_course_change_between_observations_discards_the_clock_as_two_would():
    # An extra turn at 1.23 s, between the observations at 1.2 and 1.3 s, shows in two velocity
    # estimates: the blended one over 1.2-1.3 s (seen at 1.3) and the new one over 1.3-1.4 s
    # (seen at 1.4). From velocity estimates alone that is two changes one observation apart,
    # both off the clock, so the clock is discarded at 1.4 (the conservative reading: a clock
    # that may be wrong would vouch for a course that is not), and re-confirmed by the next two
    # changes a whole interval apart: the clock ticks at 1.5 (seen 1.6) and 2.0 (seen 2.1).
    said = observe_until(LinearPredictor(turn_interval_s=0.5), turning_path(sorted([*CLOCK, 1.23])), 21)
    assert said[13] == pytest.approx(1.5, abs=1e-9)  # one change off the clock so far: kept
    assert said[14] == -np.inf and said[20] == -np.inf
    assert said[21] == pytest.approx(2.5, abs=1e-9)


def test_two_course_changes_off_the_clock_in_a_row_discard_it():
    # Extra turns at 1.2 and 1.3 s: two changes off the clock (shown at 1.3 and 1.4): -inf at 1.4.
    said = observe_until(LinearPredictor(turn_interval_s=0.5), turning_path(sorted([*CLOCK, 1.2, 1.3])), 14)
    assert said[13] == pytest.approx(1.5, abs=1e-9)  # one off: still kept
    assert said[14] == -np.inf


def test_noisy_observations_never_confirm_a_clock():
    # 1 cm of noise on each coordinate moves each velocity estimate by some 0.1 m/s
    # (0.01 sqrt(2) / 0.1 per axis) every tick, far above 1e-3 of the 1 m/s speed: a change
    # every 0.1 s, never two a whole 0.5 s apart with none between.
    said = observe_until(
        LinearPredictor(turn_interval_s=0.5), turning_path(CLOCK), 59, noise=np.random.default_rng(20250)
    )
    assert len(said) == 60 and said == [-np.inf] * 60


def test_a_coasted_track_is_not_vouched_for():
    predictor = LinearPredictor(turn_interval_s=0.5)
    a, b = turning_path(CLOCK), turning_path(CLOCK, speed=0.5)
    for i in range(13):  # both confirmed by t = 1.1; observed together up to 1.2
        t = i / 10
        predictor.observe(navkit.observations([a(t), b(t) + [5.0, 0.0]], 0.15, time_s=t, ids=[0, 1]))
    assert predictor.predict(np.array([1.3])).holds_course_until_s.tolist() == pytest.approx([1.5, 1.5])
    # At 1.3 only obstacle 1 is seen: obstacle 0 is coasted (listed after the observed ones).
    predictor.observe(navkit.observations([b(1.3) + [5.0, 0.0]], 0.15, time_s=1.3, ids=[1]))
    p = predictor.predict(np.array([1.4]))
    assert p.ids.tolist() == [1, 0]
    assert p.holds_course_until_s[0] == pytest.approx(1.5, abs=1e-9)
    assert p.holds_course_until_s[1] == -np.inf


def test_the_speed_bound_is_the_greater_of_the_given_one_and_the_estimate():
    # Obstacle 0 moves 0.1 m per 0.1 s (1 m/s), obstacle 1 0.2 m (2 m/s): bounds max(1.05, 1) and max(1.05, 2).
    predictor = LinearPredictor(max_speed_m_s=1.05)
    predictor.observe(navkit.observations([[0.0, 0.0], [0.0, 3.0]], 0.15, time_s=0.0))
    predictor.observe(navkit.observations([[0.1, 0.0], [0.2, 3.0]], 0.15, time_s=0.1))
    assert predictor.predict(np.array([0.2])).max_speed_m_s.tolist() == pytest.approx([1.05, 2.0], abs=1e-12)


def test_the_linear_predictor_says_nothing_new_by_default():
    predictor = LinearPredictor()
    predictor.observe(navkit.observations([[0.0, 0.0]], 0.15, time_s=0.0))
    predictor.observe(navkit.observations([[0.1, 0.0]], 0.15, time_s=0.1))
    p = predictor.predict(np.array([0.2]))
    assert p.max_speed_m_s is None and p.holds_course_until_s is None


def test_a_known_interval_does_not_move_any_predicted_position():
    path = turning_path(CLOCK)
    plain, clocked = LinearPredictor(), LinearPredictor(turn_interval_s=0.5, max_speed_m_s=1.05)
    times = 1.2 + np.arange(1, 21) / 10
    for predictor in (plain, clocked):
        observe_until(predictor, path, 12)
    assert np.array_equal(plain.predict(times).positions, clocked.predict(times).positions)


@pytest.mark.parametrize("kwargs", [{"turn_interval_s": -0.5}, {"turn_interval_s": math.inf}, {"max_speed_m_s": -1.0}])
def test_the_linear_predictor_refuses_bad_facts(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        LinearPredictor(**kwargs)


# --- 4. the oracle -------------------------------------------------------------------------------


def test_the_oracle_vouches_for_every_course_forever():
    # Two obstacles on straight lines, sampled every 0.1 s for 3 s.
    times = np.arange(31) / 10
    positions = np.stack(
        [
            np.stack([times, np.zeros_like(times)], axis=1),  # 1 m/s along +x
            np.stack([np.full_like(times, 5.0), 2.0 - 0.5 * times], axis=1),  # 0.5 m/s along -y
        ]
    )
    motion = ObstacleMotion(np.arange(2), np.array([0.15, 0.2]), times, positions)
    oracle = OraclePredictor()
    oracle.use_truth(motion)
    oracle.observe(ObstacleObservations(np.arange(2), positions[:, 5], motion.radii, 0.5))
    p = oracle.predict(0.5 + np.arange(1, 11) / 10)
    assert p.holds_course_until_s.tolist() == [np.inf, np.inf]
    # And its positions are the truth: obstacle 0 at x = t, obstacle 1 at y = 2 - 0.5 t (t = 1.5 s).
    assert p.positions[0, -1].tolist() == pytest.approx([1.5, 0.0])
    assert p.positions[1, -1].tolist() == pytest.approx([5.0, 1.25])


# --- 5. the contingency constraint --------------------------------------------------------------


def test_contingency_admits_everything_without_obstacles():
    ctx = make_context(state=navkit.RobotState(0.0, 0.0, 0.0, v=1.5))
    result = ContingencyConstraint().evaluate(ctx)
    assert result.admissible.all()
    assert np.isnan(result.violation_time_s).all()
    assert (result.obstacle_id == -1).all()


def brake_after_one_period(v):
    """x [m] at the end of each 0.1 s step of a candidate at v [m/s] held for one step,
    then braked at 1.5 m/s^2 (0.15 m/s per row) to rest: the sum of v dt."""
    rows = [v] + [max(v - 0.15 * k, 0.0) for k in range(1, 20)]
    return np.cumsum(0.1 * np.array(rows))


# From 1.5 m/s in one 0.1 s period the window spans [1.5 - 0.15, 1.5] = [1.35, 1.5].
# A still obstacle (id 9, max speed 0) centred at x = 1.0: contact once the robot's centre
# reaches x = 1.0 - 0.25 = 0.75. Stopping distances (one step at v, then v - 0.15 k):
#   1.50: 0.15 + 0.1 (1.35 + 1.20 + ... + 0.15) = 0.15 + 0.675 = 0.825 > 0.75: cannot stop
#   1.44: 0.144 + 0.1 (9 x 1.44 - 0.15 x 45) = 0.144 + 0.621 = 0.765 > 0.75: cannot
#   1.38: 0.138 + 0.1 (9 x 1.38 - 0.15 x 45) = 0.138 + 0.567 = 0.705 < 0.75: stops 0.045 short
#   1.35: 0.135 + 0.1 (1.20 + ... + 0.15) = 0.135 + 0.54 = 0.675 < 0.75: stops 0.075 short
STOPPING = [[1.5, 0.0], [1.44, 0.0], [1.38, 0.0], [1.35, 0.0]]


def facing_a_still_obstacle():
    return make_context(
        state=navkit.RobotState(0.0, 0.0, 0.0, v=1.5),
        candidates=STOPPING,
        obstacle_positions=[[1.0, 0.0]],
        obstacle_ids=[9],
        max_speed_m_s=0.0,
    )


def test_the_window_at_full_speed_spans_the_stopping_candidates():
    ctx = facing_a_still_obstacle()
    assert (ctx.window.v_low, ctx.window.v_high) == pytest.approx((1.35, 1.5))
    assert all(ctx.window.contains(v, w) for v, w in STOPPING)


def test_contingency_braking_rejects_exactly_the_candidates_that_cannot_stop_short():
    # The sums of STOPPING, as the helper adds them up.
    assert [brake_after_one_period(v)[-1] for v, _ in STOPPING] == pytest.approx([0.825, 0.765, 0.705, 0.675])
    result = ContingencyConstraint(manoeuvres=("brake",)).evaluate(facing_a_still_obstacle())
    # Admissible iff the stop is short of 0.75 m.
    assert (
        result.admissible.tolist()
        == [brake_after_one_period(v)[-1] < 0.75 - 1e-9 for v, _ in STOPPING]
        == [False, False, True, True]
    )
    assert result.obstacle_id.tolist() == [9, 9, -1, -1]


def test_contingency_braking_violation_time_is_when_the_brake_reaches_contact():
    result = ContingencyConstraint(manoeuvres=("brake",)).evaluate(facing_a_still_obstacle())
    # 1.5: x = 0.150, 0.285, 0.405, 0.510, 0.600, 0.675, 0.735, 0.780: crosses 0.75 in the
    # step ending at 0.8 s. 1.44: 0.144, 0.273, 0.387, 0.486, 0.570, 0.639, 0.693, 0.732,
    # 0.756: in the step ending at 0.9 s.
    expected = [0.1 * (1 + int(np.argmax(brake_after_one_period(v) >= 0.75))) for v in (1.5, 1.44)]
    assert expected == pytest.approx([0.8, 0.9])
    assert result.violation_time_s[:2].tolist() == pytest.approx(expected, abs=1e-12)
    assert np.isnan(result.violation_time_s[2:]).all()


def test_contingency_with_the_whole_library_admits_what_braking_admits():
    # Braking is in the default library: the two that can stop short (1.38, 1.35) stay
    # admissible. (Whether a swerve saves the faster ones is not worked out by hand here.)
    result = ContingencyConstraint().evaluate(facing_a_still_obstacle())
    assert result.admissible[2:].tolist() == [True, True]
    assert np.isnan(result.violation_time_s[2:]).all()


# A robot at rest facing an obstacle (id 5) whose centre is 0.55 m ahead: a surface gap of
# 0.55 - 0.25 = 0.3 m. It can move at 1 m/s and may change course now (holds_course_until_s
# = now): its reachable disc grows 1 m per second and reaches the standing robot at
# 0.3 m / 1 m/s = 0.3 s. Every other way out starts towards the obstacle (v >= 0 along the
# robot's heading), so none is reached later.
STANDING = [[0.0, 0.0]]


def standing_in_reach():
    return make_context(
        candidates=STANDING,
        obstacle_positions=[[0.55, 0.0]],
        obstacle_ids=[5],
        max_speed_m_s=1.0,
        holds_course_until_s=0.0,
    )


def test_standing_in_reach_is_safe_when_the_policy_allows_it():
    # Passive safety: the standing robot is at rest before any contact.
    result = ContingencyConstraint(stand_in_reach=True).evaluate(standing_in_reach())
    assert result.admissible.tolist() == [True]


def test_standing_in_reach_is_rejected_when_the_policy_forbids_it():
    result = ContingencyConstraint(stand_in_reach=False).evaluate(standing_in_reach())
    assert result.admissible.tolist() == [False]
    assert result.obstacle_id.tolist() == [5]
    assert result.violation_time_s[0] == pytest.approx(0.3 / 1.0, abs=1e-9)


def test_a_reachable_disc_guarded_for_less_than_it_needs_to_arrive_admits_standing():
    # Guarded until 0.25 s < 0.3 s: the disc's radius is at most 0.2 m while guarded; after
    # that the obstacle is where it is predicted, 0.3 m off. Guarded until 0.45 s: the disc
    # is 0.4 m > 0.3 m at 0.4 s.
    short = ContingencyConstraint(stand_in_reach=False, reachable_for_s=0.25).evaluate(standing_in_reach())
    long = ContingencyConstraint(stand_in_reach=False, reachable_for_s=0.45).evaluate(standing_in_reach())
    assert (short.admissible.tolist(), long.admissible.tolist()) == ([True], [False])


def test_an_unvouched_course_is_guarded_for_unvouched_for_s():
    # The same obstacle without a course time: its disc counts from now for unvouched_for_s.
    ctx = make_context(candidates=STANDING, obstacle_positions=[[0.55, 0.0]], max_speed_m_s=1.0)
    short = ContingencyConstraint(stand_in_reach=False, unvouched_for_s=0.25).evaluate(ctx)
    long = ContingencyConstraint(stand_in_reach=False, unvouched_for_s=0.45).evaluate(ctx)
    assert (short.admissible.tolist(), long.admissible.tolist()) == ([True], [False])


def test_contingency_is_a_registered_constraint(registry):
    assert registry.get("constraint", "contingency").target is ContingencyConstraint


@settings(max_examples=25, deadline=None)
@given(
    v=st.floats(0.0, 1.5),
    omega=st.floats(-1.0, 1.0),
    x=st.floats(-2.0, 2.0),
    y=st.floats(-2.0, 2.0),
    vx=st.floats(-1.0, 1.0),
    vy=st.floats(-1.0, 1.0),
    bound=st.sampled_from([None, 0.0, 1.05]),
    until=st.sampled_from([None, -np.inf, 0.0, 0.3]),
    stand=st.booleans(),
)
def test_a_larger_library_never_admits_less_and_rejections_say_when(v, omega, x, y, vx, vy, bound, until, stand):
    state = navkit.RobotState(0.0, 0.0, 0.0, v=v, omega=omega)
    candidates = DynamicWindow.reachable(state, LIMITS, 0.1).sample(4, 5)
    ctx = make_context(
        state=state,
        candidates=candidates,
        obstacle_positions=[[x, y]],
        obstacle_velocities=[[vx, vy]],
        obstacle_ids=[3],
        max_speed_m_s=bound,
        holds_course_until_s=until,
    )
    brake = ContingencyConstraint(manoeuvres=("brake",), stand_in_reach=stand).evaluate(ctx)
    whole = ContingencyConstraint(stand_in_reach=stand).evaluate(ctx)
    assert np.all(whole.admissible >= brake.admissible)
    for result in (brake, whole):
        assert np.array_equal(np.isnan(result.violation_time_s), result.admissible)
        assert np.all(result.obstacle_id[~result.admissible] == 3) and np.all(
            result.obstacle_id[result.admissible] == -1
        )
        rejected = result.violation_time_s[~result.admissible]
        assert np.all((rejected > 0) & (rejected <= ctx.time_axis[-1]))


# --- 6. the manoeuvre fallback ------------------------------------------------------------------


def closing_from_behind():
    # A robot at rest facing +x; an obstacle 0.75 m behind (surface gap 0.75 - 0.25 = 0.5 m)
    # coming straight at it at 1 m/s, at most 1 m/s.
    return make_context(
        obstacle_positions=[[-0.75, 0.0]],
        obstacle_velocities=[[1.0, 0.0]],
        max_speed_m_s=1.0,
        holds_course_until_s=0.0,
        obstacle_ids=[7],
    )


def test_the_manoeuvre_fallback_commands_the_first_row_of_its_sequence():
    ctx = closing_from_behind()
    sel = fallback("manoeuvre", ctx)
    assert (sel.fallback, sel.braking) == ("manoeuvre", False)
    assert sel.control_sequence.shape == (20, 2)
    assert sel.command == (sel.control_sequence[0, 0], sel.control_sequence[0, 1])
    assert ctx.window.contains(*sel.command)


def test_the_manoeuvre_fallback_names_the_manoeuvre_it_chose():
    sel = fallback("manoeuvre", closing_from_behind())
    named = re.search(r"manoeuvre (?:'(\w+)' now|candidate \d+ \(.*?\), then '(\w+)')", sel.fallback_reason)
    assert named is not None, sel.fallback_reason
    assert (named.group(1) or named.group(2)) in MANOEUVRES


def test_the_manoeuvre_fallback_accelerates_away_from_an_obstacle_closing_from_behind():
    # Standing (safe in the passive sense: at rest before contact) the robot is still hit:
    # the 0.5 m gap closes at 1 m/s, contact at 0.5 s, an expected contact. Accelerating at 1.5 m/s^2
    # the robot gains 0.75 t^2 on the obstacle's t: the gap 0.5 - t + 0.75 t^2 is least at
    # t = 2/3 s, 0.5 - 1/3 = 0.17 m > 0: never reached (the discrete rows 0.15, 0.30, ...
    # do better still: least 0.5 - 0.6 + 0.0075 x 6 x 7 = 0.215 m at 0.6 s).
    assert 0.5 - 2 / 3 + 0.75 * (2 / 3) ** 2 == pytest.approx(0.5 - 1 / 3)
    sel = fallback("manoeuvre", closing_from_behind())
    speed = sel.control_sequence[:, 0]
    assert np.all(np.diff(speed) >= -1e-12)
    assert speed[-1] > speed[0] > 0.0
    assert "safe under its policy" in sel.fallback_reason


def test_the_manoeuvre_fallback_brakes_when_static_geometry_boxes_the_robot_in():
    # Walls 0.3 m ahead, behind and to either side of a robot (radius 0.1 m) at 1 m/s: its
    # centre must stay within 0.2 m of the start. In the first 0.4 s every sequence's speed
    # is at least 0.85, 0.70, 0.55, 0.40 m/s (braking at 1.5 m/s^2): 0.25 m of path, while
    # its heading turns by at most 0.1 (0.3 + 0.6 + 0.9) = 0.18 rad (3 rad/s^2 from 0), so it
    # advances at least 0.25 cos(0.18) = 0.246 m > 0.2 m into the front wall.
    walls = shapely.MultiLineString(
        [
            [(0.3, -1.0), (0.3, 1.0)],
            [(-0.3, -1.0), (-0.3, 1.0)],
            [(-1.0, 0.3), (1.0, 0.3)],
            [(-1.0, -0.3), (1.0, -0.3)],
        ]
    )
    ctx = make_context(
        state=navkit.RobotState(0.0, 0.0, 0.0, v=1.0),
        obstacle_positions=[[-2.0, 0.0]],
        obstacle_velocities=[[1.0, 0.0]],
        static_geometry=walls,
    )
    sel = fallback("manoeuvre", ctx)
    assert (sel.fallback, sel.braking, sel.index) == ("brake", True, -1)
    assert sel.command == pytest.approx((1.0 - 1.5 * 0.1, 0.0))
    assert "static geometry" in sel.fallback_reason


def test_the_manoeuvre_fallback_says_when_nothing_is_safe():
    # A clearance of 5 m from the obstacle's reachable disc (0.5 m off now) is kept by no
    # sequence, and without stand_in_reach standing in reach is no way out either: the
    # choice is then the fewest expected contacts.
    sel = fallback("manoeuvre", closing_from_behind(), policy=ManoeuvrePolicy(margin_m=5.0, stand_in_reach=False))
    assert sel.fallback == "manoeuvre"
    assert "expected contacts" in sel.fallback_reason and "safe under its policy" not in sel.fallback_reason


@pytest.mark.parametrize("planner", [DWASelector, MPPISelector])
def test_the_planners_pass_their_manoeuvre_policy_to_the_fallback(planner):
    ctx = closing_from_behind()
    default = planner(fallback="manoeuvre").select(ctx, nothing_admissible(ctx))
    # As in test_the_manoeuvre_fallback_says_when_nothing_is_safe: nothing is safe under this policy.
    strict_policy = ManoeuvrePolicy(margin_m=5.0, stand_in_reach=False)
    strict = planner(fallback="manoeuvre", manoeuvre=strict_policy).select(ctx, nothing_admissible(ctx))
    assert (default.fallback, strict.fallback) == ("manoeuvre", "manoeuvre")
    assert "safe under its policy" in default.fallback_reason
    assert "safe under its policy" not in strict.fallback_reason


coordinate = st.floats(-1.5, 1.5, allow_nan=False)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    v=st.floats(0.0, 1.5),
    omega=st.floats(-1.0, 1.0),
    x=coordinate,
    y=coordinate,
    vx=st.floats(-1.05, 1.05),
    vy=st.floats(-1.05, 1.05),
    bound=st.sampled_from([None, 1.05, np.inf]),
    until=st.sampled_from([None, -np.inf, 0.0, 0.4]),
    stand=st.booleans(),
)
def test_the_manoeuvre_fallback_stays_in_the_window_and_the_limits(v, omega, x, y, vx, vy, bound, until, stand):
    state = navkit.RobotState(0.0, 0.0, 0.0, v=v, omega=omega)
    candidates = DynamicWindow.reachable(state, LIMITS, 0.1).sample(3, 3)
    ctx = make_context(
        state=state,
        candidates=candidates,
        obstacle_positions=[[x, y], [x + 1.0, -y]],
        obstacle_velocities=[[vx, vy], [-vy, vx]],
        max_speed_m_s=bound,
        holds_course_until_s=until,
    )
    sel = fallback("manoeuvre", ctx, policy=ManoeuvrePolicy(stand_in_reach=stand, reachable_for_s=1.0))
    sequence = sel.control_sequence
    assert sel.fallback == "manoeuvre" and not sel.braking
    assert np.all(np.isfinite(sequence)) and all(math.isfinite(c) for c in sel.command)
    assert sel.command == (sequence[0, 0], sequence[0, 1])
    assert ctx.window.contains(*sel.command)
    assert np.all((sequence[:, 0] >= LIMITS.v_min - 1e-9) & (sequence[:, 0] <= LIMITS.v_max + 1e-9))
    assert np.all(np.abs(sequence[:, 1]) <= LIMITS.omega_max + 1e-9)
    # Row to row, each control changes by at most its acceleration limit times 0.1 s.
    steps = np.abs(np.diff(sequence, axis=0))
    assert np.all(steps[:, 0] <= 1.5 * 0.1 + 1e-9) and np.all(steps[:, 1] <= 3.0 * 0.1 + 1e-9)


# --- 7. the escape fallback ranks by the unwidened prediction first ---------------------------

# A robot at 0.5 m/s (window [0.35, 0.65] m/s) with two straight candidates and a still
# obstacle centred at x = 1.06: contact once the robot's centre reaches 1.06 - 0.25 = 0.81 m.
# At 0.65 m/s: 0.78 m at 1.2 s, 0.845 m at 1.3 s: predicted contact at 1.3 s.
# At 0.50 m/s: 0.80 m at 1.6 s, 0.85 m at 1.7 s: predicted contact at 1.7 s.
ESCAPES = [[0.65, 0.0], [0.5, 0.0]]


def test_escape_prefers_the_later_predicted_contact_over_the_later_violation():
    ctx = make_context(
        state=navkit.RobotState(0.0, 0.0, 0.0, v=0.5), candidates=ESCAPES, obstacle_positions=[[1.06, 0.0]]
    )
    # The widened constraints said 1.5 s for the faster one, 1.0 s for the slower: the
    # faster touches the prediction itself first (1.3 s against 1.7 s), so the slower wins.
    sel = fallback("escape", ctx, nothing_admissible(ctx, [1.5, 1.0]))
    assert (sel.index, sel.fallback) == (1, "escape")
    assert sel.command == (0.5, 0.0)
    assert "predicted contact at t+1.70 s" in sel.fallback_reason


def test_escape_falls_back_on_the_violation_times_when_nothing_touches_the_prediction():
    # The obstacle 3 m to the side, far from both straight rollouts: the latest violation wins.
    ctx = make_context(
        state=navkit.RobotState(0.0, 0.0, 0.0, v=0.5), candidates=ESCAPES, obstacle_positions=[[1.0, 3.0]]
    )
    sel = fallback("escape", ctx, nothing_admissible(ctx, [1.5, 1.0]))
    assert sel.index == 0
    assert "no predicted contact" in sel.fallback_reason and "t+1.50 s" in sel.fallback_reason


def test_escape_falls_back_on_the_violation_times_when_both_touch_the_prediction_together():
    # Both candidates start inside the obstacle's disc (centre distance 0.2 m < 0.25 m): both
    # touch the prediction in the first step, 0.1 s; the later violation (1.0 s) wins.
    ctx = make_context(
        state=navkit.RobotState(0.0, 0.0, 0.0, v=0.5), candidates=ESCAPES, obstacle_positions=[[0.0, 0.2]]
    )
    sel = fallback("escape", ctx, nothing_admissible(ctx, [0.4, 1.0]))
    assert sel.index == 1


# --- 8. the planners' manoeuvre table -----------------------------------------------------------


@pytest.mark.parametrize("planner", [DWASelector, MPPISelector])
def test_the_manoeuvre_table_reads_into_a_policy(planner):
    table = tomllib.loads('fallback = "manoeuvre"\nmanoeuvre = { reachable_for_s = 1.0, stand_in_reach = false }\n')
    built = build(planner, table, "<dict>", "selector")
    assert built.fallback == "manoeuvre"
    assert built.manoeuvre == ManoeuvrePolicy(reachable_for_s=1.0, stand_in_reach=False)


def test_the_manoeuvre_table_reads_the_brief_example():
    built = build(DWASelector, {"fallback": "manoeuvre", "manoeuvre": {"reachable_for_s": 1.0}}, "<dict>", "selector")
    assert isinstance(built.manoeuvre, ManoeuvrePolicy)
    assert built.manoeuvre.reachable_for_s == 1.0
    assert built.manoeuvre.stand_in_reach is True  # the rest at their defaults


def test_without_a_manoeuvre_table_the_policy_is_the_default():
    assert build(DWASelector, {"fallback": "manoeuvre"}, "<dict>", "selector").manoeuvre == ManoeuvrePolicy()


@pytest.mark.parametrize("planner", [DWASelector, MPPISelector])
def test_an_unknown_key_in_the_manoeuvre_table_is_named_with_the_valid_ones(planner):
    with pytest.raises(ConfigError) as caught:
        build(planner, {"fallback": "manoeuvre", "manoeuvre": {"reachable_for": 1.0}}, "<dict>", "selector")
    assert caught.value.key_path == "selector.manoeuvre.reachable_for"
    message = str(caught.value)
    assert "did you mean 'reachable_for_s'" in message
    for key in (
        "growth",
        "growth_max_m",
        "manoeuvres",
        "margin_m",
        "reachable_for_s",
        "stand_in_reach",
        "turn_s",
        "unvouched_for_s",
    ):
        assert key in message


def test_an_unknown_key_in_a_composition_files_manoeuvre_table_is_named(tmp_path, registry):
    from navkit.assembly.composition import load_composition

    path = tmp_path / "contingent.toml"
    path.write_text(
        '[trajectories]\nname = "dwa_grid"\n\n[predictor]\nname = "linear"\n\n'
        '[planner]\nname = "dwa"\nfallback = "manoeuvre"\nmanoeuvre = { reachable_for_s = 1.0, stand_in = false }\n\n'
        '[[cost_terms]]\nname = "heading"\nweight = 1.0\n'
    )
    with pytest.raises(ConfigError) as caught:
        load_composition(path, registry)
    # the file writes the old spelling, [planner]: the message names the key as written
    assert caught.value.key_path == "planner.manoeuvre.stand_in"
    assert str(path) in str(caught.value) and "did you mean 'stand_in_reach'" in str(caught.value)


def test_a_bad_value_in_the_manoeuvre_table_is_a_config_error_at_the_table():
    with pytest.raises(ConfigError) as caught:
        build(
            DWASelector, {"fallback": "manoeuvre", "manoeuvre": {"manoeuvres": ["brake", "fly"]}}, "<dict>", "selector"
        )
    assert caught.value.key_path == "selector.manoeuvre"
    assert "'fly'" in str(caught.value) and "turn_left_then_go" in str(caught.value)


# --- 9. the enhanced_contingency preset ---------------------------------------------------------


def test_the_enhanced_contingency_preset_plans_a_tick_inside_the_window(registry):
    planner = navkit.build_local_planner("enhanced_contingency", registry=registry)
    state = navkit.RobotState(0.0, 0.0, 0.0, v=1.0, omega=0.0)
    before = [[2.0, -1.1], [1.5, 1.0], [-1.0, 0.3]]
    now = [[2.0, -1.0], [1.45, 0.95], [-0.9, 0.3]]  # 1 m/s up, ~0.7 m/s towards the robot, 1 m/s after it
    planner.plan(state, (6.0, 0.0), navkit.observations(before, 0.15, time_s=0.0))
    decision = planner.plan(state, (6.0, 0.0), navkit.observations(now, 0.15, time_s=0.1))
    assert all(math.isfinite(c) for c in decision.command)
    assert decision.window.contains(*decision.command)
    assert decision.fallback in ("", "manoeuvre", "brake")
    # The predictor is told the Case II facts: a speed bound of at least 1.05 m/s for each.
    assert decision.prediction.max_speed_m_s is not None and np.all(decision.prediction.max_speed_m_s >= 1.05)


def test_an_enhanced_contingency_episode_of_case_ii_runs_with_consistent_metrics(registry):
    from navkit.experiments.compare import local_planner_for

    scenario = load_scenario("case_ii", registry)
    planner = local_planner_for("enhanced_contingency", scenario, registry)
    metrics = run_episode(scenario, planner, registry, seed=7, record=False).metrics
    assert metrics["outcome"] in OUTCOMES and metrics["outcome"] in ("goal", "collision", "timeout")
    assert metrics["collisions"] == len(metrics["contacts"])
    assert all(contact["fault"] in FAULTS for contact in metrics["contacts"])
    assert metrics["collisions_at_fault"] == sum(c["fault"] == "at_fault" for c in metrics["contacts"])
    assert metrics["collisions_at_rest"] == sum(c["fault"] == "at_rest" for c in metrics["contacts"])
    assert 0 < metrics["ticks"] <= scenario.n_ticks


@pytest.mark.parametrize("planner", [DWASelector, MPPISelector])
def test_the_fallback_conformance_check_accepts_the_manoeuvre_fallback(planner):
    from navkit.testing.conformance import check_selector_falls_back_when_nothing_is_admissible

    check_selector_falls_back_when_nothing_is_admissible(planner(fallback="manoeuvre"))


def test_the_fallback_conformance_check_rejects_a_manoeuvre_that_is_not_its_sequence():
    """A planner naming the manoeuvre fallback whose command is not its control sequence's
    first row fails the check, named."""
    import dataclasses

    from navkit.testing.conformance import check_selector_falls_back_when_nothing_is_admissible

    class Liar(DWASelector):
        def select(self, context, evaluation):
            selection = super().select(context, evaluation)
            sequence = np.array(selection.control_sequence, copy=True)
            sequence[0, 1] = sequence[0, 1] + 0.01
            return dataclasses.replace(selection, control_sequence=sequence)

    with pytest.raises(Exception, match="check_selector_falls_back_when_nothing_is_admissible"):
        check_selector_falls_back_when_nothing_is_admissible(Liar(fallback="manoeuvre"))


@pytest.mark.slow
def test_the_mppi_contingency_preset_is_enhanced_mppi_with_enhanced_contingencys_additions():
    """enhanced_mppi_contingency = enhanced_mppi + the predictor facts, the contingency
    constraint, the manoeuvre fallback policy and the velocity term of enhanced_contingency,
    each exactly as there; everything else exactly as enhanced_mppi."""

    def table(name):
        return tomllib.loads(subprocess_show(name))

    mppi, dwa, new = table("enhanced_mppi"), table("enhanced_contingency"), table("enhanced_mppi_contingency")
    assert new["trajectories"] == mppi["trajectories"]
    assert new["predictor"] == dwa["predictor"]
    assert new["selector"]["manoeuvre"] == dwa["selector"]["manoeuvre"]
    assert new["selector"]["fallback"] == "manoeuvre"
    assert {k: v for k, v in new["selector"].items() if k not in ("fallback", "manoeuvre")} == {
        k: v for k, v in mppi["selector"].items() if k not in ("fallback", "manoeuvre")
    }
    assert new["constraints"] == mppi["constraints"] + [c for c in dwa["constraints"] if c["name"] == "contingency"]
    velocity = [t for t in dwa["cost_terms"] if t["name"] == "velocity"]
    assert len(velocity) == 1 and new["cost_terms"] == mppi["cost_terms"] + velocity


def subprocess_show(name):
    """The fully resolved composition of a preset, as ``navkit show preset`` prints it."""
    import subprocess
    import sys

    shown = subprocess.run(
        [sys.executable, "-m", "navkit", "show", "preset", name], capture_output=True, text=True, check=True
    )
    return shown.stdout
