"""Reactive motion models: stepped every tick inside the episode, seeing the robot, the
other groups and the static geometry; the same crowd for every planner of a trial."""

from __future__ import annotations

import types
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.experiments.compare import local_planner_for
from navkit.plugin.components import Crowd, CrowdView, ReactiveMotionModel
from navkit.sim.episode import run_episode
from navkit.sim.motion import generate_obstacle_motion, open_loop
from navkit.sim.scenario import load_scenario

SEEN: list[CrowdView] = []  # every view a Walker received, for the tests to read


@dataclass(frozen=True)
class Walker(ReactiveMotionModel):
    """Walks at ``speed_m_s`` along +x, and waits while the robot is within ``wait_m``."""

    name = "walker"
    speed_m_s: float = 1.0
    wait_m: float = 0.0
    jitter_m: float = 0.0

    def start(self, start_positions, rng, *, radii, period_s, arena, static_geometry=None, scenario_dir="."):
        model = self

        class Walking(Crowd):
            def step(self, view: CrowdView) -> np.ndarray:
                SEEN.append(view)
                waiting = np.zeros(len(view.positions), dtype=bool)
                if view.robot is not None:
                    waiting = np.hypot(*(view.positions - [view.robot.x, view.robot.y]).T) < model.wait_m
                noise = rng.normal(0.0, model.jitter_m, view.positions.shape) if model.jitter_m else 0.0
                return view.positions + np.where(waiting[:, None], 0.0, [model.speed_m_s * view.period_s, 0.0]) + noise

        return Walking()


@pytest.fixture
def walker_registry() -> navkit.ComponentRegistry:
    plugin = types.SimpleNamespace(register_motion_models=navkit.hookimpl(lambda: [Walker]))
    return navkit.load_plugins(load_external=False, plugins=[plugin]).registry


SCENARIO = """
name = "walkers"
seed = 1
control_period_s = 0.1
time_limit_s = {limit}
[arena]
x = [-5.0, 15.0]
y = [-5.0, 5.0]
[robot]
start = [0.0, 0.0]
goal = [10.0, 0.0]
[[obstacles]]
positions = [[2.0, -3.0], [4.0, 3.0]]
radius_m = 0.2
motion = {{ name = "walker", speed_m_s = {speed}, wait_m = {wait}, jitter_m = {jitter} }}
[[obstacles]]
positions = [[6.0, 2.0]]
radius_m = 0.3
motion = {{ name = "constant_velocity", velocity_m_s = [0.0, -0.5] }}
"""


def scenario(tmp_path: Path, registry, speed=1.0, wait=0.0, jitter=0.0, limit=3.0) -> navkit.Scenario:
    path = tmp_path / "walkers.toml"
    path.write_text(SCENARIO.format(speed=speed, wait=wait, jitter=jitter, limit=limit))
    return load_scenario(path, registry)


def test_the_trials_motion_holds_only_the_start_of_a_reactive_group(tmp_path, walker_registry):
    sc = scenario(tmp_path, walker_registry)
    motion = generate_obstacle_motion(sc, walker_registry, 1)
    assert len(motion.reactive) == 1 and motion.reactive[0].rows == slice(0, 2)
    assert (
        np.array_equal(motion.positions[:2, 0], [[2.0, -3.0], [4.0, 3.0]]) and np.isnan(motion.positions[:2, 1:]).all()
    )
    assert np.isfinite(motion.positions[2]).all()  # the scripted group is generated as before


def test_an_episode_steps_the_crowd_each_tick_with_the_robot_and_the_other_groups(tmp_path, walker_registry):
    sc = scenario(tmp_path, walker_registry)
    motion = generate_obstacle_motion(sc, walker_registry, 1)
    SEEN.clear()
    result = run_episode(sc, local_planner_for("enhanced", sc, walker_registry), walker_registry, seed=1, motion=motion)
    ticks = result.metrics["ticks"]
    assert len(SEEN) == ticks
    trace = result.trace.arrays()
    # 1 m/s along +x: after k ticks, 0.1 k m further, exactly
    k = np.arange(ticks)
    assert np.allclose(trace["true_positions"][:, 0], np.column_stack([2.0 + 0.1 * k, np.full(ticks, -3.0)]))
    for i in (0, 5, ticks - 1):
        view = SEEN[i]
        assert view.now_s == pytest.approx(0.1 * i) and view.period_s == 0.1
        assert (view.robot.x, view.robot.y) == tuple(trace["robot"][i, :2])
        # the other group: the constant-velocity obstacle where it is at the tick, at its velocity
        assert np.allclose(view.others_positions, [[6.0, 2.0 - 0.05 * i]]) and np.allclose(view.others_radii, [0.3])
        assert np.allclose(view.others_velocities, [[0.0, -0.5]] if i > 0 else [[0.0, 0.0]])
        assert np.allclose(view.velocities, [[1.0, 0.0]] * 2 if i > 0 else 0.0)
    # the trial's motion is not touched: the next planner starts from the same crowd
    assert np.isnan(motion.positions[:2, 1:]).all()


def test_a_pedestrian_that_waits_for_the_robot_is_where_the_robot_let_it_be(tmp_path, walker_registry):
    # One planner drives, the other stays put. The walker starting at (2, -3), 3.61 m from
    # the robot's start, waits while the robot is within 3.7 m: for ever beside a robot that
    # stays; beside one that drives along +x, until it is past x = 2 + sqrt(3.7^2 - 3^2) = 4.17 m.
    sc = scenario(tmp_path, walker_registry, wait=3.7, limit=8.0)
    motion = generate_obstacle_motion(sc, walker_registry, 1)
    driving = run_episode(
        sc, local_planner_for("enhanced", sc, walker_registry), walker_registry, seed=1, motion=motion
    )
    still = tmp_path / "still.toml"
    still.write_text(
        '[predictor]\nname = "static"\n[planner]\nname = "dwa"\n[[cost_terms]]\nname = "velocity"\nweight = 0.0\n'
        '[[cost_terms]]\nname = "heading"\nweight = 1.0\n[trajectories]\nname = "dwa_grid"\nlinear_samples = 1\n'
    )
    staying = run_episode(
        sc, local_planner_for(str(still), sc, walker_registry), walker_registry, seed=1, motion=motion, record=True
    )
    a, b = driving.trace.arrays(), staying.trace.arrays()
    assert np.array_equal(a["true_positions"][0], b["true_positions"][0])  # the same crowd at the start
    assert np.allclose(b["true_positions"][:, 0], [2.0, -3.0])  # beside the robot that stays: waits throughout
    robot_x, walker = a["robot"][:, 0], a["true_positions"][:, 0]
    near = np.hypot(walker[:, 0] - robot_x, walker[:, 1] - a["robot"][:, 1]) < 3.7
    assert near[0] and not near.all()  # the driving robot came and went
    moved = np.diff(walker[:, 0]) > 0  # tick i moved the walker iff the robot was beyond 3.7 m at tick i
    assert np.array_equal(moved, ~near[:-1])


def test_every_planner_of_a_trial_gets_the_same_random_stream(tmp_path, walker_registry):
    sc = scenario(tmp_path, walker_registry, speed=0.0, jitter=0.05)
    motion = generate_obstacle_motion(sc, walker_registry, 7)
    runs = [
        run_episode(sc, local_planner_for("enhanced", sc, walker_registry), walker_registry, seed=7, motion=motion)
        for _ in range(2)
    ]
    first, second = (r.trace.arrays()["true_positions"] for r in runs)
    assert np.array_equal(first, second)
    other = run_episode(
        sc,
        local_planner_for("enhanced", sc, walker_registry),
        walker_registry,
        seed=8,
        motion=generate_obstacle_motion(sc, walker_registry, 8),
    )
    assert not np.array_equal(other.trace.arrays()["true_positions"][:5, :2], first[:5, :2])


def test_the_oracle_predictor_is_refused_among_reactive_obstacles(tmp_path, walker_registry):
    sc = scenario(tmp_path, walker_registry)
    oracle = tmp_path / "oracle.toml"
    oracle.write_text(
        '[predictor]\nname = "oracle"\n[planner]\nname = "dwa"\n[[cost_terms]]\nname = "heading"\nweight = 1.0\n'
    )
    with pytest.raises(
        navkit.NavkitError,
        match=r"predictor 'oracle' reads the true future, which .* does not have before the episode: "
        r"obstacles\[0\]\.motion \(walker\) react to the robot",
    ):
        run_episode(sc, local_planner_for(str(oracle), sc, walker_registry), walker_registry, seed=1)


def test_open_loop_runs_the_crowd_without_a_robot(tmp_path, walker_registry):
    sc = scenario(tmp_path, walker_registry, wait=100.0)  # waits near any robot: there is none
    motion = open_loop(sc, generate_obstacle_motion(sc, walker_registry, 1))
    assert motion.reactive == () and np.isfinite(motion.positions).all()
    assert np.allclose(motion.positions[0, -1], [2.0 + 0.1 * (len(motion.times_s) - 1), -3.0])
