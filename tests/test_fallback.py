"""When nothing is admissible: the escape fallback keeps the robot moving out of a moving
obstacle's way, never into static geometry, and brakes when walls box it in."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import navkit
from navkit.plugin.explanation import CandidateEvaluation
from navkit.plugin.fallback import fallback_selection
from navkit.testing import make_context

LIMITS = navkit.RobotLimits()


def nothing_admissible(context, violation_time_s, static_violation=None, obstacle_id=None):
    k = context.candidates.shape[0]
    return CandidateEvaluation(
        ("t",),
        np.array([1.0]),
        np.zeros((1, k)),
        np.zeros(k, dtype=bool),
        violation_time_s=np.asarray(violation_time_s, dtype=float),
        obstacle_id=np.full(k, 4) if obstacle_id is None else np.asarray(obstacle_id),
        static_violation=np.zeros(k, dtype=bool) if static_violation is None else np.asarray(static_violation),
    )


def escape(context, evaluation):
    k = context.candidates.shape[0]
    return fallback_selection("escape", context, evaluation, np.full((1, k), np.nan), np.full(k, np.nan))


CANDIDATES = [[0.5, 0.0], [0.5, 0.3], [0.5, -0.3]]


def test_escape_takes_the_latest_first_contact():
    ctx = make_context(candidates=CANDIDATES)
    sel = escape(ctx, nothing_admissible(ctx, [0.5, 1.2, 0.8]))
    assert (sel.index, sel.fallback, sel.braking) == (1, "escape", False)
    assert sel.command == (0.5, 0.3)
    assert "t+1.20 s (obstacle 4)" in sel.fallback_reason


def test_escape_never_picks_a_candidate_that_meets_static_geometry():
    ctx = make_context(candidates=CANDIDATES)
    # Candidate 1 is latest against the obstacles but runs into a wall.
    sel = escape(ctx, nothing_admissible(ctx, [0.5, 1.2, 0.8], static_violation=[False, True, False]))
    assert sel.index == 2


def test_escape_brakes_when_every_candidate_meets_static_geometry():
    state = navkit.RobotState(0.0, 0.0, 0.0, v=1.0, omega=0.0)
    ctx = make_context(state=state, candidates=CANDIDATES)
    sel = escape(ctx, nothing_admissible(ctx, [np.nan] * 3, static_violation=[True] * 3))
    # From 1 m/s the window's brake is 1 - 1.5 * 0.1 = 0.85 m/s, omega 0.
    assert (sel.index, sel.braking, sel.fallback) == (-1, True, "brake")
    assert sel.command == pytest.approx((0.85, 0.0))


def test_equally_late_contacts_go_to_the_shallowest_intrusion():
    # An obstacle 1 m ahead and 0.2 m to the left stays put. Every candidate is said to
    # violate at the same instant; turning right (omega = -0.3) passes it furthest away.
    ctx = make_context(candidates=CANDIDATES, obstacle_positions=[[1.0, 0.2]])
    sel = escape(ctx, nothing_admissible(ctx, [1.0, 1.0, 1.0]))
    assert sel.index == 2


# --- in the planner --------------------------------------------------------------------------


def test_a_robot_boxed_in_by_walls_still_brakes(registry):
    # Walls 0.3 m ahead and 0.3 m to either side of a robot (radius 0.1 m) driving at 1 m/s:
    # 0.2 m of room each way. Every rollout of the window [0.85, 1.15] m/s x [-0.3, 0.3]
    # rad/s covers that within its third step (0.26 m at 0.85 m/s) and meets a wall.
    walls = shapely.MultiLineString([[(0.3, -1.0), (0.3, 1.0)], [(-1.0, 0.3), (0.3, 0.3)], [(-1.0, -0.3), (0.3, -0.3)]])
    planner = navkit.build_local_planner("enhanced_map", registry=registry, static_geometry=walls)
    state = navkit.RobotState(0.0, 0.0, 0.0, v=1.0, omega=0.0)
    # A walker behind the robot makes the surroundings dynamic: still, the walls decide.
    planner.plan(state, (5.0, 0.0), navkit.observations([[-1.0, 0.0]], 0.15, time_s=-0.1))
    decision = planner.plan(state, (5.0, 0.0), navkit.observations([[-0.9, 0.0]], 0.15, time_s=0.0))
    assert not decision.explanation.admissible.any()
    assert (decision.fallback, decision.braking) == ("brake", True)
    assert decision.command == pytest.approx((0.85, 0.0))
    assert "static geometry" in decision.explanation.fallback_reason


@pytest.mark.slow
def test_a_walker_that_does_not_yield_is_evaded(registry):
    from navkit.experiments.compare import compare

    # The shipped head_on scenario: a walker at 1 m/s straight down the robot's path. The
    # enhanced planner as it was (braking when nothing is admissible) slows to a stop in
    # the walker's way and is run over; enhanced_safe swerves and arrives untouched.
    brake = str(Path(__file__).resolve().parent.parent / "docs" / "reproduction" / "enhanced_brake.toml")
    planners = compare("head_on", ["enhanced_safe", brake], trials=1).results["planners"]
    assert planners["enhanced_brake"]["episodes"][0]["outcome"] == "collision"
    safe = planners["enhanced_safe"]["episodes"][0]
    assert safe["outcome"] == "goal" and safe["collisions"] == 0 and safe["min_clearance_m"] > 0


# --- the command stays in the window --------------------------------------------------------

coordinate = st.floats(-1.0, 1.0, allow_nan=False)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(
    x=coordinate,
    y=coordinate,
    v=st.floats(0.0, 1.5),
    omega=st.floats(-1.0, 1.0),
    vx=st.floats(-1.0, 1.0),
    vy=st.floats(-1.0, 1.0),
    radius=st.floats(0.1, 0.6),
)
def test_escape_commands_stay_in_the_window_and_limits(registry, x, y, v, omega, vx, vy, radius):
    # An obstacle within a metre of the robot, moving anyhow: whether or not anything is
    # admissible, the command lies in the window and the limits, and is never NaN.
    planner = navkit.build_local_planner("enhanced", registry=registry)
    state = navkit.RobotState(0.0, 0.0, 0.0, v=v, omega=omega)
    planner.plan(state, (5.0, 0.0), navkit.observations([[x - 0.1 * vx, y - 0.1 * vy]], radius, time_s=-0.1))
    decision = planner.plan(state, (5.0, 0.0), navkit.observations([[x, y]], radius, time_s=0.0))
    c_v, c_omega = decision.command
    assert math.isfinite(c_v) and math.isfinite(c_omega)
    assert decision.window.contains(c_v, c_omega)
    assert LIMITS.v_min <= c_v <= LIMITS.v_max and abs(c_omega) <= LIMITS.omega_max
    assert (decision.fallback != "") == (not decision.explanation.admissible.any())
