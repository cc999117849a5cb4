"""Nothing silently wrong: inputs that navkit once accepted and then computed nonsense from
are refused where they enter, with a message naming the file and the key (what was
expected, what was found), or handled and documented. docs/reliability.md catalogues them,
one row per test here.

Unless stated otherwise: arena 10 m x 10 m, robot radius 0.1 m (the default), obstacle
radius 0.15 m, so a robot and an obstacle touch at a centre distance of 0.25 m.
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from test_scenario import BASE  # the same small world as the scenario tests

import navkit
import navkit.errors
from navkit.assembly.composition import composition_from_table, parse_component_spec
from navkit.cli.main import main
from navkit.experiments.compare import local_planner_for
from navkit.experiments.prediction_eval import evaluate_predictors
from navkit.plugin.components import CostTerm
from navkit.plugin.explanation import CandidateEvaluation
from navkit.sim.contact import arena_exit_fraction
from navkit.sim.episode import run_episode
from navkit.sim.scenario import load_scenario
from navkit_builtins.selectors import normalised_costs


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


def _message(tmp_path: Path, registry, text: str) -> str:
    """Load ``text`` as a scenario file; the ConfigError's message with the file's path as <file>."""
    path = _write(tmp_path, text)
    with pytest.raises(navkit.ConfigError) as info:
        load_scenario(path, registry)
    return str(info.value).replace(str(path), "<file>")


def _group(positions: str, motion: str = "{ name = 'constant_velocity' }") -> str:
    return f"\n[[obstacles]]\npositions = {positions}\nradius_m = 0.15\nmotion = {motion}\n"


# --- 1. non-finite obstacle positions -----------------------------------------------------------


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_obstacle_position_in_a_scenario_is_refused_naming_the_position(tmp_path, registry, value):
    # TOML writes NaN and infinity as nan and inf; once loaded, every distance to such an
    # obstacle is NaN, and NaN <= 0 is false: it overlapped nothing and was never touched.
    message = _message(tmp_path, registry, BASE + _group(f"[[5.0, 5.0], [{value}, 2.0]]"))
    assert (
        message == f"<file>: obstacles[0].positions[1]: expected a finite position [x, y] in metres, "
        f"found [{float(value)}, 2.0]"
    )


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_observed_positions_are_refused_naming_the_track(value):
    with pytest.raises(ValueError) as info:
        navkit.observations([[1.0, 2.0], [3.0, value]], 0.15, time_s=0.0, ids=[4, 7])
    assert (
        str(info.value)
        == f"ObstacleObservations.positions: expected finite x, y [m], found [3.0, {value}] for id 7 (row 1)"
    )


# --- 2. an obstacle on the goal -------------------------------------------------------------------


def test_an_explicit_start_overlapping_the_goal_is_refused_as_one_overlapping_the_start_is(tmp_path, registry):
    # Centre 0.1 m from the goal: surface gap 0.1 - 0.1 - 0.15 = -0.15 m.
    message = _message(tmp_path, registry, BASE + _group("[[9.1, 5.0]]"))
    assert (
        message == "<file>: obstacles[0].positions[0]: obstacle at [9.1, 5.0] overlaps the robot's goal [9.0, 5.0] "
        "(surface gap -0.150 m)"
    )


def test_an_explicit_start_just_clear_of_the_goal_loads(tmp_path, registry):
    # Centre 0.26 m from the goal: surface gap 0.01 m > 0.
    scenario = load_scenario(_write(tmp_path, BASE + _group("[[9.26, 5.0]]")), registry)
    assert scenario.obstacles[0].positions == ((9.26, 5.0),)


# --- 3. the start heading -------------------------------------------------------------------------


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_heading_is_refused_at_load(tmp_path, registry, value):
    # It used to load, and the first episode failed in RobotState without naming the file.
    message = _message(tmp_path, registry, BASE + f"heading_rad = {value}\n")
    assert message == f"<file>: robot.heading_rad: expected a finite heading in radians, found {float(value)!r}"


def test_a_heading_beyond_a_million_radians_is_refused_not_wrapped(tmp_path, registry):
    message = _message(tmp_path, registry, BASE + "heading_rad = -1.0e7\n")
    assert (
        message == "<file>: robot.heading_rad: expected a heading of at most 1000000 rad in magnitude "
        "(write it in [-pi, pi)), found -10000000.0"
    )


def test_a_heading_outside_minus_pi_pi_is_used_as_given_not_wrapped(tmp_path, registry):
    # The simulator never wraps the heading, so 7 rad stays 7 rad in the trace (wrapped: 7 - 2 pi).
    scenario = load_scenario(_write(tmp_path, BASE + "heading_rad = 7.0\n"), registry)
    result = run_episode(scenario, local_planner_for("conventional", scenario, registry), registry, seed=0)
    assert scenario.robot.heading_rad == 7.0 and result.trace.robot[0, 2] == 7.0


# --- 4. leaving the arena -------------------------------------------------------------------------


def test_a_centre_leaving_by_one_side_leaves_at_the_fraction_it_crosses_that_side():
    # From x = 1 to x = 3 in [0, 2] x [0, 2]: the side x = 2 halfway.
    assert arena_exit_fraction(np.array([1.0, 1.0]), np.array([3.0, 1.0]), np.zeros(2), np.full(2, 2.0)) == 0.5


def test_a_centre_leaving_by_a_corner_leaves_by_the_side_it_crosses_first():
    # From (1, 1) to (3, 4): x = 2 at s = 1/2, y = 2 at s = 1/3, so the top side first.
    assert arena_exit_fraction(
        np.array([1.0, 1.0]), np.array([3.0, 4.0]), np.zeros(2), np.full(2, 2.0)
    ) == pytest.approx(1 / 3, abs=1e-15)


def test_a_centre_that_stays_inside_never_leaves():
    assert arena_exit_fraction(np.array([1.0, 1.0]), np.array([2.0, 0.0]), np.zeros(2), np.full(2, 2.0)) is None


def test_a_robot_that_leaves_the_arena_records_when_and_keeps_its_outcome(tmp_path, registry):
    # 0.3 m from the side x = 0, facing it: the conventional DWA drives out while it turns
    # round, then reaches the goal. left_arena_s is where the trace's straight tick segment
    # crosses x = 0, the tick's start plus the fraction x_k / (x_k - x_{k+1}) of the period.
    text = BASE.replace("time_limit_s = 5.0", "time_limit_s = 10.0").replace(
        "start = [1.0, 5.0]", "start = [0.3, 5.0]\nheading_rad = 3.141592653589793"
    )
    scenario = load_scenario(_write(tmp_path, text), registry)
    result = run_episode(scenario, local_planner_for("conventional", scenario, registry), registry, seed=0)
    x = np.append(result.trace.robot[:, 0], result.trace.final_robot[0])
    k = int(np.flatnonzero(x < 0)[0]) - 1
    expected = result.trace.time_s[k] + x[k] / (x[k] - x[k + 1]) * scenario.control_period_s
    assert result.metrics["outcome"] == "goal"
    assert (
        result.metrics["left_arena_s"] == pytest.approx(expected, abs=1e-9)
        and 0.5 < result.metrics["left_arena_s"] < 0.6
    )


def test_a_robot_that_stays_in_the_arena_has_a_null_left_arena_s(tmp_path, registry):
    scenario = load_scenario(_write(tmp_path, BASE.replace("time_limit_s = 5.0", "time_limit_s = 10.0")), registry)
    result = run_episode(
        scenario, local_planner_for("conventional", scenario, registry), registry, seed=0, record=False
    )
    assert result.metrics["outcome"] == "goal" and result.metrics["left_arena_s"] is None


# --- 5. positions of the wrong shape --------------------------------------------------------------


@pytest.mark.parametrize(
    ("positions", "shape"),
    [
        ([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], (2, 3)),
        ([1.0, 2.0, 3.0, 4.0], (4,)),
        ([1.0, 2.0], (2,)),
        ([[[1.0, 2.0]]], (1, 1, 2)),
    ],
)
def test_positions_not_n_by_2_are_an_error_never_reshaped(positions, shape):
    # (2, 3) used to be read as three obstacles at (1, 2), (3, 4), (5, 6).
    with pytest.raises(ValueError) as info:
        navkit.observations(positions, 0.15, time_s=0.0)
    assert (
        str(info.value) == f"observations: positions: expected shape (N, 2), x, y [m] per obstacle, found shape {shape}"
    )


def test_an_empty_positions_list_is_no_obstacle():
    assert navkit.observations([], 0.15, time_s=0.0).positions.shape == (0, 2)


# --- 6. radii of the wrong length -----------------------------------------------------------------


def test_radii_of_the_wrong_length_name_both_shapes():
    # Not numpy's "operands could not be broadcast together with remapped shapes".
    with pytest.raises(ValueError) as info:
        navkit.observations([[1.0, 2.0], [3.0, 4.0]], [0.1, 0.2, 0.3], time_s=0.0)
    assert (
        str(info.value)
        == "observations: radii: expected one radius [m] or shape (2,), one per position (positions (2, 2)), "
        "found shape (3,)"
    )


def test_observations_with_radii_of_the_wrong_length_name_every_shape():
    with pytest.raises(ValueError) as info:
        navkit.ObstacleObservations([0, 1], [[1.0, 2.0], [3.0, 4.0]], [0.1, 0.2, 0.3], 0.0)
    assert (
        str(info.value)
        == "ObstacleObservations: expected ids (N,), positions (N, 2), radii (N,) with one N, found (2,), (2, 2), (3,)"
    )


# --- 7. every cost weight zero --------------------------------------------------------------------


def test_with_every_weight_zero_a_warning_names_the_file_and_dwa_chooses_by_its_tie_rule(registry):
    # Warned at load, not refused (a composition whose only weight is 0 loads on purpose:
    # tests/test_composition.py). Every admissible total is 0, so the fastest candidate
    # turning least wins: from 1 m/s, omega 0, the window's top speed 1.15 m/s and omega 0,
    # though the goal lies to the left.
    table = {
        "predictor": {"name": "static"},
        "selector": {"name": "dwa"},
        "constraints": [{"name": "collision"}],
        "cost_terms": [{"name": "heading", "weight": 0.0}, {"name": "goal_distance", "weight": 0}],
    }
    with pytest.warns(
        navkit.errors.NavkitWarning, match=r"zero.toml: cost_terms: every weight is 0 \(heading, goal_distance\)"
    ):
        composition = composition_from_table(table, registry, source="zero.toml")
    planner = navkit.LocalPlanner(composition, registry, navkit.RobotLimits(), 0.1)
    decision = planner.plan(
        navkit.RobotState(0.0, 0.0, 0.0, v=1.0), (0.0, 5.0), navkit.observations([], 0.15, time_s=0.0)
    )
    why = decision.explanation
    assert np.all(why.total_cost[why.admissible] == 0.0)
    assert decision.command == pytest.approx((1.15, 0.0), abs=1e-12)


# --- 8. huge finite costs in min-max normalisation ------------------------------------------------


def _plugin(*classes: type) -> types.ModuleType:
    """An in-process plugin module registering the cost terms ``classes``."""

    def register_cost_terms() -> list[type]:
        return list(classes)

    module = types.ModuleType("huge_costs")
    module.register_cost_terms = navkit.hookimpl(register_cost_terms)
    return module


@dataclass(frozen=True)
class SignOfTurn(CostTerm):
    """``scale`` for a left turn, ``-scale`` for a right turn, 0 straight on."""

    name = "sign_of_turn"
    scale: float = 1.0

    def cost(self, context):
        return self.scale * np.sign(context.candidates[:, 1])


def _sign_planner(registry, scale: float, planner: str = "dwa") -> navkit.LocalPlanner:
    table = {
        "predictor": {"name": "static"},
        "selector": {"name": planner},
        "constraints": [{"name": "collision"}],
        "cost_terms": [{"name": "heading", "weight": 1.0}, {"name": "sign_of_turn", "weight": 1.0, "scale": scale}],
    }
    return navkit.LocalPlanner(
        composition_from_table(table, registry, source="huge.toml"), registry, navkit.RobotLimits(), 0.1
    )


@pytest.mark.parametrize("planner", ["dwa", "mppi"])
def test_costs_of_plus_and_minus_1e308_normalise_as_plus_and_minus_1_do(planner):
    # max - min = 2e308 overflows to inf and (1e308 + 1e308) / inf was NaN: every left turn
    # had a NaN total and could never be chosen. Halved, 1e308 and -1e308 normalise to 1 and
    # 0 exactly, as 1 and -1 do, so the two planners decide alike to the bit.
    registry = navkit.load_plugins(plugins=[_plugin(SignOfTurn)], load_external=False).registry
    state, goal = navkit.RobotState(0.0, 0.0, 0.0, v=1.0), (5.0, 5.0)
    huge = _sign_planner(registry, 1e308, planner).plan(state, goal, navkit.observations([], 0.15, time_s=0.0))
    unit = _sign_planner(registry, 1.0, planner).plan(state, goal, navkit.observations([], 0.15, time_s=0.0))
    admissible = huge.explanation.admissible
    assert np.isfinite(huge.explanation.total_cost[admissible]).all()
    assert np.array_equal(huge.explanation.total_cost, unit.explanation.total_cost, equal_nan=True)
    assert huge.command == unit.command


def test_huge_costs_of_a_rejected_candidate_count_as_the_worst_admissible_one():
    # mppi scores rejected samples too (everywhere=True): 1.7e308 lies beyond the admissible
    # range [-1e308, 1e308] and is clipped to 1.
    ev = CandidateEvaluation(
        ("t",), np.array([1.0]), np.array([[1e308, -1e308, 0.0, 1.7e308]]), np.array([True, True, True, False])
    )
    assert normalised_costs(ev, "minmax", everywhere=True).tolist() == [[1.0, 0.0, 0.5, 1.0]]


def test_ordinary_costs_normalise_to_the_same_bits_as_the_plain_formula():
    # Only a term whose span overflows takes the halved path; every other keeps (c - min) / max(max - min, floor).
    rng = np.random.default_rng(3)
    raw = rng.normal(0.0, [[1e-3], [1.0], [1e6], [1e300]], (4, 200))
    admissible = rng.random(200) < 0.7
    floors = np.array([0.0, 0.5, 0.0, 0.0])
    ev = CandidateEvaluation(("a", "b", "c", "d"), np.ones(4), raw, admissible, floors)
    low, high = raw[:, admissible].min(axis=1, keepdims=True), raw[:, admissible].max(axis=1, keepdims=True)
    expected = np.full(raw.shape, np.nan)
    expected[:, admissible] = (raw[:, admissible] - low) / np.maximum(high - low, floors[:, None])
    assert np.array_equal(normalised_costs(ev, "minmax"), expected, equal_nan=True)


# --- 9. a time limit shorter than the control period ----------------------------------------------


def test_a_time_limit_shorter_than_one_control_period_is_refused(tmp_path, registry):
    # round(0.04 / 0.1) = 0 ticks: the episode was a timeout before it began.
    message = _message(tmp_path, registry, BASE.replace("time_limit_s = 5.0", "time_limit_s = 0.04"))
    assert (
        message == "<file>: time_limit_s: expected at least one control period (control_period_s = 0.1 s), found 0.04 s"
    )


def test_a_time_limit_of_one_control_period_runs_one_tick(tmp_path, registry):
    scenario = load_scenario(_write(tmp_path, BASE.replace("time_limit_s = 5.0", "time_limit_s = 0.1")), registry)
    assert scenario.n_ticks == 1


# --- 10. a spawn region upside down ---------------------------------------------------------------


def test_a_spawn_region_with_low_above_high_gets_the_message_arena_gets(tmp_path, registry):
    # It used to be "expected a table with keys x, y, found {...}", which did not say what was wrong.
    spawn = (
        BASE + "\n[[obstacles]]\ncount = 2\nspawn = { x = [8.0, 2.0], y = [1.0, 9.0] }\n"
        "motion = { name = 'constant_velocity' }\n"
    )
    arena = BASE.replace("x = [0.0, 10.0]", "x = [8.0, 2.0]")
    spawn_message, arena_message = _message(tmp_path, registry, spawn), _message(tmp_path, registry, arena)
    reason = "rejected its parameters: x must be [low, high] with low < high, found [8.0, 2.0]"
    assert spawn_message == f"<file>: obstacles[0].spawn: spawn {reason}"
    assert arena_message == f"<file>: arena: [arena] {reason}"


# --- 11. predict-eval with nothing to score -------------------------------------------------------


SHORT = BASE.replace("time_limit_s = 5.0", "time_limit_s = 2.0") + _group("[[5.0, 8.0]]")


def test_predict_eval_with_no_scored_pair_is_an_error_in_python(tmp_path, registry):
    # 2 s of motion, a 3 s horizon: no tick has its whole horizon within the motion.
    path = _write(tmp_path, SHORT)
    specs = [parse_component_spec("linear", "predictor", registry, "--predictors")]
    with pytest.raises(navkit.NavkitError) as info:
        evaluate_predictors(load_scenario(path, registry), registry, specs, horizon_s=3.0)
    assert str(info.value).startswith(
        f"prediction accuracy of linear on {path}: expected at least one (tick, obstacle) pair to score, "
        "found none in 1 trial"
    )
    assert "horizon lies within the motion: 0 of 21; obstacles: 1; warm-up: 2 ticks" in str(info.value)


def test_predict_eval_with_no_scored_pair_exits_2_with_one_line(tmp_path, capsys):
    path = _write(tmp_path, SHORT)
    status = main(
        [
            "predict-eval",
            str(path),
            "--predictors",
            "linear",
            "--trials",
            "1",
            "--horizon-s",
            "3",
            "--no-external-plugins",
        ]
    )
    out, err = capsys.readouterr()
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(
        f"navkit: error: prediction accuracy of linear on {path}: expected at least one"
    )


# --- 12. a static shape of (almost) no area -----------------------------------------------------


def test_a_static_sliver_is_refused_at_load_and_a_thin_real_shape_is_not(tmp_path, registry):
    # A triangle whose third vertex sits 1e-10 m off the line of the other two (a lost
    # exponent): area 0.5 * 4 m * 1e-10 m = 2e-10 m^2, far below 1 mm^2.
    sliver = BASE + "\n[[static]]\npolygon = [[3.0, 3.0], [7.0, 3.0], [5.0, 3.0000000001]]\n"
    message = _message(tmp_path, registry, sliver)
    assert message == (
        "<file>: static[0]: a static object rejected its parameters: expected a shape of at least 1e-06 m^2, "
        "found a sliver of 2e-10 m^2: no obstacle a robot meets, and GEOS cannot measure distances to it "
        "reliably (for a thin wall give `wall` a thickness_m)"
    )
    # 4 m long and 1 mm wide: 4e-3 m^2, a real (thin) obstacle
    thin = BASE + "\n[[static]]\nbox = [3.0, 3.0, 7.0, 3.001]\n"
    assert load_scenario(_write(tmp_path, thin), registry).static[0].geometry.area == pytest.approx(4e-3)
