"""The mppi planner: it steers round what it is about to hit, is reproducible from its
seed, carries its solution from tick to tick and forgets it per episode, prices
violations instead of dropping samples, and falls back like dwa when every sample is
rejected."""

from __future__ import annotations

import math

import numpy as np
import pytest

import navkit
from navkit.assembly.composition import composition_from_table
from navkit.plugin.explanation import CandidateEvaluation
from navkit.testing import make_context
from navkit_builtins.selectors import MPPISelector, control_effort

NOTHING = np.zeros((0, 2))


def drive(planner: navkit.LocalPlanner, ticks: int, obstacles=NOTHING, radius=0.3, state=None, goal=(6.0, 0.0)):
    """Run ``planner`` for ``ticks`` ticks of 0.1 s from ``state``, moving the robot by each
    command (move, then turn), with still obstacles; the states and decisions."""
    state = state or navkit.RobotState(0.0, 0.0, 0.0, 0.8, 0.0)
    states, decisions = [state], []
    for i in range(ticks):
        decision = planner.plan(state, goal, navkit.observations(obstacles, radius, time_s=0.1 * i))
        v, omega = decision.command
        state = navkit.RobotState(
            state.x + v * 0.1 * math.cos(state.theta),
            state.y + v * 0.1 * math.sin(state.theta),
            state.theta + omega * 0.1,
            v,
            omega,
        )
        states.append(state)
        decisions.append(decision)
    return states, decisions


STRAIGHT_IS_BEST = {
    # Heading and speed alone: driving straight at full speed would be the best sample, so
    # only the collision constraint's violation cost can make the planner turn.
    "trajectories": {"name": "mppi_sampler", "samples": 500},
    "predictor": {"name": "static"},
    "selector": {"name": "mppi"},
    "constraints": [{"name": "collision"}],
    "cost_terms": [{"name": "heading", "weight": 1.0}, {"name": "velocity", "weight": 1.0}],
}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_obstacle_dead_ahead_is_steered_round(seed):
    # A still disc of radius 0.3 m, 1.5 m dead ahead of a robot (radius 0.1 m) driving at
    # 0.8 m/s to a goal 6 m ahead: held straight, the robot touches it within
    # (1.5 - 0.4) / 0.8 = 1.4 s. Contact is a centre distance of 0.4 m.
    obstacle = np.array([[1.5, 0.0]])
    registry = navkit.load_plugins().registry
    planner = navkit.LocalPlanner(
        composition_from_table(STRAIGHT_IS_BEST, registry), registry, navkit.RobotLimits(), 0.1
    )
    planner.reset(seed=seed)
    states, decisions = drive(planner, 60, obstacle)
    centre = np.array([[s.x, s.y] for s in states])
    assert (np.hypot(*(centre - obstacle[0]).T) - 0.4).min() > 0.0
    # It turns away within the first second, passes the obstacle on one side (beside it,
    # more than the contact distance off the line), and gets beyond it to the goal.
    assert max(abs(d.command[1]) for d in decisions[:10]) > 0.2
    beside = np.argmin(np.abs(centre[:, 0] - 1.5))
    assert abs(centre[beside, 1]) > 0.4
    assert centre[-1, 0] > 5.0
    assert not any(d.fallback for d in decisions)


def test_the_same_seed_gives_the_same_commands_and_another_seed_others():
    obstacle = np.array([[1.5, 0.2]])
    runs = {}
    for label, seed in (("a", 5), ("b", 5), ("c", 6)):
        planner = navkit.build_local_planner("enhanced_mppi")
        planner.reset(seed=seed)
        runs[label] = [d.command for d in drive(planner, 15, obstacle)[1]]
    assert runs["a"] == runs["b"]
    assert runs["a"] != runs["c"]


def test_reset_forgets_the_solution_so_an_episode_replays_exactly():
    planner = navkit.build_local_planner("enhanced_mppi")
    planner.reset(seed=3)
    first = [d.command for d in drive(planner, 8, np.array([[2.0, 0.3]]))[1]]
    planner.reset(seed=3)
    again = [d.command for d in drive(planner, 8, np.array([[2.0, 0.3]]))[1]]
    assert first == again


def test_the_solution_is_carried_to_the_next_tick_shifted_by_one_step():
    planner = navkit.build_local_planner("enhanced_mppi")
    planner.reset(seed=0)
    _, (first, second) = drive(planner, 2)
    solution = first.explanation.solution
    assert tuple(solution[0]) == first.command and first.index == -1
    # keep_previous: the second tick's sample 0 is the first solution moved on one step,
    # its last row repeated (feasible already, so unchanged by the clipping).
    expected = np.concatenate([solution[1:], solution[-1:]])
    np.testing.assert_allclose(second.explanation.controls[0], expected, rtol=0, atol=1e-12)


def _evaluation(context, raw, admissible):
    return CandidateEvaluation(("a",), np.array([1.0]), np.asarray(raw, dtype=float)[None, :], np.asarray(admissible))


def test_a_rejected_sample_costs_the_violation_cost_and_still_has_a_finite_score():
    context = make_context(candidates=[[0.1, 0.0], [0.1, 0.2], [0.05, -0.1]])
    planner = MPPISelector(temperature=0.5, effort_weight=0.0, violation_cost=1000.0)
    selection = planner.select(context, _evaluation(context, [0.0, 2.0, np.inf], [True, True, False]))
    # Admissible: min-max over [0, 2] -> 0 and 1. Rejected: inf, clipped to 1, + 1000.
    np.testing.assert_allclose(selection.total_cost, [0.0, 1.0, 1001.0])
    # Softmax at temperature 0.5: weights 1, e^-2, e^-2002 (0); the command is their average.
    w = np.array([1.0, math.exp(-2.0)])
    w /= w.sum()
    assert selection.command == pytest.approx((0.1, w[1] * 0.2))
    assert selection.index == -1 and not selection.braking and selection.fallback == ""


def test_a_low_temperature_follows_the_best_sample():
    context = make_context(candidates=[[0.1, 0.0], [0.15, 0.3], [0.05, -0.3]])
    selection = MPPISelector(temperature=1e-3, effort_weight=0.0).select(
        context, _evaluation(context, [0.5, 0.2, 0.9], [True] * 3)
    )
    assert selection.command == pytest.approx((0.15, 0.3))


def test_control_effort_is_zero_for_holding_and_two_at_full_change_every_step():
    h = 20
    ramp_v = 0.15 * np.arange(1, h + 1)  # +1.5 m/s^2 x 0.1 s every step, from rest
    zigzag_w = 0.3 * np.where(np.arange(h) % 2 == 0, 1.0, 0.0)  # +-3 rad/s^2 x 0.1 s every step
    controls = np.stack([np.zeros((h, 2)), np.column_stack([ramp_v, zigzag_w])])
    context = make_context(controls=controls, limits=navkit.RobotLimits(v_max=3.0))
    np.testing.assert_allclose(control_effort(context), [0.0, 2.0])


def test_control_effort_counts_the_first_change_over_one_control_period_as_the_sampler_allows_it():
    # Nav2's axis: 56 steps of 0.05 s, re-planned every 0.1 s. The sampler lets the first
    # command change by the acceleration over one control period (1.5 m/s^2 x 0.1 s), the
    # later ones over one step (x 0.05 s): a sequence at those bounds every step is the
    # most effort there is, 2.
    h, period, step = 56, 0.1, 0.05
    change_v = np.r_[1.5 * period, np.full(h - 1, 1.5 * step)]
    change_w = np.r_[3.0 * period, np.full(h - 1, 3.0 * step)] * np.where(np.arange(h) % 2 == 0, 1.0, -1.0)
    controls = np.column_stack([np.cumsum(change_v), np.cumsum(change_w)])[None]
    context = make_context(
        controls=controls,
        limits=navkit.RobotLimits(v_max=5.0, omega_max=1.0),
        horizon_s=h * step,
        step_s=step,
        control_period_s=period,
    )
    np.testing.assert_allclose(control_effort(context), [2.0])


def test_when_every_sample_is_rejected_it_escapes_as_dwa_does_and_says_so():
    context = make_context(obstacle_positions=[[0.3, 0.0]], obstacle_radii=0.3)
    k = context.candidates.shape[0]
    evaluation = CandidateEvaluation(
        ("a",),
        np.array([1.0]),
        np.zeros((1, k)),
        np.zeros(k, dtype=bool),
        violation_time_s=np.linspace(0.1, 1.0, k),
        obstacle_id=np.zeros(k, dtype=np.int64),
        static_violation=np.zeros(k, dtype=bool),
    )
    selection = MPPISelector().select(context, evaluation)
    # The latest first violation is the last candidate's.
    assert selection.fallback == "escape" and selection.index == k - 1
    assert tuple(selection.command) == tuple(context.candidates[k - 1])
    assert "escaping" in selection.fallback_reason


def test_the_nav2_sized_preset_is_enhanced_mppi_on_nav2s_time_axis():
    # Nav2's MPPI defaults: batch_size 1000, time_steps 56, model_dt 0.05 s. Everything else
    # (noise, selector, prediction, constraint, terms and weights) is enhanced_mppi's.
    from navkit.assembly.composition import read_composition

    mppi, nav2 = (read_composition(name).table for name in ("enhanced_mppi", "enhanced_mppi_nav2"))
    assert nav2.pop("trajectories") == {**mppi.pop("trajectories"), "horizon_s": 2.8, "step_s": 0.05}
    assert nav2.pop("description") != mppi.pop("description")
    assert nav2 == mppi
    planner = navkit.build_local_planner("enhanced_mppi_nav2")
    assert planner.time_axis.shape == (56,)
    np.testing.assert_allclose(planner.time_axis, 0.05 * np.arange(1, 57), rtol=0, atol=1e-12)
    _, (decision,) = drive(planner, 1)
    assert decision.explanation.controls.shape == (1000, 56, 2)
