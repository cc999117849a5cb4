"""navkit scenarios as Gymnasium environments (navkit.envs, the extra navkit[gym]).

The environment steps navkit's own episode (navkit.sim.episode.Episode), so a local
planner acting through it must give exactly what ``navkit run`` gives on the same seed;
and it must pass Gymnasium's own checker.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

import navkit
from conftest import require_extra

gymnasium = require_extra("gymnasium", "gym")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from navkit.envs import ENV_ID, NavigationEnv, RewardInputs, crowdnav_reward, observation_layout  # noqa: E402
from navkit.experiments.compare import local_planner_for  # noqa: E402
from navkit.sim.episode import run_episode  # noqa: E402


@pytest.fixture(scope="module")
def registry():
    return navkit.load_plugins().registry


def run_policy(env: NavigationEnv, seed: int, act) -> dict:
    """One episode of ``act(observation, info) -> action``; the last info."""
    observation, info = env.reset(seed=seed)
    while True:
        observation, _, terminated, truncated, info = env.step(act(observation, info))
        if terminated or truncated:
            return info


@pytest.mark.parametrize("action", ["velocity", "candidate"])
def test_gymnasiums_checker_passes(action, registry):
    env = NavigationEnv("case_ii", "enhanced", action=action, registry=registry)
    with warnings.catch_warnings():
        # Gymnasium recommends normalised action boxes and finite observation bounds: advice,
        # not API errors; the spaces are in the robot's units on purpose (docs/gym.md).
        warnings.filterwarnings("ignore", message=".*(symmetric and normalized|infinity).*")
        check_env(env, skip_render_check=True)  # no render modes: nothing to render


def test_registered_with_gymnasium_under_its_id():
    env = gymnasium.make(ENV_ID, scenario="head_on")
    observation, _ = env.reset(seed=3)
    assert observation.shape == (len(observation_layout(1)),)
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "seeds"), [("case_ii", (1, 2, 3)), ("crowd_sfm_12", (1, 2))])
def test_the_enhanced_planner_as_policy_gives_what_navkit_run_gives(scenario, seeds, registry):
    # Tuning-range seeds: this is a check of sameness, no figure is read from it.
    env = NavigationEnv(scenario, "enhanced", registry=registry)
    for seed in seeds:
        info = run_policy(env, seed, lambda observation, info: info["planner_command"])
        ran = run_episode(env.scenario, local_planner_for("enhanced", env.scenario, registry), registry, seed=seed)
        assert info["metrics"] == ran.metrics, seed


def test_a_candidate_index_acts_as_the_candidate(registry):
    # conventional on head_on: an admissible candidate every tick of the first second, so
    # the planner's own index is a row, and acting with it replays its episode.
    env = NavigationEnv("head_on", "conventional", action="candidate", registry=registry)
    by_index = run_policy(env, 4, lambda observation, info: info["planner_index"])
    velocity = NavigationEnv("head_on", "conventional", registry=registry)
    by_command = run_policy(velocity, 4, lambda observation, info: info["planner_command"])
    assert by_index["metrics"] == by_command["metrics"]


def test_a_velocity_outside_the_window_is_clipped_into_it(registry):
    # From rest, 0.1 s at 1.5 m/s^2 reaches 0.15 m/s, and 0.1 s at 3 rad/s^2 turns 0.3 rad/s.
    env = NavigationEnv("head_on", "enhanced", registry=registry)
    env.reset(seed=0)
    limits = env.scenario.robot.limits
    _, _, _, _, info = env.step(np.array([10.0, -10.0]))
    dv, dw = limits.linear_acceleration * 0.1, limits.angular_acceleration * 0.1
    assert info["command"] == pytest.approx([dv, -dw])


def test_an_index_past_the_ticks_candidates_is_read_as_the_last(registry):
    env = NavigationEnv("head_on", "enhanced", action="candidate", registry=registry)
    _, info = env.reset(seed=0)
    last = info["candidates"][-1]
    _, _, _, _, after = env.step(env.action_space.n - 1)
    assert len(info["candidates"]) < env.action_space.n and after["command"] == pytest.approx(last)


def test_the_observation_says_where_the_robot_the_goal_and_the_walker_are(registry):
    # head_on: robot at (2, 5) facing +x, goal (18, 5); one walker at (17, 5) at -1 m/s.
    env = NavigationEnv("head_on", "enhanced", registry=registry)
    first, _ = env.reset(seed=0)
    names = observation_layout(env.max_obstacles)
    at = {name: first[k] for k, name in enumerate(names)}
    assert (at["x_m"], at["y_m"], at["theta_rad"], at["goal_x_m"], at["goal_y_m"]) == (2.0, 5.0, 0.0, 18.0, 5.0)
    assert (at["obstacle0.dx_m"], at["obstacle0.dy_m"], at["obstacle0.radius_m"]) == (15.0, 0.0, 0.25)
    assert at["obstacle0.vx_m_s"] == 0.0 and at["obstacle0.present"] == 1.0  # first seen: no velocity yet
    second, _, _, _, _ = env.step(np.array([0.0, 0.0]))
    at = {name: second[k] for k, name in enumerate(names)}
    assert at["obstacle0.vx_m_s"] == pytest.approx(-1.0) and at["obstacle0.vy_m_s"] == pytest.approx(0.0)


def test_a_seeded_reset_repeats_and_the_resets_after_it_are_the_same_for_every_policy(registry):
    one, two = (NavigationEnv("case_ii", "enhanced", registry=registry) for _ in range(2))
    a, _ = one.reset(seed=11)
    b, _ = two.reset(seed=11)
    assert np.array_equal(a, b)
    one.step(np.array([0.0, 0.0]))  # different actions in between
    two.step(np.array([1.5, 1.0]))
    a, _ = one.reset()
    b, _ = two.reset()
    assert np.array_equal(a, b) and one.episode.seed == two.episode.seed


def test_crowdnavs_reward_and_a_reward_of_ones_own(registry):
    env = NavigationEnv("head_on", "enhanced", registry=registry)
    env.reset(seed=0)
    inputs = RewardInputs(env.episode, env.episode.state, (0.0, 0.0), 0.1, "")
    assert crowdnav_reward(inputs) == pytest.approx((0.1 - 0.2) * 0.5 * 0.1)
    assert crowdnav_reward(RewardInputs(env.episode, env.episode.state, (0.0, 0.0), 5.0, "goal")) == 1.0
    assert crowdnav_reward(RewardInputs(env.episode, env.episode.state, (0.0, 0.0), -0.1, "collision")) == -0.25
    own = NavigationEnv("head_on", "enhanced", reward=lambda inputs: inputs.command[0], registry=registry)
    own.reset(seed=0)
    _, reward, _, _, info = own.step(np.array([0.1, 0.0]))
    assert reward == pytest.approx(info["command"][0]) == pytest.approx(0.1)


def test_an_unknown_action_kind_is_refused_with_the_valid_ones(registry):
    with pytest.raises(navkit.ConfigError, match="velocity, candidate"):
        NavigationEnv("head_on", action="torque", registry=registry)


def test_without_the_extra_the_import_names_it():
    blocker = (
        "import importlib.abc, sys\n"
        "class No(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name.split('.')[0] == 'gymnasium': raise ModuleNotFoundError(name)\n"
        "sys.meta_path.insert(0, No())\n"
        "import navkit.envs\n"
    )
    done = subprocess.run([sys.executable, "-c", blocker], capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "navkit[gym]" in done.stderr
