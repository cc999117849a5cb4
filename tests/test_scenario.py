"""Scenario files (navkit.sim.scenario): every shipped scenario loads, the paper's cases say what
SPEC section 7 says, and a malformed file gets one clear message naming the file, the key
path, what was expected and what was found.

Unless stated otherwise: arena 10 m x 10 m, robot radius 0.1 m (the default), obstacle
radius 0.15 m, so a robot and an obstacle touch at a centre distance of 0.25 m.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.sim.motion import generate_obstacle_motion
from navkit.sim.scenario import load_scenario, shipped_scenario_dir

SHIPPED = sorted(p.stem for p in shipped_scenario_dir().glob("*.toml"))

BASE = """\
time_limit_s = 5.0

[arena]
x = [0.0, 10.0]
y = [0.0, 10.0]

[robot]
start = [1.0, 5.0]
goal = [9.0, 5.0]
"""


def _write(tmp_path: Path, text: str, name: str = "scenario.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(tmp_path: Path, registry, text: str) -> navkit.ConfigError:
    path = _write(tmp_path, text)
    with pytest.raises(navkit.ConfigError) as info:
        load_scenario(path, registry)
    return info.value


def _group(positions: str, radius: float = 0.15, motion: str = "{ name = 'constant_velocity' }") -> str:
    return f"\n[[obstacles]]\npositions = {positions}\nradius_m = {radius}\nmotion = {motion}\n"


# --- the shipped scenarios ------------------------------------------------------------------


def test_the_paper_cases_and_benchmarks_are_shipped():
    # SPEC section 7 names Case I-1, I-2 and II; DESIGN.md adds crowd benchmarks.
    assert {"case_i1", "case_i2", "case_ii"} <= set(SHIPPED)


def test_every_shipped_file_is_registered_by_its_stem(registry):
    # register_scenarios: each file is reachable by its file stem.
    assert sorted(registry.names("scenario")) == SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_scenario_loads_by_name(registry, name):
    assert load_scenario(name, registry).name == name


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_scenario_loads_by_path_the_same_as_by_name(registry, name):
    by_name = load_scenario(name, registry)
    by_path = load_scenario(shipped_scenario_dir() / f"{name}.toml", registry)
    # Same file, so the same world: robot, obstacles, sensors, limits and seed.
    assert (by_path.robot, by_path.obstacles, by_path.sensors, by_path.static, by_path.n_ticks, by_path.seed) == (
        by_name.robot,
        by_name.obstacles,
        by_name.sensors,
        by_name.static,
        by_name.n_ticks,
        by_name.seed,
    )


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_scenario_generates_motion_for_every_instant(registry, name):
    scenario = load_scenario(name, registry)
    motion = generate_obstacle_motion(scenario, registry, scenario.seed)
    # One sample per control period from t = 0 to the time limit inclusive.
    assert motion.positions.shape == (len(motion.ids), scenario.n_ticks + 1, 2)


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_scenario_starts_every_obstacle_clear_of_the_robot(registry, name):
    scenario = load_scenario(name, registry)
    motion = generate_obstacle_motion(scenario, registry, scenario.seed)
    start = motion.positions[:, 0]
    present = np.isfinite(start[:, 0])
    gap = (
        np.hypot(*(start[present] - np.asarray(scenario.robot.start)).T)
        - scenario.robot.radius_m
        - motion.radii[present]
    )
    assert np.all(gap > 0)


def test_case_ii_has_twelve_table_1_obstacles_with_headings_renewed_every_half_second(registry):
    scenario = load_scenario("case_ii", registry)
    (group,) = scenario.obstacles
    # SPEC 2 and Table 1: 12 obstacles of radius 0.15 m at 1.05 m/s (70 % of 1.5 m/s), new heading every 0.5 s.
    assert (group.count, group.radius_m, group.motion.name) == (12, 0.15, "random_heading")
    assert group.motion.params["speed_m_s"] == pytest.approx(0.7 * 1.5)
    assert group.motion.params["heading_period_s"] == 0.5


def test_case_ii_robot_has_the_table_1_limits(registry):
    robot = load_scenario("case_ii", registry).robot
    # Table 1: radius 0.1 m, 1.5 m/s, 1 rad/s.
    assert (robot.radius_m, robot.v_max, robot.omega_max) == (0.1, 1.5, 1.0)


def _meeting_times(scenario) -> list[tuple[float, float]]:
    """For each constant-velocity obstacle, (when it reaches the robot's straight start-goal
    line, when a robot driving that line at v_max from its start reaches the same point)."""
    robot = scenario.robot
    s, g = np.asarray(robot.start), np.asarray(robot.goal)
    u = (g - s) / np.linalg.norm(g - s)
    out = []
    for group in scenario.obstacles:
        w = np.asarray(group.motion.params["velocity_m_s"], dtype=float)
        for q in group.positions:
            # Solve s + a u = q + b w for (a, b): a metres along the robot's line, b seconds of the obstacle.
            a, b = np.linalg.solve(np.column_stack([u, -w]), np.asarray(q) - s)
            out.append((b, a / robot.v_max))
    return out


def test_case_i1_has_four_obstacles_descending_at_one_speed_while_the_robot_goes_up_and_right(registry):
    scenario = load_scenario("case_i1", registry)
    velocities = [g.motion.params["velocity_m_s"] for g in scenario.obstacles for _ in g.positions]
    (sx, sy), (gx, gy) = scenario.robot.start, scenario.robot.goal
    # SPEC 7: diagonal lower-left to upper-right; 4 obstacles descend from above at one speed.
    assert gx > sx and gy > sy and len(velocities) == 4
    assert all(vx == 0 and vy < 0 for vx, vy in velocities) and len({tuple(v) for v in velocities}) == 1


def test_case_i1_obstacles_reach_the_robot_line_when_a_full_speed_robot_does(registry):
    # The file's comment: each obstacle is timed to meet a robot driving at full speed.
    for t_obstacle, t_robot in _meeting_times(load_scenario("case_i1", registry)):
        assert t_obstacle == pytest.approx(t_robot, abs=0.01)  # a tenth of a tick


def test_case_i1_obstacles_cross_one_after_another(registry):
    times = [t for t, _ in _meeting_times(load_scenario("case_i1", registry))]
    # "one after another": four distinct, increasing meeting times.
    assert (
        all(b > a for a, b in zip(sorted(times), sorted(times)[1:], strict=False)) and len(set(np.round(times, 3))) == 4
    )


def test_case_i2_has_four_obstacles_crossing_left_to_right_while_the_robot_goes_up(registry):
    scenario = load_scenario("case_i2", registry)
    velocities = [g.motion.params["velocity_m_s"] for g in scenario.obstacles for _ in g.positions]
    (sx, sy), (gx, gy) = scenario.robot.start, scenario.robot.goal
    # SPEC 7: bottom to top; 4 obstacles cross left to right at one speed.
    assert gx == sx and gy > sy and len(velocities) == 4
    assert all(vx > 0 and vy == 0 for vx, vy in velocities) and len({tuple(v) for v in velocities}) == 1


def test_case_i2_obstacles_reach_the_robot_line_when_a_full_speed_robot_does(registry):
    for t_obstacle, t_robot in _meeting_times(load_scenario("case_i2", registry)):
        assert t_obstacle == pytest.approx(t_robot, abs=0.01)  # a tenth of a tick


def test_an_unknown_scenario_name_suggests_the_closest_and_lists_the_registered(registry):
    with pytest.raises(navkit.ConfigError) as info:
        load_scenario("case_iii", registry)
    message = str(info.value)
    assert "did you mean 'case_ii'?" in message and all(name in message for name in SHIPPED)


def test_a_scenario_without_sensors_gets_the_perfect_sensor(tmp_path, registry):
    scenario = load_scenario(_write(tmp_path, BASE), registry)
    # The module docstring: the sensor chain defaults to perfect (the paper's ideal sensing).
    assert [s.name for s in scenario.sensors] == ["perfect"]


# --- malformed files ---------------------------------------------------------------------------


def test_an_unknown_top_level_key_is_named_with_a_suggestion(tmp_path, registry):
    """Expected message:
    <tmp>/scenario.toml: time_limt_s: unknown key; did you mean 'time_limit_s'?; valid keys: name, description,
    seed, control_period_s, time_limit_s, goal_tolerance_m, stop_on_collision, arena, robot, static, obstacles, sensors
    """
    error = _error(tmp_path, registry, "time_limt_s = 3.0\n" + BASE)
    message = str(error)
    assert message.startswith(str(tmp_path / "scenario.toml"))
    assert error.key_path == "time_limt_s" and "did you mean 'time_limit_s'?" in message and "valid keys:" in message


def test_an_unknown_robot_key_is_named_with_its_path_and_a_suggestion(tmp_path, registry):
    """Expected message:
    <tmp>/scenario.toml: robot.v_maxx: unknown parameter of [robot]; did you mean 'v_max'?; valid parameters:
    angular_acceleration, goal, heading_rad, linear_acceleration, omega_max, radius_m, safety_distance_m, start,
    v_max, v_min
    """
    error = _error(tmp_path, registry, BASE + "v_maxx = 2.0\n")
    assert (
        error.key_path == "robot.v_maxx"
        and "did you mean 'v_max'?" in str(error)
        and "linear_acceleration" in str(error)
    )


def test_an_unknown_obstacle_group_key_is_named_with_a_suggestion(tmp_path, registry):
    error = _error(
        tmp_path,
        registry,
        BASE + "\n[[obstacles]]\npositions = [[5.0, 5.0]]\nradiusm = 0.2\nmotion = { name = 'constant_velocity' }\n",
    )
    assert error.key_path == "obstacles[0].radiusm" and "did you mean 'radius_m'?" in str(error)


def test_an_unknown_motion_model_lists_the_valid_names(tmp_path, registry):
    """Expected message:
    <tmp>/scenario.toml: obstacles[0].motion.name: unknown motion model 'random_headng'; did you mean
    'random_heading'?; valid names: constant_velocity, random_heading, replay, waypoints
    """
    error = _error(tmp_path, registry, BASE + _group("[[5.0, 5.0]]", motion="{ name = 'random_headng' }"))
    message = str(error)
    assert error.key_path == "obstacles[0].motion.name" and "did you mean 'random_heading'?" in message
    assert all(name in message for name in registry.names("motion_model"))


def test_an_unknown_motion_model_parameter_lists_the_valid_parameters(tmp_path, registry):
    error = _error(
        tmp_path, registry, BASE + _group("[[5.0, 5.0]]", motion="{ name = 'random_heading', sped_m_s = 1.0 }")
    )
    assert error.key_path == "obstacles[0].motion.sped_m_s" and "did you mean 'speed_m_s'?" in str(error)
    assert "heading_period_s" in str(error)


def test_an_unknown_sensor_lists_the_valid_names(tmp_path, registry):
    """Expected message:
    <tmp>/scenario.toml: sensors[0].name: unknown sensor 'perfct'; did you mean 'perfect'?; valid names: perfect
    """
    error = _error(tmp_path, registry, BASE + "\n[[sensors]]\nname = 'perfct'\n")
    message = str(error)
    assert error.key_path == "sensors[0].name" and "did you mean 'perfect'?" in message
    assert all(name in message for name in registry.names("sensor"))


def test_a_wrongly_typed_value_says_what_was_expected_and_found(tmp_path, registry):
    error = _error(tmp_path, registry, BASE.replace("time_limit_s = 5.0", "time_limit_s = 'long'"))
    assert (
        error.key_path == "time_limit_s"
        and "expected a positive finite number" in str(error)
        and "'long'" in str(error)
    )


def test_a_file_that_is_not_toml_is_named(tmp_path, registry):
    error = _error(tmp_path, registry, BASE + "[robot\n")
    assert str(tmp_path / "scenario.toml") in str(error) and "not valid TOML" in str(error)


def test_an_obstacle_start_overlapping_the_robot_names_both(tmp_path, registry):
    """Expected message:
    <tmp>/scenario.toml: obstacles[0].positions[0]: obstacle at [1.2, 5.0] overlaps the robot's start [1.0, 5.0]
    (surface gap -0.050 m)
    """
    # Centres 0.2 m apart; radii 0.1 + 0.15 = 0.25 m, so the surface gap is 0.2 - 0.25 = -0.05 m.
    error = _error(tmp_path, registry, BASE + _group("[[1.2, 5.0]]"))
    message = str(error)
    assert error.key_path == "obstacles[0].positions[0]"
    assert "[1.2, 5.0]" in message and "robot's start [1.0, 5.0]" in message and "-0.050 m" in message


def test_an_obstacle_start_just_clear_of_the_robot_is_accepted(tmp_path, registry):
    # Centres 0.26 m apart, contact at 0.25 m: a surface gap of +0.01 m is not an overlap.
    scenario = load_scenario(_write(tmp_path, BASE + _group("[[1.26, 5.0]]")), registry)
    assert scenario.obstacles[0].positions == ((1.26, 5.0),)


def test_obstacle_starts_overlapping_each_other_name_both(tmp_path, registry):
    """Expected message:
    <tmp>/scenario.toml: obstacles[1].positions[0]: obstacle at [5.4, 5.0] overlaps the one at
    obstacles[0].positions[0] (surface gap -0.050 m)
    """
    # Centres 0.4 m apart; radii 0.15 + 0.3 = 0.45 m, so the surface gap is 0.4 - 0.45 = -0.05 m.
    error = _error(tmp_path, registry, BASE + _group("[[5.0, 5.0]]") + _group("[[5.4, 5.0]]", radius=0.3))
    message = str(error)
    assert error.key_path == "obstacles[1].positions[0]" and "obstacles[0].positions[0]" in message
    assert "[5.4, 5.0]" in message and "-0.050 m" in message


def test_two_starts_of_one_group_overlapping_name_both(tmp_path, registry):
    # Centres 0.2 m apart; radii 0.15 + 0.15 = 0.3 m, so the surface gap is -0.1 m.
    error = _error(tmp_path, registry, BASE + _group("[[5.0, 5.0], [5.2, 5.0]]"))
    assert (
        error.key_path == "obstacles[0].positions[1]"
        and "obstacles[0].positions[0]" in str(error)
        and "-0.100 m" in str(error)
    )


@pytest.mark.parametrize("key, point", [("goal", "[12.0, 5.0]"), ("start", "[1.0, -0.5]")])
def test_a_robot_start_or_goal_outside_the_arena_is_refused(tmp_path, registry, key, point):
    """Expected message (goal):
    <tmp>/scenario.toml: robot.goal: expected a point inside the arena x=[0.0, 10.0], y=[0.0, 10.0], found [12.0, 5.0]
    """
    text = (
        BASE.replace("start = [1.0, 5.0]", f"start = {point}")
        if key == "start"
        else BASE.replace("goal = [9.0, 5.0]", f"goal = {point}")
    )
    error = _error(tmp_path, registry, text)
    assert error.key_path == f"robot.{key}" and "inside the arena" in str(error) and f"found {point}" in str(error)


def test_a_robot_start_inside_static_geometry_is_refused(tmp_path, registry):
    error = _error(tmp_path, registry, BASE + "\n[[static]]\nbox = [0.5, 4.5, 1.5, 5.5]\n")
    assert error.key_path == "robot.start" and "static geometry" in str(error)


def test_a_robot_start_closer_to_a_wall_than_its_radius_is_refused(tmp_path, registry):
    # The box's left face is at x = 1.05, 0.05 m from the start's centre: less than the 0.1 m radius.
    error = _error(tmp_path, registry, BASE + "\n[[static]]\nbox = [1.05, 4.0, 2.0, 6.0]\n")
    assert error.key_path == "robot.start" and "overlaps static geometry" in str(error)


@pytest.mark.parametrize(
    "body, found",
    [
        ("thickness_m = 0.2", "found none"),
        ("box = [4.0, 4.0, 5.0, 5.0]\nwall = [[6.0, 0.0], [6.0, 3.0]]", "found box, wall"),
    ],
)
def test_a_static_object_needs_exactly_one_of_box_polygon_wall(tmp_path, registry, body, found):
    """Expected message (none):
    <tmp>/scenario.toml: static[0]: a static object rejected its parameters: expected exactly one of box, polygon,
    wall; found none
    """
    error = _error(tmp_path, registry, BASE + f"\n[[static]]\n{body}\n")
    assert error.key_path == "static[0]" and "exactly one of box, polygon, wall" in str(error) and found in str(error)


def test_positions_and_count_together_are_refused(tmp_path, registry):
    error = _error(
        tmp_path,
        registry,
        BASE + "\n[[obstacles]]\npositions = [[5.0, 5.0]]\ncount = 3\nmotion = { name = 'constant_velocity' }\n",
    )
    assert (
        error.key_path == "obstacles[0]"
        and "positions" in str(error)
        and "count" in str(error)
        and "not both" in str(error)
    )


def test_a_group_with_neither_positions_nor_count_is_refused(tmp_path, registry):
    error = _error(tmp_path, registry, BASE + "\n[[obstacles]]\nmotion = { name = 'constant_velocity' }\n")
    assert error.key_path == "obstacles[0]" and "needs starts" in str(error)


def test_a_replay_group_given_positions_is_refused(tmp_path, registry):
    error = _error(
        tmp_path,
        registry,
        BASE + _group("[[5.0, 5.0]]", motion="{ name = 'replay', file = 'walk.txt', annotation_step_s = 0.4 }"),
    )
    assert error.key_path == "obstacles[0]" and "'replay' supplies its own starts" in str(error)


def test_a_missing_time_limit_is_refused(tmp_path, registry):
    """Expected message:
    <tmp>/scenario.toml: time_limit_s: missing; expected a number
    """
    error = _error(tmp_path, registry, BASE.replace("time_limit_s = 5.0\n", ""))
    assert str(error) == f"{tmp_path / 'scenario.toml'}: time_limit_s: missing; expected a number"


def test_a_spawn_region_outside_the_arena_is_refused(tmp_path, registry):
    error = _error(
        tmp_path,
        registry,
        BASE + "\n[[obstacles]]\ncount = 2\nspawn = { x = [8.0, 12.0], y = [1.0, 2.0] }\n"
        "motion = { name = 'constant_velocity' }\n",
    )
    assert error.key_path == "obstacles[0].spawn" and "inside the arena" in str(error)


# --- random starts -----------------------------------------------------------------------------


CROWD = (
    BASE + "\n[[obstacles]]\ncount = {count}\nradius_m = 0.15\nmin_start_gap_m = 1.0\n"
    "spawn = {{ x = [4.0, 7.0], y = [4.0, 7.0] }}\nmotion = {{ name = 'constant_velocity' }}\n"
)


def test_random_starts_that_cannot_be_placed_are_a_clear_error(tmp_path, registry):
    # A 3 m square with centres inside [4.15, 6.85] and 1.3 m between centres holds at most
    # a 3 x 3 grid (2.7 m / 1.3 m + 1 = 3 per side): 20 cannot fit.
    scenario = load_scenario(_write(tmp_path, CROWD.format(count=20)), registry)
    with pytest.raises(navkit.ConfigError) as info:
        generate_obstacle_motion(scenario, registry, 0)
    message = str(info.value)
    assert info.value.key_path == "obstacles[0]" and str(tmp_path / "scenario.toml") in message
    assert "could not place 20 obstacles" in message and "min_start_gap_m = 1.0" in message


def test_random_starts_keep_the_gap_to_each_other_and_the_robot_and_stay_in_the_spawn_region(tmp_path, registry):
    scenario = load_scenario(_write(tmp_path, CROWD.format(count=3)), registry)
    starts = generate_obstacle_motion(scenario, registry, 5).positions[:, 0]
    pairs = [(i, j) for i in range(3) for j in range(i + 1, 3)]
    # Surface gaps: centre distance minus both radii, at least min_start_gap_m = 1.0 m.
    assert all(np.hypot(*(starts[i] - starts[j])) - 0.3 >= 1.0 for i, j in pairs)
    assert all(np.hypot(*(p - np.array([1.0, 5.0]))) - 0.25 >= 1.0 for p in starts)
    # Discs wholly inside the spawn square [4, 7] x [4, 7].
    assert np.all((starts >= 4.0 + 0.15) & (starts <= 7.0 - 0.15))


def test_random_starts_differ_between_seeds(tmp_path, registry):
    scenario = load_scenario(_write(tmp_path, CROWD.format(count=3)), registry)
    a = generate_obstacle_motion(scenario, registry, 1).positions[:, 0]
    b = generate_obstacle_motion(scenario, registry, 2).positions[:, 0]
    # Continuous uniform draws: two seeds giving the same starts has probability zero.
    assert not np.allclose(a, b)


def test_the_scenario_seed_defaults_to_zero(tmp_path, registry):
    # The module docstring's layout gives seed = 0 as the base seed when a file omits it.
    assert load_scenario(_write(tmp_path, BASE), registry).seed == 0


def test_the_tick_count_is_the_time_limit_over_the_control_period(tmp_path, registry):
    scenario = load_scenario(
        _write(tmp_path, BASE.replace("time_limit_s = 5.0", "time_limit_s = 5.0\ncontrol_period_s = 0.25")), registry
    )
    # 5 s / 0.25 s = 20 ticks.
    assert scenario.n_ticks == 20 and math.isclose(scenario.control_period_s, 0.25)
