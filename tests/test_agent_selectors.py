"""The robot baselines of the field as selectors: ``orca`` and ``social_force``.

Each turns the velocity its crowd model gives the robot into a unicycle command inside
what the admissible candidates span (plugins/agent_selectors.py). The figures below come
from the geometry of the tick, not from the code's output: free space gives the
preferred velocity toward the goal, so the command is the window's edge toward it; an
obstacle coming head-on must bend ORCA's velocity off the straight line.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import navkit
from conftest import require_extra
from navkit.errors import ConfigError
from navkit.plugin import CandidateEvaluation, DynamicWindow, RobotLimits, RobotState
from navkit.testing import make_context
from navkit.testing.conformance import run_checks
from navkit_builtins.agent_selectors import OrcaSelector, SocialForceSelector, unicycle_command
from navkit_builtins.crowds import import_pysocialforce

SELECTORS = [OrcaSelector, SocialForceSelector]


@pytest.fixture(autouse=True)
def _crowd_extra():
    try:  # through navkit's import, which keeps pysocialforce's logging (and its ./file.log) quiet
        import_pysocialforce("social_force")
    except ConfigError:
        pass
    require_extra("pysocialforce", "crowd")
    require_extra("pyrvo", "crowd")


def evaluation(context, admissible=None) -> CandidateEvaluation:
    k = len(context.candidates)
    admissible = np.ones(k, dtype=bool) if admissible is None else admissible
    return CandidateEvaluation(("heading",), np.array([1.0]), np.linspace(0.0, 1.0, k)[None, :], admissible)


@pytest.mark.parametrize("selector", SELECTORS, ids=lambda cls: cls.name)
@pytest.mark.slow
def test_each_passes_the_conformance_suite(selector):
    outcomes = run_checks(selector())
    assert outcomes and all(outcome.passed for outcome in outcomes), [o for o in outcomes if not o.passed]


@pytest.mark.parametrize("selector", SELECTORS, ids=lambda cls: cls.name)
def test_in_free_space_it_drives_at_the_windows_top_speed_straight_at_the_goal(selector):
    # At rest facing the goal 5 m ahead: the preferred velocity is (v_max, 0), so the
    # command is the window's top speed, v + a dt = 0 + 1.5 x 0.1 = 0.15 m/s, and no turn.
    # (Social force: one step of 0.1 s from rest toward v_max with relaxation 0.5 s gives
    # less than the window allows, 1.5 x 0.1 / 0.5 = 0.3 m/s > 0.15: still the edge.)
    limits = RobotLimits()
    context = make_context(state=RobotState(0.0, 0.0, 0.0), goal=(5.0, 0.0), limits=limits)
    top = limits.linear_acceleration * 0.1
    selection = selector().select(context, evaluation(context))
    assert selection.index == -1 and not selection.braking and selection.fallback == ""
    assert selection.command == pytest.approx((top, 0.0), abs=1e-6)
    assert selection.control_sequence.shape == (len(context.time_axis), 2)


@pytest.mark.parametrize("selector", SELECTORS, ids=lambda cls: cls.name)
def test_a_goal_to_the_left_turns_it_left_at_the_windows_edge(selector):
    # Facing +x with the goal straight to the left (+y): the velocity's direction is 90
    # degrees off, so v (its component along the heading) is 0 and omega is the window's
    # most to the left, 0 + 3 x 0.1 = 0.3 rad/s.
    context = make_context(state=RobotState(0.0, 0.0, 0.0), goal=(0.0, 5.0))
    selection = selector().select(context, evaluation(context))
    window = context.window
    assert selection.command[0] == pytest.approx(window.v_low, abs=1e-6)
    assert selection.command[1] == pytest.approx(window.omega_high, abs=1e-6)


def test_orca_bends_off_the_straight_line_for_an_obstacle_coming_head_on():
    # Cruising at 1 m/s toward the goal, a walker 2 m ahead comes at 1 m/s: a collision
    # in under 1 s on the straight line, well inside ORCA's 5 s horizon. The free-space
    # answer is straight ahead (omega 0); ORCA must turn one way or the other.
    limits = RobotLimits()
    moving = RobotState(0.0, 0.0, 0.0, 1.0, 0.0)
    ahead = make_context(
        state=moving,
        goal=(8.0, 0.0),
        obstacle_positions=[[2.0, 0.02]],
        obstacle_velocities=[[-1.0, 0.0]],
        limits=limits,
    )
    free = make_context(state=moving, goal=(8.0, 0.0), limits=limits)
    assert OrcaSelector().select(free, evaluation(free)).command[1] == pytest.approx(0.0, abs=1e-6)
    dodge = OrcaSelector().select(ahead, evaluation(ahead)).command
    assert abs(dodge[1]) > 0.1


def test_the_command_keeps_to_what_the_admissible_candidates_span():
    context = make_context(state=RobotState(0.0, 0.0, 0.0, 0.5, 0.0), goal=(0.0, 5.0))
    admissible = (context.candidates[:, 1] <= 0.0) & (context.candidates[:, 0] <= 0.5)  # no left turns, slow
    v, omega = OrcaSelector().select(context, evaluation(context, admissible)).command
    assert omega == pytest.approx(0.0, abs=1e-9) and v <= 0.5 + 1e-12  # the goal is left: the edge of what is left


@pytest.mark.parametrize("selector", SELECTORS, ids=lambda cls: cls.name)
def test_with_nothing_admissible_it_falls_back_and_says_so(selector):
    context = make_context(obstacle_positions=[[0.3, 0.0]])
    nothing = np.zeros(len(context.candidates), dtype=bool)
    selection = selector(fallback="brake").select(context, evaluation(context, nothing))
    assert selection.fallback == "brake" and selection.braking and selection.command == context.window.brake()


@pytest.mark.parametrize(
    ("selector", "key", "value"),
    [
        (OrcaSelector, "time_horizon_s", 0.0),
        (OrcaSelector, "max_neighbors", 0),
        (OrcaSelector, "safety_space_m", -0.1),
        (SocialForceSelector, "relaxation_time_s", math.inf),
        (SocialForceSelector, "preferred_speed_m_s", 0.0),
    ],
)
def test_a_bad_parameter_is_refused_naming_it(selector, key, value):
    with pytest.raises(ValueError, match=key):
        selector(**{key: value})


@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(-5, 5),
    y=st.floats(-5, 5),
    theta=st.floats(-math.pi, math.pi),
    v=st.floats(0.0, 1.5),
    obstacles=st.lists(st.tuples(st.floats(-4, 4), st.floats(-4, 4), st.floats(-1, 1), st.floats(-1, 1)), max_size=6),
    which=st.sampled_from(SELECTORS),
)
def test_commands_stay_in_the_window_finite_and_repeat_exactly(x, y, theta, v, obstacles, which):
    state = RobotState(x, y, theta, v, 0.0)
    positions = [[ox, oy] for ox, oy, _, _ in obstacles]
    velocities = [[vx, vy] for _, _, vx, vy in obstacles]
    context = make_context(
        state=state,
        goal=(x + 3.0, y - 2.0),
        obstacle_positions=positions if obstacles else (),
        obstacle_velocities=velocities if obstacles else None,
    )
    first = which().select(context, evaluation(context))
    again = which().select(context, evaluation(context))
    assert np.isfinite(first.command).all()
    assert context.window.contains(*first.command)
    assert first.command == again.command


def test_unicycle_command_of_a_velocity_behind_the_robot_turns_without_driving():
    # A velocity straight behind: its component along the heading is negative, so v is
    # the lowest the window allows, and the turn is the window's edge (the error is pi).
    state = RobotState(0.0, 0.0, 0.0, 0.5, 0.0)
    context = make_context(state=state)
    window = DynamicWindow.reachable(state, RobotLimits(), 0.1)
    v, omega = unicycle_command(context, np.array([-1.0, 0.0]), np.ones(len(context.candidates), dtype=bool))
    assert v == pytest.approx(window.v_low) and abs(omega) == pytest.approx(window.omega_high)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["orca", "social_force"])
def test_the_preset_reaches_the_goal_of_an_empty_room_on_the_straight_line(preset):
    # Case I-1 has its obstacles; here the planner alone: the time to 5 m from rest is at
    # least the obstacle-free time, and the path is the straight line.
    planner = navkit.build_local_planner(preset)
    state, goal = RobotState(0.0, 0.0, 0.0), (5.0, 0.0)
    for tick in range(200):
        decision = planner.plan(state, goal, navkit.ObstacleObservations.empty(tick * 0.1), now_s=tick * 0.1)
        v, omega = decision.command
        x, y = state.x + v * 0.1 * math.cos(state.theta), state.y + v * 0.1 * math.sin(state.theta)
        state = RobotState(x, y, state.theta + omega * 0.1, v, omega)
        if math.hypot(goal[0] - state.x, goal[1] - state.y) < 0.2:
            break
    assert math.hypot(goal[0] - state.x, goal[1] - state.y) < 0.2 and abs(state.y) < 1e-6
