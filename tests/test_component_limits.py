"""Limits and nonsense in components (issue 21): each refused before any episode with one
line naming the file, the key, what was expected and what was found, or given a meaning.

- MPPI and DWA memory: a tick is estimated at K x H x BYTES_PER_CANDIDATE_STEP (160) bytes
  and refused above MAX_TICK_BYTES (256 MiB = 268,435,456 bytes), that is above
  268,435,456 / 160 = 1,677,721 candidate-steps.
- MPPI parameter sets that cannot move the robot (it starts every episode at rest).
- Obstacle speeds above MAX_OBSTACLE_SPEED_M_S (10 m/s) and more than MAX_OBSTACLES (10,000)
  obstacles; count = 0 as an empty group.
- The trajectory plot of a crowd larger than MAX_OBSTACLES_IN_FULL (64): the nearest in full,
  the others' paths in one collection.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.cli.main import main
from navkit.experiments.compare import local_planner_for
from navkit.plugin.components import BYTES_PER_CANDIDATE_STEP, TrajectoryRequest
from navkit.sim.scenario import load_scenario
from navkit_builtins.trajectory_generators import MPPISampler

# An empty 10 m room, the robot crossing it: nothing in the way, so a robot that can move does.
EMPTY_ROOM = """
name = "empty_room"
control_period_s = 0.1
time_limit_s = 3.0
[arena]
x = [0.0, 10.0]
y = [0.0, 10.0]
[robot]
start = [1.0, 5.0]
goal = [9.0, 5.0]
"""


def _composition(tmp_path: Path, base: str, file_name: str = "c.toml", **trajectories) -> str:
    lines = [f'extends = "{base}"', "[trajectories]"] + [
        f"{k} = {str(v).lower() if isinstance(v, bool) else v}" for k, v in trajectories.items()
    ]
    path = tmp_path / file_name
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.fixture
def room(tmp_path, registry):
    path = tmp_path / "room.toml"
    path.write_text(EMPTY_ROOM)
    return load_scenario(str(path), registry)


# --- memory of one tick: K x H ---------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    ("preset", "trajectories"),
    [
        ("enhanced_mppi", "samples = 4000\nhorizon_s = 8.0"),
        ("conventional_mppi", "samples = 4000\nhorizon_s = 8.0"),
        ("enhanced", "horizon_s = 120.0"),
    ],
)
def test_a_ticks_measured_memory_stays_within_the_estimate(tmp_path, registry, preset, trajectories):
    """The estimate bounds what a tick allocates: the peak (tracemalloc) of the second tick of
    Case II (12 obstacles) over its K x H candidate-steps, K x H from 277,200 to 320,000,
    where the fixed part of a tick no longer counts, stays within BYTES_PER_CANDIDATE_STEP."""
    import tracemalloc

    from navkit.sim.motion import generate_obstacle_motion

    scenario = load_scenario("case_ii", registry)
    motion = generate_obstacle_motion(scenario, registry, 1)
    path = tmp_path / "big.toml"
    path.write_text(f'extends = "{preset}"\n[trajectories]\n{trajectories}\n')
    planner = local_planner_for(str(path), scenario, registry)
    state = navkit.RobotState(*scenario.robot.start, scenario.robot.heading_rad)

    def seen(tick: int) -> navkit.ObstacleObservations:
        return navkit.ObstacleObservations(motion.ids, motion.positions[:, tick], motion.radii, 0.1 * tick)

    planner.plan(state, scenario.robot.goal, seen(0), now_s=0.0)
    tracemalloc.start()
    try:
        decision = planner.plan(state, scenario.robot.goal, seen(1), now_s=0.1)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    steps = decision.explanation.candidates.shape[0] * len(planner.time_axis)
    assert steps >= 250_000
    assert peak <= steps * BYTES_PER_CANDIDATE_STEP, peak / steps


def test_an_mppi_horizon_of_1000_s_is_refused_with_the_keys_and_the_estimate(tmp_path, room, registry):
    # 1000 samples x 10,000 steps = 10,000,000 candidate-steps; x 160 B = 1.6e9 B = 1.5 GiB.
    source = _composition(tmp_path, "enhanced_mppi", horizon_s=1000.0)
    with pytest.raises(navkit.ConfigError) as refused:
        local_planner_for(source, room, registry)
    message = str(refused.value)
    assert message.startswith(
        f"{source}: trajectories: trajectory generator 'mppi_sampler': samples = 1000 candidates x 10000 steps"
    )
    assert "(horizon_s = 1000 s / step_s = 0.1 s) = 10,000,000 candidate-steps would take about 1.5 GiB" in message
    assert "the limit is 256 MiB (1,677,721 candidate-steps)" in message


def test_the_mppi_bound_falls_between_1677_and_1678_steps_of_1000_samples(tmp_path, room, registry):
    # 1000 x 1677 x 160 = 268,320,000 <= 268,435,456 < 1000 x 1678 x 160 = 268,480,000.
    local_planner_for(_composition(tmp_path, "enhanced_mppi", "fits.toml", horizon_s=167.7), room, registry)
    with pytest.raises(navkit.ConfigError, match="samples = 1000 candidates x 1678 steps"):
        local_planner_for(_composition(tmp_path, "enhanced_mppi", "over.toml", horizon_s=167.8), room, registry)


def test_the_dwa_grid_over_a_long_horizon_is_refused_likewise(tmp_path, room, registry):
    # 11 x 21 samples: at most (11 + 1) x (21 + 2) = 276 candidates. 276 x 6000 x 160 = 264,960,000 fits;
    # 276 x 10,000 x 160 = 441,600,000 does not.
    local_planner_for(_composition(tmp_path, "enhanced", "fits.toml", horizon_s=600.0), room, registry)
    with pytest.raises(
        navkit.ConfigError,
        match=r"trajectories: trajectory generator 'dwa_grid': linear_samples = 11 and "
        r"angular_samples = 21 give up to 276 candidates x 10000 steps",
    ):
        local_planner_for(_composition(tmp_path, "enhanced", "over.toml", horizon_s=1000.0), room, registry)


def test_dwa_resolution_over_a_long_horizon_is_refused_likewise(tmp_path, room, registry):
    # The default robot (v in [0, 1.5] m/s, omega_max 1.0 rad/s, accelerations 1.5 m/s^2 and 3.0 rad/s^2)
    # under a 0.1 s period: a window of 2 x 1.5 x 0.1 = 0.3 m/s by 2 x 3.0 x 0.1 = 0.6 rad/s; at 0.01 per
    # step, (30 + 2) x (60 + 2) = 1984 candidates. 1984 x 845 x 160 = 268,236,800 fits the cap;
    # 1984 x 846 x 160 = 268,554,240 does not.
    limits = room.robot.limits
    assert (limits.v_min, limits.v_max, limits.omega_max, limits.linear_acceleration, limits.angular_acceleration) == (
        0.0,
        1.5,
        1.0,
        1.5,
        3.0,
    )
    table = {"name": '"dwa_resolution"', "linear_resolution": 0.01, "angular_resolution": 0.01}
    local_planner_for(_composition(tmp_path, "enhanced", "fits.toml", **table, horizon_s=84.5), room, registry)
    with pytest.raises(navkit.ConfigError, match="give up to 1984 candidates x 846 steps"):
        local_planner_for(_composition(tmp_path, "enhanced", "over.toml", **table, horizon_s=84.6), room, registry)


def test_a_too_long_horizon_on_the_command_line_is_one_line_and_exit_2_before_any_output(tmp_path, capsys):
    source = _composition(tmp_path, "enhanced_mppi", horizon_s=1000.0)
    assert main(["run", "case_ii", "--planner", source, "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "samples = 1000 candidates x 10000 steps" in err
    assert not (tmp_path / "out" / "episode.json").exists()


# --- MPPI parameters that cannot move the robot ---------------------------------------------


AXIS = 0.1 * np.arange(1, 21)
AT_REST = TrajectoryRequest(0.0, navkit.RobotState(0.0, 0.0, 0.0), navkit.RobotLimits(), 0.1, AXIS)


@pytest.mark.parametrize(
    "sampler",
    [MPPISampler(sigma_v=0.0), MPPISampler(sigma_v=0.0, sigma_omega=0.0), MPPISampler(samples=1, keep_previous=True)],
    ids=["sigma_v=0", "both sigma 0", "one kept sample"],
)
def test_why_such_a_sampler_never_moves_a_robot_at_rest(sampler):
    # At rest the base sequence is (0, 0) at every step; without noise on v every sample's speed is 0,
    # and so is their weighted average, which is the next tick's base: speed 0 for ever.
    batch = sampler.generate(AT_REST)
    assert np.all(batch.controls[..., 0] == 0.0)


@pytest.mark.parametrize(
    "trajectories, reason",
    [
        (
            {"sigma_v": 0.0},
            "sigma_v = 0: every sample keeps the previous solution's speed, "
            "and the robot starts at rest, so it would never move",
        ),
        ({"sigma_v": 0.0, "sigma_omega": 0.0}, "sigma_v = 0: every sample keeps"),
        (
            {"samples": 1},
            "samples = 1 with keep_previous = true: the only sample is the previous solution without noise",
        ),
    ],
)
def test_mppi_sets_that_cannot_move_the_robot_are_refused_with_the_reason(
    tmp_path, room, registry, trajectories, reason
):
    source = _composition(tmp_path, "enhanced_mppi", **trajectories)
    with pytest.raises(navkit.ConfigError) as refused:
        local_planner_for(source, room, registry)
    assert str(refused.value).startswith(f"{source}: trajectories: trajectory generator 'mppi_sampler': {reason}")


@pytest.mark.slow
@pytest.mark.parametrize(
    "trajectories",
    [{"sigma_omega": 0.0}, {"samples": 1, "keep_previous": False}, {"samples": 2}],
    ids=["sigma_omega=0", "one noisy sample", "two samples"],
)
def test_mppi_sets_that_can_move_the_robot_are_accepted_and_move_it(tmp_path, room, registry, trajectories):
    planner = local_planner_for(_composition(tmp_path, "enhanced_mppi", **trajectories), room, registry)
    result = navkit.sim.episode.run_episode(room, planner, registry, seed=1)
    assert result.metrics["path_length_m"] > 0.1


@pytest.mark.slow
def test_sigma_v_0_is_accepted_for_a_robot_whose_limits_keep_it_moving(tmp_path, registry):
    # v_min = 0.2 m/s > 0: the limits lift every sample's speed to at least 0.2 m/s.
    path = tmp_path / "room.toml"
    path.write_text(EMPTY_ROOM.replace("goal = [9.0, 5.0]", "goal = [9.0, 5.0]\nv_min = 0.2"))
    room = load_scenario(str(path), registry)
    planner = local_planner_for(_composition(tmp_path, "enhanced_mppi", sigma_v=0.0), room, registry)
    result = navkit.sim.episode.run_episode(room, planner, registry, seed=1)
    assert result.metrics["path_length_m"] > 0.1


def test_an_mppi_set_that_cannot_move_the_robot_is_one_line_and_exit_2_on_the_command_line(tmp_path, capsys):
    source = _composition(tmp_path, "enhanced_mppi", sigma_v=0.0)
    assert main(["run", "case_ii", "--planner", source, "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"{source}: trajectories: trajectory generator 'mppi_sampler': sigma_v = 0" in err
    assert not (tmp_path / "out" / "episode.json").exists()


# --- obstacle speeds -------------------------------------------------------------------------


def _room_with(group: str) -> str:
    return EMPTY_ROOM + "[[obstacles]]\n" + group + "\n"


def _load(tmp_path, registry, text: str, file_name: str = "s.toml"):
    path = tmp_path / file_name
    path.write_text(text)
    return load_scenario(str(path), registry)


def test_the_speed_cap_is_the_documented_figure():
    from navkit.plugin.components import MAX_OBSTACLE_SPEED_M_S

    assert MAX_OBSTACLE_SPEED_M_S == 10.0


@pytest.mark.parametrize(
    "group, key",
    [
        ('count = 3\nmotion = { name = "social_force", preferred_speed_m_s = 1e6 }', "preferred_speed_m_s"),
        ('count = 3\nmotion = { name = "orca", preferred_speed_m_s = 10.5 }', "preferred_speed_m_s"),
        ('count = 3\nmotion = { name = "random_heading", speed_m_s = 10.01 }', "speed_m_s"),
        ('count = 3\nmotion = { name = "waypoints", points = [[5.0, 5.0]], speed_m_s = 11.0 }', "speed_m_s"),
        # |(6, 8.1)| = sqrt(36 + 65.61) = 10.08 m/s
        ('count = 3\nmotion = { name = "constant_velocity", velocity_m_s = [6.0, 8.1] }', "velocity_m_s's magnitude"),
    ],
    ids=["social_force", "orca", "random_heading", "waypoints", "constant_velocity"],
)
def test_an_obstacle_faster_than_the_cap_is_refused_at_load(tmp_path, registry, group, key):
    with pytest.raises(navkit.ConfigError, match=rf"s.toml: obstacles\[0\].motion: .*{key} must be at most 10 m/s"):
        _load(tmp_path, registry, _room_with(group))


@pytest.mark.parametrize(
    "group",
    [
        'count = 3\nmotion = { name = "social_force", preferred_speed_m_s = 10.0 }',
        'count = 3\nmotion = { name = "random_heading", speed_m_s = 10.0 }',
        'count = 3\nmotion = { name = "constant_velocity", velocity_m_s = [6.0, 8.0] }',  # |(6, 8)| = 10 m/s exactly
    ],
    ids=["social_force", "random_heading", "constant_velocity"],
)
def test_an_obstacle_at_the_cap_is_accepted(tmp_path, registry, group):
    from navkit.sim.motion import generate_obstacle_motion

    scenario = _load(tmp_path, registry, _room_with(group))
    assert generate_obstacle_motion(scenario, registry, 0).positions.shape[0] == 3


def test_social_force_at_a_million_metres_a_second_is_one_line_and_exit_2_on_the_command_line(tmp_path, capsys):
    path = tmp_path / "fast.toml"
    path.write_text(_room_with('count = 3\nmotion = { name = "social_force", preferred_speed_m_s = 1e6 }'))
    assert main(["run", str(path), "--planner", "enhanced", "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"navkit: error: {path}: obstacles[0].motion: ")
    assert "preferred_speed_m_s must be at most 10 m/s" in err and "found 1000000.0" in err
    assert not (tmp_path / "out" / "episode.json").exists()


# --- crowd sizes ------------------------------------------------------------------------------


def test_more_obstacles_than_the_cap_are_refused_at_load_with_each_groups_count(tmp_path, registry):
    from navkit.sim.scenario import MAX_OBSTACLES

    assert MAX_OBSTACLES == 10_000
    big = EMPTY_ROOM.replace("[0.0, 10.0]", "[0.0, 1000.0]")
    text = big + (
        '[[obstacles]]\ncount = 5000\nmotion = { name = "random_heading" }\n'
        '[[obstacles]]\ncount = 5001\nmotion = { name = "orca" }\n'
    )
    with pytest.raises(navkit.ConfigError) as refused:
        _load(tmp_path, registry, text)
    assert str(refused.value) == (
        f"{tmp_path / 's.toml'}: obstacles: expected at most 10,000 obstacles (navkit.sim.scenario.MAX_OBSTACLES), "
        "found 10,001 (obstacles[0]: 5000, obstacles[1]: 5001)"
    )
    # 10,000 exactly loads (placing them is the trial's work, not the load's).
    assert sum(g.count for g in _load(tmp_path, registry, text.replace("5001", "5000"), "ok.toml").obstacles) == 10_000


def test_explicit_positions_count_towards_the_cap(tmp_path, registry):
    # 9,999 random starts and 2 explicit ones: 10,001.
    big = EMPTY_ROOM.replace("[0.0, 10.0]", "[0.0, 1000.0]")
    text = big + (
        '[[obstacles]]\ncount = 9999\nmotion = { name = "random_heading" }\n'
        '[[obstacles]]\npositions = [[500.0, 500.0], [600.0, 600.0]]\nmotion = { name = "random_heading" }\n'
    )
    with pytest.raises(navkit.ConfigError, match=r"found 10,001 \(obstacles\[0\]: 9999, obstacles\[1\]: 2\)"):
        _load(tmp_path, registry, text)


# --- count = 0: an empty group --------------------------------------------------------------

# Three walkers in the room's middle, and (where a test adds it) an empty group before or after them.
WALKERS = (
    "count = 3\nradius_m = 0.2\nmin_start_gap_m = 0.3\n"
    'spawn = { x = [3.0, 7.0], y = [3.0, 7.0] }\nmotion = { name = "random_heading" }\n'
)
EMPTY_GROUPS = {
    "constant_velocity": '{ name = "constant_velocity", velocity_m_s = [0.5, 0.0] }',
    "random_heading": '{ name = "random_heading" }',
    "waypoints": '{ name = "waypoints", points = [[5.0, 5.0]] }',
    "social_force": '{ name = "social_force" }',
    "orca": '{ name = "orca" }',
}


def _scenario(tmp_path, registry, groups: list[str], file_name: str):
    return _load(tmp_path, registry, EMPTY_ROOM + "".join(f"[[obstacles]]\n{g}\n" for g in groups), file_name)


def _empty(model: str) -> str:
    return f"count = 0\nmotion = {EMPTY_GROUPS[model]}\n"


def _episode(scenario, registry, seed=7):
    planner = local_planner_for("conventional", scenario, registry)
    result = navkit.sim.episode.run_episode(scenario, planner, registry, seed=seed)
    return {k: v for k, v in result.metrics.items() if not k.endswith("_ms")}, result.trace.arrays()


def _same_episode(a, b) -> bool:
    (metrics_a, trace_a), (metrics_b, trace_b) = a, b
    return (
        metrics_a == metrics_b
        and trace_a.keys() == trace_b.keys()
        and all(np.array_equal(trace_a[k], trace_b[k], equal_nan=trace_a[k].dtype.kind == "f") for k in trace_a)
    )


@pytest.mark.parametrize("model", sorted(EMPTY_GROUPS))
def test_count_0_is_an_empty_group_for_every_motion_model_that_takes_starts(tmp_path, registry, model):
    scenario = _scenario(tmp_path, registry, [_empty(model)], "empty.toml")
    assert scenario.obstacles[0].count == 0
    motion = navkit.sim.motion.generate_obstacle_motion(scenario, registry, 0)
    assert motion.positions.shape == (0, scenario.n_ticks + 1, 2) and motion.reactive == ()


@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(EMPTY_GROUPS))
def test_an_empty_group_after_the_others_leaves_the_episode_as_without_it(tmp_path, registry, model):
    without = _episode(_scenario(tmp_path, registry, [WALKERS], "without.toml"), registry)
    with_empty = _episode(_scenario(tmp_path, registry, [WALKERS, _empty(model)], "with.toml"), registry)
    assert without[1]["true_positions"].shape[1] == 3
    assert _same_episode(with_empty, without)


@pytest.mark.slow
def test_an_empty_group_before_the_others_keeps_its_index_so_the_later_groups_draw_other_streams(tmp_path, registry):
    # Group g's random streams are SeedSequence([seed, g, 0]) (starts) and [seed, g, 1] (motion): an empty
    # group first moves the walkers to g = 1, so they start and walk elsewhere than as group 0 ...
    without = _episode(_scenario(tmp_path, registry, [WALKERS], "without.toml"), registry)
    first = _episode(_scenario(tmp_path, registry, [_empty("orca"), WALKERS], "first.toml"), registry)
    assert not np.array_equal(first[1]["true_positions"][0], without[1]["true_positions"][0])
    # ... and only the index counts, not the empty group's model: any empty group first gives the same episode.
    other = _episode(_scenario(tmp_path, registry, [_empty("waypoints"), WALKERS], "other.toml"), registry)
    assert _same_episode(first, other)


def test_a_sweep_over_crowd_sizes_may_start_at_zero(tmp_path, registry):
    # What the sweep does to each point: the scenario table with obstacles[0].count replaced, loaded.
    for n in (0, 1, 3):
        scenario = _scenario(tmp_path, registry, [WALKERS.replace("count = 3", f"count = {n}")], f"n{n}.toml")
        assert navkit.sim.motion.generate_obstacle_motion(scenario, registry, 1).positions.shape[0] == n


def test_a_group_without_count_or_positions_is_still_refused(tmp_path, registry):
    with pytest.raises(
        navkit.ConfigError, match=r"obstacles\[0\]: expected positions = \[\[x, y\], \.\.\.\] or count = N"
    ):
        _scenario(tmp_path, registry, ['motion = { name = "random_heading" }'], "none.toml")


def test_count_0_for_a_recording_which_supplies_its_own_starts_is_refused(tmp_path, registry):
    # count = 0 would otherwise be read as "not given", and the whole recording replayed.
    (tmp_path / "rec.txt").write_text("0 1 1.0 0.0 1.0 0.0 0.0 0.0\n10 1 1.5 0.0 1.5 0.0 0.0 0.0\n")
    group = 'count = 0\nmotion = { name = "replay", file = "rec.txt", frame_rate_hz = 25.0 }'
    with pytest.raises(
        navkit.ConfigError,
        match=r"obstacles\[0\]: motion model 'replay' supplies its own starts: remove positions and count",
    ):
        _scenario(tmp_path, registry, [group], "replay.toml")


def test_navkit_show_writes_an_empty_group_back_as_count_0(tmp_path, registry, capsys):
    path = tmp_path / "empty.toml"
    path.write_text(EMPTY_ROOM + "[[obstacles]]\n" + _empty("social_force") + "[[obstacles]]\n" + WALKERS)
    assert main(["show", "scenario", str(path)]) == 0
    shown = tmp_path / "shown.toml"
    shown.write_text(capsys.readouterr().out)
    again = load_scenario(str(shown), registry)
    assert [(g.motion.name, g.count) for g in again.obstacles] == [("social_force", 0), ("random_heading", 3)]


# --- the trajectory plot of a large crowd ----------------------------------------------------


def _standing_robot_trace(positions, radii):
    """A trace of len(positions) ticks, the robot standing at (0, 0); positions (T, M, 2)."""
    truth = np.asarray(positions, dtype=float)
    t = truth.shape[0]
    return {
        "time_s": 0.1 * np.arange(t),
        "robot": np.zeros((t, 5)),
        "true_positions": truth,
        "nearest_surface_m": np.full(t, 5.0),
        "final_robot": np.zeros(5),
        "obstacle_ids": np.arange(truth.shape[1]),
        "obstacle_radii": np.asarray(radii, dtype=float),
    }


def test_the_obstacles_drawn_in_full_are_those_that_came_nearest_the_robot():
    from navkit.experiments.figures import obstacles_in_full

    nan = np.nan
    # Two ticks, the robot at (0, 0). Surface gaps: row 0 at (3, 0), r 0.5: 2.5 m; row 1 at (1, 0) then
    # (5, 0), r 0.2: 0.8 m at its nearest; row 2 never present: infinitely far; row 3 at (0, 1), r 0.2: 0.8 m.
    trace = _standing_robot_trace(
        [[[3, 0], [1, 0], [nan, nan], [0, 1]], [[3, 0], [5, 0], [nan, nan], [0, 1]]], [0.5, 0.2, 0.2, 0.2]
    )
    assert obstacles_in_full(trace, 2).tolist() == [1, 3]  # the 0.8 m tie goes to the earlier row, kept in row order
    assert obstacles_in_full(trace, 3).tolist() == [0, 1, 3]
    assert obstacles_in_full(trace, 4).tolist() == [0, 1, 2, 3]  # at most the limit: every one


def test_a_crowd_above_the_limit_draws_the_nearest_in_full_and_the_rest_as_one_collection_named_in_the_legend(room):
    from matplotlib.figure import Figure

    from navkit.experiments.figures import MAX_OBSTACLES_IN_FULL, draw_trajectory

    assert MAX_OBSTACLES_IN_FULL == 64
    # 70 obstacles standing at x = 1, 2, ..., 70 on the robot's axis, radius 0.1: rows 0-63 are the 64 nearest.
    m = 70
    row = np.column_stack([1.0 + np.arange(m), np.zeros(m)])
    ax = Figure().subplots()
    draw_trajectory(ax, room, _standing_robot_trace(np.stack([row] * 4), np.full(m, 0.1)))
    paths = [a for a in ax.get_children() if a.get_gid() == "obstacle-path"]
    (rest,) = [a for a in ax.get_children() if a.get_gid() == "obstacle-path-rest"]
    assert len(paths) == 64 and len(rest.get_segments()) == 6
    np.testing.assert_array_equal([p.get_xdata()[0] for p in paths], 1.0 + np.arange(64))
    np.testing.assert_array_equal([seg[0, 0] for seg in rest.get_segments()], [65.0, 66.0, 67.0, 68.0, 69.0, 70.0])
    assert sorted(t.get_text() for t in ax.texts if t.get_text().startswith("#")) == sorted(f"#{i}" for i in range(64))
    labels = ax.get_legend_handles_labels()[1]
    assert "paths of the other 6 obstacles, thin\n(#id and discs only for the 64 nearest the robot)" in labels


def test_a_crowd_within_the_limit_is_drawn_as_before_one_line_each(room):
    from matplotlib.figure import Figure

    from navkit.experiments.figures import draw_trajectory

    m = 64
    row = np.column_stack([1.0 + np.arange(m), np.zeros(m)])
    ax = Figure().subplots()
    draw_trajectory(ax, room, _standing_robot_trace(np.stack([row] * 4), np.full(m, 0.1)))
    assert len([a for a in ax.get_children() if a.get_gid() == "obstacle-path"]) == 64
    assert [a for a in ax.get_children() if a.get_gid() == "obstacle-path-rest"] == []
