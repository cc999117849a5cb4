"""Limits and nonsense in components (issue 21): each refused before any episode with one
line naming the file, the key, what was expected and what was found, or given a meaning.

- MPPI and DWA memory: a tick is estimated at K x H x BYTES_PER_CANDIDATE_STEP (120) bytes
  and refused above MAX_TICK_BYTES (256 MiB = 268,435,456 bytes), that is above
  268,435,456 / 120 = 2,236,962 candidate-steps.
- MPPI parameter sets that cannot move the robot (it starts every episode at rest).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.cli import main
from navkit.components import BYTES_PER_CANDIDATE_STEP, MAX_TICK_BYTES, TrajectoryRequest
from navkit.experiments import build_planner
from navkit.scenario import load_scenario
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
    lines = [f'extends = "{base}"', "[trajectories]"] + [f"{k} = {str(v).lower() if isinstance(v, bool) else v}"
                                                          for k, v in trajectories.items()]
    path = tmp_path / file_name
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.fixture
def room(tmp_path, registry):
    path = tmp_path / "room.toml"
    path.write_text(EMPTY_ROOM)
    return load_scenario(str(path), registry)


# --- memory of one tick: K x H ---------------------------------------------------------------


def test_the_cap_is_the_documented_figure():
    assert (BYTES_PER_CANDIDATE_STEP, MAX_TICK_BYTES) == (120, 256 * 1024**2)


def test_an_mppi_horizon_of_1000_s_is_refused_with_the_keys_and_the_estimate(tmp_path, room, registry):
    # 1000 samples x 10,000 steps = 10,000,000 candidate-steps; x 120 B = 1.2e9 B = 1.1 GiB.
    source = _composition(tmp_path, "enhanced_mppi", horizon_s=1000.0)
    with pytest.raises(navkit.ConfigError) as refused:
        build_planner(source, room, registry)
    message = str(refused.value)
    assert message.startswith(f"{source}: trajectories: trajectory generator 'mppi_sampler': samples = 1000 candidates x 10000 steps")
    assert "(horizon_s = 1000 s / step_s = 0.1 s) = 10,000,000 candidate-steps would take about 1.1 GiB" in message
    assert "the limit is 256 MiB (2,236,962 candidate-steps)" in message


def test_the_mppi_bound_falls_between_2236_and_2237_steps_of_1000_samples(tmp_path, room, registry):
    # 1000 x 2236 x 120 = 268,320,000 <= 268,435,456 < 1000 x 2237 x 120 = 268,440,000.
    build_planner(_composition(tmp_path, "enhanced_mppi", "fits.toml", horizon_s=223.6), room, registry)
    with pytest.raises(navkit.ConfigError, match="samples = 1000 candidates x 2237 steps"):
        build_planner(_composition(tmp_path, "enhanced_mppi", "over.toml", horizon_s=223.7), room, registry)


def test_the_dwa_grid_over_a_long_horizon_is_refused_likewise(tmp_path, room, registry):
    # 11 x 21 samples: at most (11 + 1) x (21 + 2) = 276 candidates. 276 x 8000 x 120 = 264,960,000 fits;
    # 276 x 10,000 x 120 = 331,200,000 does not.
    build_planner(_composition(tmp_path, "enhanced", "fits.toml", horizon_s=800.0), room, registry)
    with pytest.raises(navkit.ConfigError, match=r"trajectories: trajectory generator 'dwa_grid': linear_samples = 11 and "
                                                 r"angular_samples = 21 give up to 276 candidates x 10000 steps"):
        build_planner(_composition(tmp_path, "enhanced", "over.toml", horizon_s=1000.0), room, registry)


def test_dwa_resolution_over_a_long_horizon_is_refused_likewise(tmp_path, room, registry):
    # The default robot (v in [0, 1.5] m/s, omega_max 1.0 rad/s, accelerations 1.5 m/s^2 and 3.0 rad/s^2)
    # under a 0.1 s period: a window of 2 x 1.5 x 0.1 = 0.3 m/s by 2 x 3.0 x 0.1 = 0.6 rad/s; at 0.01 per
    # step, (30 + 2) x (60 + 2) = 1984 candidates. 1984 x 1127 x 120 = 268,312,320 fits the cap;
    # 1984 x 1128 x 120 = 268,550,400 does not.
    limits = room.robot.limits
    assert (limits.v_min, limits.v_max, limits.omega_max, limits.linear_acceleration, limits.angular_acceleration) == (0.0, 1.5, 1.0, 1.5, 3.0)
    table = {"name": '"dwa_resolution"', "linear_resolution": 0.01, "angular_resolution": 0.01}
    build_planner(_composition(tmp_path, "enhanced", "fits.toml", **table, horizon_s=112.7), room, registry)
    with pytest.raises(navkit.ConfigError, match="give up to 1984 candidates x 1128 steps"):
        build_planner(_composition(tmp_path, "enhanced", "over.toml", **table, horizon_s=112.8), room, registry)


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


@pytest.mark.parametrize("sampler", [MPPISampler(sigma_v=0.0), MPPISampler(sigma_v=0.0, sigma_omega=0.0),
                                     MPPISampler(samples=1, keep_previous=True)], ids=["sigma_v=0", "both sigma 0", "one kept sample"])
def test_why_such_a_sampler_never_moves_a_robot_at_rest(sampler):
    # At rest the base sequence is (0, 0) at every step; without noise on v every sample's speed is 0,
    # and so is their weighted average, which is the next tick's base: speed 0 for ever.
    batch = sampler.generate(AT_REST)
    assert np.all(batch.controls[..., 0] == 0.0)


@pytest.mark.parametrize("trajectories, reason", [
    ({"sigma_v": 0.0}, "sigma_v = 0: every sample keeps the previous solution's speed, and the robot starts at rest, so it would never move"),
    ({"sigma_v": 0.0, "sigma_omega": 0.0}, "sigma_v = 0: every sample keeps"),
    ({"samples": 1}, "samples = 1 with keep_previous = true: the only sample is the previous solution without noise"),
])
def test_mppi_sets_that_cannot_move_the_robot_are_refused_with_the_reason(tmp_path, room, registry, trajectories, reason):
    source = _composition(tmp_path, "enhanced_mppi", **trajectories)
    with pytest.raises(navkit.ConfigError) as refused:
        build_planner(source, room, registry)
    assert str(refused.value).startswith(f"{source}: trajectories: trajectory generator 'mppi_sampler': {reason}")


@pytest.mark.parametrize("trajectories", [{"sigma_omega": 0.0}, {"samples": 1, "keep_previous": False}, {"samples": 2}],
                         ids=["sigma_omega=0", "one noisy sample", "two samples"])
def test_mppi_sets_that_can_move_the_robot_are_accepted_and_move_it(tmp_path, room, registry, trajectories):
    planner = build_planner(_composition(tmp_path, "enhanced_mppi", **trajectories), room, registry)
    result = navkit.simulation.run_episode(room, planner, registry, seed=1)
    assert result.metrics["path_length_m"] > 0.1


def test_sigma_v_0_is_accepted_for_a_robot_whose_limits_keep_it_moving(tmp_path, registry):
    # v_min = 0.2 m/s > 0: the limits lift every sample's speed to at least 0.2 m/s.
    path = tmp_path / "room.toml"
    path.write_text(EMPTY_ROOM.replace('goal = [9.0, 5.0]', 'goal = [9.0, 5.0]\nv_min = 0.2'))
    room = load_scenario(str(path), registry)
    planner = build_planner(_composition(tmp_path, "enhanced_mppi", sigma_v=0.0), room, registry)
    result = navkit.simulation.run_episode(room, planner, registry, seed=1)
    assert result.metrics["path_length_m"] > 0.1


def test_an_mppi_set_that_cannot_move_the_robot_is_one_line_and_exit_2_on_the_command_line(tmp_path, capsys):
    source = _composition(tmp_path, "enhanced_mppi", sigma_v=0.0)
    assert main(["run", "case_ii", "--planner", source, "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"{source}: trajectories: trajectory generator 'mppi_sampler': sigma_v = 0" in err
    assert not (tmp_path / "out" / "episode.json").exists()
