"""The output contracts are written once (navkit.plugin.contracts): the local planner, on
every tick, and the conformance suite, once, refuse and accept the same outputs.

Before they were one module, the two disagreed: the local planner let a rollout step run
1e-6 m past what the limits allow, the conformance suite 1e-9 m; and the suite measured a
turn without wrapping it, so a heading that crossed pi read as a turn of nearly 2 pi.
The figures below are derived by hand: a step of dt = 0.1 s at v_max = 1.5 m/s may move
0.15 m, and a turn rate of omega_max = 2.5 rad/s may turn 0.25 rad.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import navkit
from navkit.assembly.composition import composition_from_table
from navkit.errors import PluginError
from navkit.plugin import DynamicWindow, RobotLimits, RobotState, TrajectoryBatch, TrajectoryGenerator
from navkit.plugin.contracts import TOLERANCE, batch_problem, motion_problem, reachable_window
from navkit.plugin.rollout import rollout_time_axis
from navkit.testing.conformance import ConformanceError, check_trajectory_generator_moves_as_commanded

LIMITS = RobotLimits(v_max=1.5, omega_max=2.5)
AXIS = rollout_time_axis(1.0, 0.1)  # 10 steps of 0.1 s


def straight_batch(
    state: RobotState, overshoot_m: float, limits: RobotLimits = LIMITS, axis: np.ndarray = AXIS
) -> TrajectoryBatch:
    """One candidate at v_max straight ahead, whose first step is ``overshoot_m`` [m] longer
    than the first step's time at v_max allows; the rest of the rollout follows from there."""
    h = axis.shape[0]
    controls = np.tile([[limits.v_max, 0.0]], (1, h, 1))
    along = limits.v_max * axis + overshoot_m  # [m] along the heading, from the start
    c, s = math.cos(state.theta), math.sin(state.theta)
    trajectories = np.stack([state.x + along * c, state.y + along * s, np.full(h, state.theta)], axis=1)[None]
    window = DynamicWindow.whole_box(limits)
    return TrajectoryBatch(controls[:, 0].copy(), controls, trajectories, window)


class Overshooting(TrajectoryGenerator):
    """A generator whose first step runs ``overshoot_m`` past the limits."""

    name = "overshooting"
    acceleration_bounded = False

    def __init__(self, overshoot_m: float = 0.0) -> None:
        self.overshoot_m = overshoot_m

    def generate(self, request):
        return straight_batch(request.state, self.overshoot_m, request.limits, request.time_axis)


def local_planner(overshoot_m: float) -> navkit.LocalPlanner:
    registry = navkit.load_plugins(load_external=False).registry
    generator = type(
        "Overshooting", (Overshooting,), {"__init__": lambda self: Overshooting.__init__(self, overshoot_m)}
    )
    registry.add("trajectory_generator", generator, "test-plugin", None)
    table = {
        "trajectories": {"name": "overshooting", "horizon_s": 1.0, "step_s": 0.1},
        "predictor": {"name": "static"},
        "selector": {"name": "dwa"},
        "cost_terms": [{"name": "velocity", "weight": 1.0}],
    }
    return navkit.LocalPlanner(composition_from_table(table, registry), registry, LIMITS, 0.1)


def plan(planner: navkit.LocalPlanner) -> None:
    planner.plan(RobotState(0.0, 0.0, 0.0, 1.5, 0.0), (5.0, 0.0), navkit.observations(np.zeros((0, 2)), 0.1, 0.0))


@pytest.mark.parametrize("overshoot_m", [1e-7, 1e-3])
def test_a_step_past_the_limits_is_refused_by_the_planner_and_by_the_suite_alike(overshoot_m):
    # 1e-7 m: within the planner's old slack of 1e-6 m, beyond the suite's 1e-9 m.
    with pytest.raises(PluginError, match=r"trajectory 0 moves 0\.15\d* m and turns 0 rad in step 0"):
        plan(local_planner(overshoot_m))
    with pytest.raises(ConformanceError, match=r"request 0: trajectory 0 moves [\d.]+ m and turns 0 rad in step 0"):
        check_trajectory_generator_moves_as_commanded(Overshooting(overshoot_m))


def test_a_step_within_rounding_of_the_limits_is_accepted_by_both():
    overshoot_m = TOLERANCE / 10
    plan(local_planner(overshoot_m))
    check_trajectory_generator_moves_as_commanded(Overshooting(overshoot_m))


def test_a_heading_that_crosses_pi_is_a_small_turn_not_a_full_one():
    # From theta = pi - 0.1 turning left at omega_max = 2.5 rad/s for one 0.1 s step: the
    # heading reaches pi + 0.15, written wrapped as -pi + 0.15. The turn is 0.25 rad, the
    # limit exactly; the raw difference, -2 pi + 0.25, would read as 6.03 rad.
    state = RobotState(0.0, 0.0, math.pi - 0.1)
    axis = rollout_time_axis(0.1, 0.1)
    trajectories = np.array([[[0.0, 0.0, -math.pi + 0.15]]])
    assert motion_problem(trajectories, state, LIMITS, axis) is None
    too_far = np.array([[[0.0, 0.0, -math.pi + 0.15 + 1e-6]]])  # 1e-6 rad past the limit
    assert "turns 0.25 rad in step 0" in motion_problem(too_far, state, LIMITS, axis)


def test_the_light_checks_are_the_first_part_of_the_whole_contract():
    # A batch that breaks only the motion rule passes the light checks and fails the whole.
    state = RobotState(0.0, 0.0, 0.0, 1.5, 0.0)
    batch = straight_batch(state, 1e-3)
    reachable = reachable_window(state, LIMITS, 0.1, False)
    assert batch_problem(batch, state, LIMITS, reachable, AXIS, False, light=True) is None
    assert "more than the robot's limits allow" in batch_problem(batch, state, LIMITS, reachable, AXIS, False)
