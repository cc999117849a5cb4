"""navkit and navground (0.7) both ways, behind the extra navkit[navground].

- navground's behaviours (HL, ORCA, HRVO, SocialForce) as the navkit selector
  ``navground``, driving navkit's robot in navkit scenarios;
- a navkit composition as the navground behaviour ``Navkit``, driving a two-wheel
  differential-drive agent in navground's own Cross scenario, from an experiment YAML.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import navkit
from conftest import require_extra
from navkit.plugin import CandidateEvaluation, RobotState
from navkit.testing import make_context
from navkit.testing.conformance import run_checks

ROOT = Path(__file__).resolve().parent.parent
BEHAVIORS = ("HL", "ORCA", "HRVO", "SocialForce")


@pytest.fixture(scope="module")
def navground():
    core = require_extra("navground.core", "navground")
    sim = require_extra("navground.sim", "navground")
    sim.load_plugins()  # navground's own plugin loading: finds navkit's through its entry points
    return core, sim


@pytest.fixture(scope="module")
def registry():
    return navkit.load_plugins().registry


def everything_admissible(context) -> CandidateEvaluation:
    k = len(context.candidates)
    return CandidateEvaluation(("heading",), np.array([1.0]), np.zeros((1, k)), np.ones(k, dtype=bool))


# --- navground's behaviours in navkit -----------------------------------------------------


@pytest.mark.parametrize("behavior", BEHAVIORS)
def test_each_navground_behaviour_passes_navkits_conformance_suite(navground, behavior):
    from navkit_builtins.navground_selectors import NavgroundSelector

    outcomes = run_checks(NavgroundSelector(behavior=behavior))
    assert outcomes and all(o.passed for o in outcomes), [o for o in outcomes if not o.passed]


@pytest.mark.parametrize("behavior", BEHAVIORS)
def test_in_free_space_each_drives_at_the_window_edge_straight_at_the_goal(navground, behavior):
    # At rest facing a goal 5 m ahead, nobody around: every behaviour wants the goal's
    # direction at the robot's speed, so the command is the window's top speed, 0 + 1.5 x
    # 0.1 = 0.15 m/s, without turning.
    from navkit_builtins.navground_selectors import NavgroundSelector

    context = make_context(state=RobotState(0.0, 0.0, 0.0), goal=(5.0, 0.0))
    v, omega = NavgroundSelector(behavior=behavior).select(context, everything_admissible(context)).command
    assert v == pytest.approx(0.15, abs=1e-6) and omega == pytest.approx(0.0, abs=1e-6)


def test_hl_turns_away_from_a_walker_coming_head_on(navground):
    from navkit_builtins.navground_selectors import NavgroundSelector

    moving = RobotState(0.0, 0.0, 0.0, 1.0, 0.0)
    ahead = make_context(
        state=moving, goal=(8.0, 0.0), obstacle_positions=[[2.0, 0.02]], obstacle_velocities=[[-1.0, 0.0]]
    )
    v, omega = NavgroundSelector(behavior="HL").select(ahead, everything_admissible(ahead)).command
    assert abs(omega) > 0.1 or v < 1.0  # it turns off the line or slows: the free answer is (1.15, 0)


@pytest.mark.slow
@pytest.mark.parametrize("behavior", BEHAVIORS)
def test_each_runs_an_episode_of_a_navkit_crossing_scenario(navground, registry, behavior, tmp_path):
    from navkit.experiments.compare import local_planner_for
    from navkit.sim.episode import run_episode
    from navkit.sim.scenario import load_scenario

    composition = tmp_path / f"navground_{behavior}.toml"
    composition.write_text(
        f'[predictor]\nname = "linear"\n\n[selector]\nname = "navground"\nbehavior = "{behavior}"\n\n'
        '[[cost_terms]]\nname = "heading"\nweight = 1.0\n'
    )
    scenario = load_scenario("square_crossing", registry)
    result = run_episode(scenario, local_planner_for(str(composition), scenario, registry), registry, seed=1)
    start, goal = scenario.robot.start, scenario.robot.goal
    final = result.trace.final_robot
    assert result.metrics["outcome"] in ("goal", "collision", "timeout")
    assert math.dist(final[:2], goal) < math.dist(start, goal) - 2.0  # it went a good part of the way


# --- navkit in navground -------------------------------------------------------------------

CROSS = """
steps: {steps}
time_step: 0.1
runs: {runs}
record_pose: true
record_twist: true
scenario:
  type: Cross
  side: 8
  target_margin: 0.5
  tolerance: 0.5
  groups:
    - number: 1
      type: thymio
      kinematics: {{type: 2WDiff, wheel_axis: 0.1, max_speed: 1.0}}
      behavior: {{type: Navkit, planner: enhanced}}
      state_estimation: {{type: NavkitBounded, range: 5.0}}
      radius: 0.25
    - number: 4
      kinematics: {{type: 2WDiff, wheel_axis: 0.1, max_speed: 1.0}}
      behavior: {{type: ORCA}}
      state_estimation: {{type: Bounded, range: 5.0}}
      radius: 0.25
"""


def test_a_navkit_composition_drives_a_navground_agent_in_the_cross_scenario(navground):
    _, sim = navground
    experiment = sim.load_experiment(CROSS.format(steps=300, runs=2))
    experiment.run()
    for run in experiment.runs.values():
        poses = np.asarray(run.poses)  # (steps, agents, 3): x, y, theta; agent 0 is navkit's
        twists = np.asarray(run.twists)
        assert np.isfinite(poses).all()
        path = np.hypot(*np.diff(poses[:, 0, :2], axis=0).T).sum()
        assert path > 3.0  # it drives: 300 steps of 0.1 s toward the Cross targets
        speed = np.hypot(twists[:, 0, 0], twists[:, 0, 1])
        assert speed.max() <= 1.0 + 1e-6  # within the 2WDiff agent's top speed


def test_navkits_state_estimation_gives_each_neighbour_its_agents_unique_id(navground):
    core, sim = navground
    world = sim.load_experiment(CROSS.format(steps=1, runs=1)).scenario.make_world(seed=3)
    agent = world.agents[0]
    agent.state_estimation.range = 100.0  # every other agent in range
    world.update(0.1)  # a step runs every state estimation
    ids = [n.id for n in agent.behavior.environment_state.neighbors]
    assert len(ids) == len(set(ids)) == 4
    assert set(ids) == {other._uid for other in world.agents[1:]}


def test_without_the_extra_the_selector_names_it(monkeypatch):
    import sys

    from navkit_builtins.navground_selectors import NavgroundSelector

    monkeypatch.setitem(sys.modules, "navground.core", None)  # import now fails
    context = make_context()
    with pytest.raises(navkit.ConfigError) as raised:
        NavgroundSelector().select(context, everything_admissible(context))
    assert "selector 'navground'" in str(raised.value) and "navkit[navground]" in str(raised.value)
