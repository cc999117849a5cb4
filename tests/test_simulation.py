"""The simulator (navkit.sim.episode) and the obstacle motion models, against hand-derived figures.

Unless stated otherwise: control period dt = 0.1 s; robot radius 0.1 m, v_max 1.5 m/s,
linear acceleration 1.5 m/s^2 (the RobotSpec defaults); obstacle radius 0.15 m, so robot
and obstacle touch at a centre distance of 0.25 m; arena 20 m x 10 m; robot at (2, 5)
facing +x with the goal 10 m ahead at (12, 5).

Tests that must not depend on what a planner chooses use BLIND: a composition with no
constraints whose only costs are heading and speed, so with the goal straight ahead it
drives straight at the largest speed the window allows, whatever is in the way.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from blind import BLIND

import navkit
from navkit.experiments.compare import local_planner_for
from navkit.io.pedestrians import read_obsmat
from navkit.sim.contact import closest_approach
from navkit.sim.episode import OUTCOMES, run_episode
from navkit.sim.motion import generate_obstacle_motion, trial_seed
from navkit.sim.scenario import load_scenario
from navkit.testing import LifecycleRecorder
from navkit_builtins.motion_models import ConstantVelocity, RandomHeading, Replay, Waypoints

ROAD = """\
time_limit_s = {limit}
goal_tolerance_m = 0.2
seed = 3

[arena]
x = [0.0, 20.0]
y = [0.0, 10.0]

[robot]
start = [2.0, 5.0]
heading_rad = 0.0
goal = [12.0, 5.0]
"""


# Three obstacles turning at random, for the seeded-motion tests.
CROWD = (
    ROAD.format(limit=6.0)
    + """
[[obstacles]]
count = 3
radius_m = 0.15
spawn = { x = [5.0, 10.0], y = [3.0, 7.0] }
min_start_gap_m = 0.5
motion = { name = "random_heading", speed_m_s = 1.05, heading_period_s = 0.5 }
"""
)


def _scenario(tmp_path: Path, registry, text: str, name: str = "scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load_scenario(path, registry)


def _blind(tmp_path: Path, scenario, registry):
    path = tmp_path / "blind.toml"
    path.write_text(BLIND)
    return local_planner_for(str(path), scenario, registry)


def _run(scenario, planner, registry, seed=0, **kwargs):
    return run_episode(
        scenario,
        local_planner_for(planner, scenario, registry) if isinstance(planner, str) else planner,
        registry,
        seed=seed,
        **kwargs,
    )


# --- closest approach -------------------------------------------------------------------------


def test_points_crossing_at_the_midpoint_meet_at_half_the_tick():
    # Robot (-1, 0) -> (1, 0) and obstacle (0, -1) -> (0, 1): both at the origin at s = 0.5.
    distance, s = closest_approach(
        np.array([-1.0, 0.0]), np.array([1.0, 0.0]), np.array([[0.0, -1.0]]), np.array([[0.0, 1.0]])
    )
    assert distance[0] == pytest.approx(0.0, abs=1e-12) and s[0] == pytest.approx(0.5, abs=1e-12)


def test_points_passing_head_on_meet_at_the_midpoint():
    # Robot (0, 0) -> (2, 0), obstacle (2, 0) -> (0, 0): relative position 2 - 4 s, zero at s = 0.5.
    distance, s = closest_approach(
        np.array([0.0, 0.0]), np.array([2.0, 0.0]), np.array([[2.0, 0.0]]), np.array([[0.0, 0.0]])
    )
    assert distance[0] == pytest.approx(0.0, abs=1e-12) and s[0] == pytest.approx(0.5, abs=1e-12)


def test_parallel_motion_keeps_a_constant_distance():
    # Both move (1, 0); the obstacle is 2 m to the side throughout.
    distance, _ = closest_approach(
        np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([[0.0, 2.0]]), np.array([[1.0, 2.0]])
    )
    assert distance[0] == pytest.approx(2.0, abs=1e-12)


def test_a_point_approaching_but_stopping_short_is_closest_at_the_tick_end():
    # Robot still at the origin; obstacle (3, 0) -> (1, 0): closest at the end, 1 m away.
    distance, s = closest_approach(
        np.array([0.0, 0.0]), np.array([0.0, 0.0]), np.array([[3.0, 0.0]]), np.array([[1.0, 0.0]])
    )
    assert distance[0] == pytest.approx(1.0, abs=1e-12) and s[0] == pytest.approx(1.0, abs=1e-12)


def test_a_point_moving_away_is_closest_at_the_tick_start():
    # Obstacle (1, 0) -> (3, 0) from a still robot at the origin: closest at s = 0, 1 m.
    distance, s = closest_approach(
        np.array([0.0, 0.0]), np.array([0.0, 0.0]), np.array([[1.0, 0.0]]), np.array([[3.0, 0.0]])
    )
    assert distance[0] == pytest.approx(1.0, abs=1e-12) and s[0] == pytest.approx(0.0, abs=1e-12)


def test_the_robot_passing_a_still_obstacle_is_closest_abeam():
    # Robot (0, 0) -> (2, 0), obstacle still at (1, 1): abeam at s = 0.5, 1 m away.
    distance, s = closest_approach(
        np.array([0.0, 0.0]), np.array([2.0, 0.0]), np.array([[1.0, 1.0]]), np.array([[1.0, 1.0]])
    )
    assert distance[0] == pytest.approx(1.0, abs=1e-12) and s[0] == pytest.approx(0.5, abs=1e-12)


def test_closest_approach_treats_each_obstacle_on_its_own():
    # The three cases above in one call: distances 0, 2, 1 in order.
    distance, _ = closest_approach(
        np.array([0.0, 0.0]),
        np.array([2.0, 0.0]),
        np.array([[2.0, 0.0], [0.0, 2.0], [1.0, 1.0]]),
        np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 1.0]]),
    )
    np.testing.assert_allclose(distance, [0.0, 2.0, 1.0], atol=1e-12)


# --- collisions ---------------------------------------------------------------------------------


FAST_CROSSING = (
    ROAD.format(limit=5.0)
    + """
[[obstacles]]
positions = [[2.0, 4.6]]
radius_m = 0.15
motion = { name = "constant_velocity", velocity_m_s = [0.0, 8.0] }
"""
)
# Derivation: in tick 0 the robot starts still and commands at most a dt = 0.15 m/s, so it
# moves at most 0.015 m along +x. The obstacle, 0.4 m below the robot's centre at t = 0,
# moves 8 m/s * 0.1 s = 0.8 m up: at t = 0.1 it is 0.4 m above. Centre distances at the
# tick ends: 0.4 m and at most sqrt(0.015^2 + 0.4^2) = 0.4003 m, both above the 0.25 m of
# contact. At t = 0.05 the obstacle is at (2, 5) and the robot at most 0.0075 m ahead:
# centre distance <= 0.0075 m, a surface distance <= 0.0075 - 0.25 = -0.2425 m.


def test_a_fast_crossing_between_tick_ends_is_a_collision(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, FAST_CROSSING)
    result = run_episode(scenario, _blind(tmp_path, scenario, registry), registry, seed=0)
    trace, motion = result.trace, result.motion
    ends = [
        np.hypot(*(trace.robot[0][:2] - motion.positions[0, 0])),
        np.hypot(*(trace.final_robot[:2] - motion.positions[0, 1])),
    ]
    assert min(ends) > 0.25, "set-up: clear of the robot at both tick ends"
    assert (result.metrics["outcome"], result.metrics["ticks"]) == ("collision", 1)


def test_the_collision_depth_is_the_closest_approach_during_the_tick(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, FAST_CROSSING)
    result = run_episode(scenario, _blind(tmp_path, scenario, registry), registry, seed=0)
    # At most 0.0075 - 0.25 m (derivation above); at least -0.25 m (centres coincide).
    assert -0.25 <= result.metrics["min_clearance_m"] <= -0.2425 + 1e-9


def test_without_stop_on_collision_a_passing_contact_counts_once_and_the_episode_goes_on(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, FAST_CROSSING.replace("seed = 3", "seed = 3\nstop_on_collision = false"))
    result = run_episode(scenario, _blind(tmp_path, scenario, registry), registry, seed=0)
    # One contact during tick 0; afterwards the obstacle is gone upwards at 8 m/s. 5 s / 0.1 s = 50 ticks.
    assert (result.metrics["collisions"], result.metrics["ticks"]) == (1, 50)
    # BLIND drives off flat out: 0.15 m/s in tick 0, above the 0.05 m/s of standing. At the
    # contact the centres are 0.25 m apart, the robot at most 0.015 m along +x, the obstacle on
    # x = 2: it lies within asin(0.015 / 0.25) = 3.4 deg of straight below, side-on, so the robot
    # closes on it at most 0.15 sin(3.4 deg) = 0.009 m/s, not above 0.1: moving but not closing.
    contact = result.metrics["contacts"][0]
    assert contact["robot_speed_m_s"] == pytest.approx(0.15, abs=1e-9) and abs(contact["robot_closing_m_s"]) <= 0.009
    assert contact["fault"] == "not_closing"
    assert (result.metrics["collisions_at_fault"], result.metrics["collisions_at_rest"]) == (0, 0)


def test_driving_into_a_wall_is_a_collision_where_the_robot_reaches_it(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, ROAD.format(limit=10.0) + "\n[[static]]\nbox = [5.0, 3.0, 6.0, 7.0]\n")
    result = run_episode(scenario, _blind(tmp_path, scenario, registry), registry, seed=0)
    # The robot touches the box's face x = 5 with its centre at 4.9. Full acceleration: the
    # commands 0.15, 0.30, ..., 1.5 m/s take it 0.825 m in 1 s, then 0.15 m per tick; the tick
    # from t = 2.3 s goes 2.825 + 13 * 0.15 = 4.775 -> 4.925, inside by 0.025 m: 24 ticks.
    assert result.metrics["outcome"] == "collision" and result.metrics["ticks"] == 24
    assert result.metrics["min_clearance_m"] == pytest.approx(5.0 - 4.925 - 0.1, abs=1e-9)


def test_a_thin_wall_crossed_within_one_tick_is_a_collision(tmp_path, registry):
    text = ROAD.format(limit=10.0).replace(
        "goal = [12.0, 5.0]", "goal = [12.0, 5.0]\nv_max = 5.0\nlinear_acceleration = 50.0"
    )
    scenario = _scenario(
        tmp_path, registry, text + "\n[[static]]\nwall = [[2.75, 3.0], [2.75, 7.0]]\nthickness_m = 0.02\n"
    )
    result = run_episode(scenario, _blind(tmp_path, scenario, registry), registry, seed=0)
    # 50 m/s^2 * 0.1 s = 5 m/s at once: x = 2.0, 2.5, 3.0 at the tick ends. The wall spans
    # x in [2.74, 2.76]: surface gaps at x = 2.5 and 3.0 are 0.24 - 0.1 = 0.14 m, but the
    # swept segment 2.5 -> 3.0 crosses it, so tick 1 collides at depth -0.1 m (the radius).
    wall = shapely.box(2.74, 3.0, 2.76, 7.0)
    ends = [shapely.distance(shapely.Point(p[:2]), wall) - 0.1 for p in [*result.trace.robot, result.trace.final_robot]]
    assert min(ends) > 0, "set-up: clear of the wall at every tick end"
    assert (result.metrics["outcome"], result.metrics["ticks"]) == ("collision", 2)
    assert result.metrics["min_clearance_m"] == pytest.approx(-0.1, abs=1e-9)


# --- arrival and outcomes -----------------------------------------------------------------------

# Lower bound on the arrival time for the goal 10 m straight ahead, tolerance 0.2 m.
# Continuous profile (1.5 m/s^2 up to 1.5 m/s, then cruise): 0.75 m in 1 s, then 9.05 m at
# 1.5 m/s: 7.033 s. The simulator follows Eq. 14, holding each tick's command for the whole
# tick, and a command may reach v + a dt: the commands are at most 0.15 (k + 1) m/s in tick
# k, so the first second covers at most 0.1 * 0.15 * (1 + ... + 10) = 0.825 m (0.075 m ahead
# of the continuous profile). Reaching the 0.2 m tolerance needs 9.8 m:
# t >= 1 + (9.8 - 0.825) / 1.5 = 6.98333 s.
ARRIVAL_LOWER_BOUND_S = 1.0 + (9.8 - 0.825) / 1.5
# Reaching the goal point itself (10 m) at that profile takes 1 + 9.175 / 1.5 = 7.1167 s; a
# planner driving flat out is detected within that tick, by 7.2 s.
ARRIVAL_FLAT_OUT_S = 7.2


@pytest.mark.parametrize("preset", ["conventional", "enhanced"])
def test_a_clear_road_is_not_driven_faster_than_the_limits_allow(tmp_path, registry, preset):
    result = _run(_scenario(tmp_path, registry, ROAD.format(limit=20.0)), preset, registry)
    assert result.metrics["outcome"] == "goal" and result.metrics["arrival_time_s"] >= ARRIVAL_LOWER_BOUND_S - 1e-9


@pytest.mark.parametrize("preset", ["conventional", "enhanced"])
def test_a_clear_road_is_driven_flat_out(tmp_path, registry, preset):
    result = _run(_scenario(tmp_path, registry, ROAD.format(limit=20.0)), preset, registry)
    # Both presets reward speed (velocity term) or progress (goal distance): see the bound above.
    assert result.metrics["arrival_time_s"] <= ARRIVAL_FLAT_OUT_S + 1e-9


@pytest.mark.parametrize("preset", ["conventional", "enhanced"])
def test_the_path_to_a_goal_is_at_least_the_straight_line_less_the_tolerance(tmp_path, registry, preset):
    result = _run(_scenario(tmp_path, registry, ROAD.format(limit=20.0)), preset, registry)
    # 10 m to the goal, 0.2 m tolerance.
    assert result.metrics["path_length_m"] >= 10.0 - 0.2 - 1e-9


def test_driving_straight_has_no_angular_acceleration(tmp_path, registry):
    result = _run(_scenario(tmp_path, registry, ROAD.format(limit=20.0)), "conventional", registry)
    # Goal dead ahead and nothing in the way: omega stays 0 throughout.
    assert result.metrics["mean_abs_angular_acceleration"] == 0.0


def test_a_time_limit_too_short_is_a_timeout(tmp_path, registry):
    result = _run(_scenario(tmp_path, registry, ROAD.format(limit=3.0)), "enhanced", registry)
    # 3 s < 6.98 s, the least time to the goal; 3 s / 0.1 s = 30 ticks, all of them run.
    assert (result.metrics["outcome"], result.metrics["arrival_time_s"], result.metrics["ticks"]) == (
        "timeout",
        None,
        30,
    )


def test_the_metrics_have_their_documented_fields_and_types(tmp_path, registry):
    result = _run(_scenario(tmp_path, registry, CROWD), "enhanced", registry)
    m = result.metrics
    # DESIGN.md: outcome; arrival time, path length, minimum clearance, time in close
    # proximity, collisions, smoothness; the planning time per tick is in `timing`.
    assert set(m) >= {
        "outcome",
        "arrival_time_s",
        "path_length_m",
        "min_clearance_m",
        "time_near_s",
        "collisions",
        "collisions_at_fault",
        "collisions_at_rest",
        "mean_abs_angular_acceleration",
        "ticks",
        "braking_ticks",
    }
    assert {"planning_median_ms", "planning_p95_ms"} <= set(result.timing)
    assert m["outcome"] in OUTCOMES
    assert all(
        type(m[k]) is int for k in ("collisions", "collisions_at_fault", "collisions_at_rest", "ticks", "braking_ticks")
    )
    assert m["collisions_at_fault"] + m["collisions_at_rest"] <= m["collisions"]
    assert all(
        isinstance(m[k], float)
        for k in ("path_length_m", "min_clearance_m", "time_near_s", "mean_abs_angular_acceleration")
    )
    assert m["arrival_time_s"] is None or isinstance(m["arrival_time_s"], float)
    json.dumps(m, allow_nan=False)  # plain JSON, for episode.json


def test_the_trace_has_one_row_per_tick(tmp_path, registry):
    result = _run(_scenario(tmp_path, registry, CROWD), "enhanced", registry)
    arrays = result.trace.arrays()
    t, m = result.metrics["ticks"], 3
    # Horizon 2 s in steps of 0.1 s: H = 20 predicted steps.
    assert arrays["robot"].shape == (t, 5) and arrays["true_positions"].shape == (t, m, 2)
    assert arrays["predicted_positions"].shape == (t, m, 20, 2) and arrays["nearest_surface_m"].shape == (t,)


# --- paired trials and determinism -------------------------------------------------------------


def test_trial_seeds_count_up_from_the_base_seed():
    # Trial i (1-based) has seed base + i - 1.
    assert [trial_seed(10, i) for i in (1, 2, 3)] == [10, 11, 12]


def test_one_seed_generates_identical_obstacle_motion(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, CROWD)
    a, b = (generate_obstacle_motion(scenario, registry, 4) for _ in range(2))
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.radii, b.radii)


def test_two_seeds_generate_different_obstacle_motion(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, CROWD)
    a, b = (generate_obstacle_motion(scenario, registry, seed).positions for seed in (4, 5))
    assert not np.allclose(a, b)


def test_two_planners_on_one_trial_see_identical_obstacle_motion(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, CROWD)
    conventional = _run(scenario, "conventional", registry, seed=4).trace.arrays()["true_positions"]
    enhanced = _run(scenario, "enhanced", registry, seed=4).trace.arrays()["true_positions"]
    common = min(len(conventional), len(enhanced))
    assert np.array_equal(conventional[:common], enhanced[:common])


def test_the_motion_an_episode_replays_is_the_trials_motion(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, CROWD)
    result = _run(scenario, "enhanced", registry, seed=4)
    expected = generate_obstacle_motion(scenario, registry, 4).positions
    t = result.metrics["ticks"]
    # true_positions[i] is the motion at tick i's start.
    assert np.array_equal(result.trace.arrays()["true_positions"], expected.transpose(1, 0, 2)[:t])


def test_one_seed_and_configuration_give_identical_metrics(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, CROWD)
    assert _run(scenario, "enhanced", registry, seed=4).metrics == _run(scenario, "enhanced", registry, seed=4).metrics


def test_one_seed_and_configuration_give_identical_traces(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, CROWD)
    a, b = (_run(scenario, "enhanced", registry, seed=4).trace.arrays() for _ in range(2))
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)


# --- observers and sensors ----------------------------------------------------------------------


_Recorder = LifecycleRecorder


def _observed_episode(tmp_path):
    recorder = _Recorder()
    plugins = navkit.load_plugins(plugins=[recorder])
    scenario = _scenario(tmp_path, plugins.registry, ROAD.format(limit=1.0), name="observed.toml")
    result = _run(scenario, "enhanced", plugins.registry, seed=9, plugins=plugins, planner_name="enhanced")
    return recorder.calls, result


def test_an_observer_hears_the_episode_start_first(tmp_path):
    calls, _ = _observed_episode(tmp_path)
    assert calls[0] == ("episode_start", {"scenario": "observed", "planner": "enhanced", "seed": 9})


def test_an_observer_hears_every_tick_in_order(tmp_path):
    calls, result = _observed_episode(tmp_path)
    times = [c[1]["now_s"] for c in calls if c[0] == "tick"]
    # 1 s / 0.1 s = 10 ticks at 0, 0.1, ..., 0.9 s.
    assert result.metrics["ticks"] == 10
    np.testing.assert_allclose(times, 0.1 * np.arange(10), atol=1e-12)


def test_an_observer_hears_the_episode_end_last_with_the_outcome(tmp_path):
    calls, result = _observed_episode(tmp_path)
    assert calls[-1] == (
        "episode_end",
        {"scenario": "observed", "planner": "enhanced", "seed": 9, "outcome": result.metrics["outcome"]},
    )


def test_the_default_sensor_reports_the_truth(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, CROWD)
    arrays = _run(scenario, "enhanced", registry, seed=4).trace.arrays()
    # No [[sensors]]: the chain is `perfect`, observations are the true positions.
    assert [s.name for s in scenario.sensors] == ["perfect"]
    assert np.array_equal(arrays["observed_positions"], arrays["true_positions"], equal_nan=True)


# --- motion models -----------------------------------------------------------------------------

TIMES = 0.1 * np.arange(51)  # 0 .. 5 s


def test_constant_velocity_moves_v_times_t():
    positions = ConstantVelocity(velocity_m_s=(1.0, -0.5)).generate(np.array([[0.0, 0.0], [2.0, 3.0]]), TIMES, None)
    # At t = 5 s: (0, 0) + 5 (1, -0.5) = (5, -2.5); (2, 3) + (5, -2.5) = (7, 0.5).
    np.testing.assert_allclose(positions[:, -1], [[5.0, -2.5], [7.0, 0.5]], atol=1e-12)
    np.testing.assert_allclose(positions[0, :, 0], TIMES, atol=1e-12)


def _lone_walker(seed=0):
    # One obstacle in the middle of a 100 m arena: 5 s at 1.05 m/s never reaches a wall.
    model = RandomHeading(speed_m_s=1.05, heading_period_s=0.5)
    return model.generate(
        np.array([[50.0, 50.0]]),
        TIMES,
        np.random.default_rng(seed),
        arena=shapely.box(0, 0, 100, 100),
        radii=np.array([0.15]),
    )


def test_random_heading_keeps_its_speed():
    steps = np.linalg.norm(np.diff(_lone_walker()[0], axis=0), axis=1)
    # 1.05 m/s * 0.1 s = 0.105 m every step.
    np.testing.assert_allclose(steps, 0.105, atol=1e-12)


def test_random_heading_turns_only_at_multiples_of_its_period():
    steps = np.diff(_lone_walker()[0], axis=0)
    heading = np.arctan2(steps[:, 1], steps[:, 0])
    # Step k runs from t = 0.1 k; with a 0.5 s period, a new heading may start only at k = 5, 10, ...
    turn = np.angle(np.exp(1j * np.diff(heading)))  # wrapped to (-pi, pi]
    changed = ~np.isclose(turn, 0.0, atol=1e-9)
    changes_at = np.flatnonzero(changed) + 1
    assert set(changes_at) <= set(range(5, 50, 5))


def test_random_heading_draws_a_new_heading_every_period():
    steps = np.diff(_lone_walker()[0], axis=0)
    heading = np.arctan2(steps[:, 1], steps[:, 0])
    # Uniform draws: a repeat of the previous heading has probability zero.
    turn = np.angle(np.exp(1j * np.diff(heading)))  # turn[k - 1]: from step k - 1 to step k
    assert np.all(np.abs(turn[np.arange(4, 49, 5)]) > 1e-9)


def test_random_heading_stays_inside_the_arena():
    model = RandomHeading(speed_m_s=1.05, heading_period_s=0.5)
    starts = np.array([[0.5, 0.5], [2.5, 2.5], [0.5, 2.5], [2.5, 0.5]])
    times = 0.1 * np.arange(301)
    positions = model.generate(
        starts, times, np.random.default_rng(1), arena=shapely.box(0, 0, 3, 3), radii=np.full(4, 0.15)
    )
    # Discs of radius 0.15 m wholly inside [0, 3] x [0, 3] for 30 s.
    assert np.all((positions >= 0.15 - 1e-9) & (positions <= 3.0 - 0.15 + 1e-9))


class _SameHeadings:
    """Stands in for the generator: every draw returns the given headings."""

    def __init__(self, headings):
        self.headings = np.asarray(headings, dtype=float)

    def uniform(self, low, high, size):
        return self.headings.copy()


def test_random_heading_obstacles_heading_into_each_other_do_not_overlap():
    model = RandomHeading(speed_m_s=1.05, heading_period_s=0.5)
    # 1 m apart, facing each other, and every renewed heading faces them together again:
    # unchecked they would touch (centres 0.3 m apart) after (1 - 0.3) / 2.1 = 0.33 s.
    positions = model.generate(
        np.array([[4.0, 5.0], [5.0, 5.0]]),
        TIMES,
        _SameHeadings([0.0, math.pi]),
        arena=shapely.box(0, 0, 10, 10),
        radii=np.full(2, 0.15),
    )
    assert np.min(np.hypot(*(positions[0] - positions[1]).T)) >= 0.3 - 1e-9


def test_random_heading_obstacles_heading_into_each_other_turn_away():
    model = RandomHeading(speed_m_s=1.05, heading_period_s=0.5)
    positions = model.generate(
        np.array([[4.0, 5.0], [5.0, 5.0]]),
        TIMES,
        _SameHeadings([0.0, math.pi]),
        arena=shapely.box(0, 0, 10, 10),
        radii=np.full(2, 0.15),
    )
    gap = np.hypot(*(positions[0] - positions[1]).T)
    # "turn to opposite directions": at some step the gap grows again instead of closing.
    assert np.any(np.diff(gap) > 0)


def test_random_heading_steps_are_full_or_none_in_a_crowd():
    g = np.arange(0.5, 5.0, 0.8)
    starts = np.array([[x, y] for x in g for y in g])  # 36 obstacles 0.8 m apart
    positions = RandomHeading().generate(
        starts, TIMES, np.random.default_rng(0), arena=shapely.box(0, 0, 5, 5), radii=np.full(36, 0.15)
    )
    steps = np.linalg.norm(np.diff(positions, axis=1), axis=2)
    # Constant speed: each step is 0.105 m, or 0 for an obstacle hemmed in that had to stop.
    assert np.all(np.isclose(steps, 0.105, atol=1e-9) | np.isclose(steps, 0.0, atol=1e-12))


def test_random_heading_obstacles_never_overlap_in_a_crowd():
    g = np.arange(0.5, 5.0, 0.8)
    starts = np.array([[x, y] for x in g for y in g])  # 36 obstacles 0.8 m apart in a 5 m square
    closest = math.inf
    for seed in range(5):
        positions = RandomHeading().generate(
            starts, TIMES, np.random.default_rng(seed), arena=shapely.box(0, 0, 5, 5), radii=np.full(36, 0.15)
        )
        d = np.linalg.norm(positions[:, None] - positions[None, :], axis=3)
        d[np.arange(36), np.arange(36)] = np.inf
        closest = min(closest, float(d.min()))
    # SPEC 2: obstacles that would overlap turn away; discs of 0.15 m never come closer than 0.3 m.
    assert closest >= 0.3 - 1e-9


WALK = Waypoints(points=((3.0, 0.0), (3.0, 4.0)), speed_m_s=1.0)
WALK_TIMES = 0.5 * np.arange(41)  # 0 .. 20 s


def _at(positions, t):
    return positions[0, int(round(t / 0.5))]


def test_waypoints_reaches_each_point_after_its_path_length_over_speed():
    positions = WALK.generate(np.array([[0.0, 0.0]]), WALK_TIMES, None)
    # 3 m to (3, 0) at 1 m/s: t = 3 s; 4 m more to (3, 4): t = 7 s.
    np.testing.assert_allclose([_at(positions, 3.0), _at(positions, 7.0)], [[3.0, 0.0], [3.0, 4.0]], atol=1e-12)


def test_waypoints_moves_straight_between_points():
    positions = WALK.generate(np.array([[0.0, 0.0]]), WALK_TIMES, None)
    # 1.5 m along the first leg; 2 m along the second.
    np.testing.assert_allclose([_at(positions, 1.5), _at(positions, 5.0)], [[1.5, 0.0], [3.0, 2.0]], atol=1e-12)


def test_waypoints_stops_at_the_last_point():
    positions = WALK.generate(np.array([[0.0, 0.0]]), WALK_TIMES, None)
    np.testing.assert_allclose(
        positions[0, WALK_TIMES >= 7.0], np.tile([3.0, 4.0], (int(np.sum(WALK_TIMES >= 7.0)), 1)), atol=1e-12
    )


def test_waypoints_with_loop_goes_back_to_its_start_and_round_again():
    positions = Waypoints(points=((3.0, 0.0), (3.0, 4.0)), speed_m_s=1.0, loop=True).generate(
        np.array([[0.0, 0.0]]), WALK_TIMES, None
    )
    # Loop length 3 + 4 + 5 = 12 m: at 9.5 s, 2.5 m down the 5 m leg from (3, 4) to (0, 0)
    # is (1.5, 2); at 12 s back at the start; at 15 s at (3, 0) again.
    np.testing.assert_allclose(
        [_at(positions, 9.5), _at(positions, 12.0), _at(positions, 15.0)],
        [[1.5, 2.0], [0.0, 0.0], [3.0, 0.0]],
        atol=1e-12,
    )


# --- replay ----------------------------------------------------------------------------------------

# Rows: frame id x 0 y vx 0 vy. At 10 frames/s pedestrian 1 is annotated at t = 0 s (0, 0)
# and t = 1 s (1, 2) (rows out of order on purpose); pedestrian 2 at t = 0.5 s (5, 5) and
# t = 1.5 s (6, 5).
OBSMAT = """\
10 1 1.0 0 2.0 0 0 0
0 1 0.0 0 0.0 0 0 0
5 2 5.0 0 5.0 0 0 0
15 2 6.0 0 5.0 0 0 0
"""
NAN = [np.nan, np.nan]


def _recording(tmp_path):
    path = tmp_path / "walk.txt"
    path.write_text(OBSMAT)
    return path


def test_obsmat_positions_are_interpolated_linearly_between_annotations(tmp_path):
    recording = read_obsmat(_recording(tmp_path), frame_rate_hz=10.0)
    at = recording.positions_at(np.array([0.25, 0.5, 1.0]))
    # Pedestrian 1, a quarter and half way from (0, 0) to (1, 2), then there; pedestrian 2 at
    # its start (5, 5) at 0.5 s and half way to (6, 5) at 1.0 s.
    np.testing.assert_allclose(at[0], [[0.25, 0.5], [0.5, 1.0], [1.0, 2.0]], atol=1e-12)
    np.testing.assert_allclose(at[1, 1:], [[5.0, 5.0], [5.5, 5.0]], atol=1e-12)


def test_obsmat_positions_are_nan_outside_a_pedestrians_interval(tmp_path):
    at = read_obsmat(_recording(tmp_path), frame_rate_hz=10.0).positions_at(np.array([0.25, 1.25, 2.0]))
    # Pedestrian 1 ends at 1 s; pedestrian 2 starts at 0.5 s and ends at 1.5 s.
    np.testing.assert_array_equal(np.isnan(at[:, :, 0]), [[False, True, True], [True, False, True]])


def test_obsmat_reads_x_from_column_three_and_y_from_column_five(tmp_path):
    recording = read_obsmat(_recording(tmp_path), frame_rate_hz=10.0, pedestrians=[1])
    times, xy = recording.tracks[0]
    # Sorted by frame: (0, 0) at 0 s, then (1, 2) at 1 s.
    np.testing.assert_allclose(times, [0.0, 1.0])
    np.testing.assert_allclose(xy, [[0.0, 0.0], [1.0, 2.0]])


def test_replay_shifts_the_recording_in_time_and_space(tmp_path):
    _recording(tmp_path)
    model = Replay(file="walk.txt", frame_rate_hz=10.0, start_s=0.5, offset_m=(1.0, -1.0))
    positions = model.generate(None, np.array([0.0, 0.5, 1.0]), None, scenario_dir=str(tmp_path))
    # Episode t = 0, 0.5, 1 is recording t = 0.5, 1, 1.5. Pedestrian 1: (0.5, 1), (1, 2), gone;
    # pedestrian 2: (5, 5), (5.5, 5), (6, 5). Each shifted by (1, -1).
    np.testing.assert_allclose(positions[0], [[1.5, 0.0], [2.0, 1.0], NAN], atol=1e-12)
    np.testing.assert_allclose(positions[1], [[6.0, 4.0], [6.5, 4.0], [7.0, 4.0]], atol=1e-12)


def test_replay_leaves_out_pedestrians_absent_from_the_whole_episode(tmp_path):
    _recording(tmp_path)
    positions = Replay(file="walk.txt", frame_rate_hz=10.0, start_s=1.1).generate(
        None, np.array([0.0, 0.2]), None, scenario_dir=str(tmp_path)
    )
    # Recording t = 1.1 .. 1.3 s: pedestrian 1 ended at 1 s, pedestrian 2 walks until 1.5 s.
    np.testing.assert_allclose(positions, [[[5.6, 5.0], [5.8, 5.0]]], atol=1e-12)


# Pedestrian 1 stands on the robot's start, but only from t = 4 s to 5 s (frames 40-50 at
# 10 frames/s); pedestrian 2 walks from (9, 8) to (9, 5), onto the robot's line, during
# t = 0 .. 2 s and is then gone. The blind robot drives straight along y = 5 and passes
# x = 9 at t = 1 + (7 - 0.825) / 1.5 = 5.1 s. Present before its first annotation,
# pedestrian 1 would overlap the robot at t = 0; present after its last, pedestrian 2
# would stand in the robot's way.
REPLAY_EPISODE_OBSMAT = """\
40 1 2.0 0 5.0 0 0 0
50 1 2.0 0 5.0 0 0 0
0 2 9.0 0 8.0 0 0 0
20 2 9.0 0 5.0 0 0 0
"""
REPLAY_SCENARIO = (
    ROAD.format(limit=7.0).replace("goal = [12.0, 5.0]", "goal = [18.0, 5.0]")
    + """
[[obstacles]]
radius_m = 0.15
motion = { name = "replay", file = "people.txt", frame_rate_hz = 10.0 }
"""
)


def _replay_episode(tmp_path, registry):
    (tmp_path / "people.txt").write_text(REPLAY_EPISODE_OBSMAT)
    scenario = _scenario(tmp_path, registry, REPLAY_SCENARIO)
    return run_episode(scenario, _blind(tmp_path, scenario, registry), registry, seed=0)


def test_an_episode_with_a_replay_group_runs_to_its_time_limit(tmp_path, registry):
    result = _replay_episode(tmp_path, registry)
    # The robot needs 1 + (15.8 - 0.825) / 1.5 = 11 s for 16 m: 7 s is a timeout, 70 ticks.
    assert (result.metrics["outcome"], result.metrics["ticks"]) == ("timeout", 70)


def test_replayed_people_are_not_collided_with_while_absent(tmp_path, registry):
    result = _replay_episode(tmp_path, registry)
    assert result.metrics["collisions"] == 0 and result.metrics["min_clearance_m"] > 0


def test_replayed_people_are_observed_only_while_annotated(tmp_path, registry):
    observed = _replay_episode(tmp_path, registry).trace.arrays()["observed_positions"]
    t = 0.1 * np.arange(len(observed))
    seen = np.isfinite(observed[:, :, 0])
    # Pedestrian 1 (id 0) from 4 s to 5 s; pedestrian 2 (id 1) from 0 s to 2 s.
    np.testing.assert_array_equal(seen[:, 0], (t >= 4.0 - 1e-9) & (t <= 5.0 + 1e-9))
    np.testing.assert_array_equal(seen[:, 1], t <= 2.0 + 1e-9)
