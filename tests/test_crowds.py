"""Reactive crowds (social_force, orca): pedestrians walk to goals drawn from the episode's
random stream and react, each tick, to the robot, to the other groups and to the walls."""

from __future__ import annotations

import dataclasses
import importlib.resources
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point

import navkit
from conftest import require_extra
from navkit.errors import ConfigError
from navkit.experiments.compare import local_planner_for
from navkit.plugin.components import CrowdView
from navkit.plugin.robot import RobotState
from navkit.sim.episode import run_episode
from navkit.sim.motion import generate_obstacle_motion
from navkit.sim.scenario import load_scenario

MODELS = {"social_force": ("pysocialforce", "SocialForce"), "orca": ("pyrvo", "Orca")}


def model_class(name: str) -> type:
    from navkit_builtins import crowds

    if name == "social_force":  # through navkit's import, which keeps pysocialforce's logging quiet
        try:
            crowds.import_pysocialforce(name)
        except ConfigError:
            pass
    require_extra(MODELS[name][0], "crowd")

    return getattr(crowds, MODELS[name][1])


# One pedestrian (radius 0.2 m) walks from (-4, 0.05) to a fixed goal at (4, 0.05): head on
# at a robot (radius 0.1 m) standing at the origin, facing it, 5 cm off the robot's centre.
# Touching is a centre distance of 0.3 m. The 40 m arena puts every wall beyond either
# model's reach, so on its own the pedestrian's only pull is along +x: a straight line.
START = np.array([[-4.0, 0.05]])
GOAL = (4.0, 4.0, 0.05, 0.05)  # goals_region of zero size: a fixed goal
ARENA = shapely.box(-20.0, -20.0, 20.0, 20.0)
STANDING = RobotState(0.0, 0.0, np.pi)


def walk(model, robot=None, other=None, static=None, ticks=100, start=START) -> np.ndarray:
    """The pedestrian's path (ticks + 1, 2) [m], every 0.1 s, stepped with CrowdView directly;
    ``other``: one still obstacle (radius 0.1 m) of another group there."""
    crowd = model.start(
        start,
        np.random.default_rng(0),
        radii=np.full(len(start), 0.2),
        period_s=0.1,
        arena=ARENA,
        static_geometry=static,
    )
    others = np.zeros((0, 2)) if other is None else np.array([other], dtype=float)
    position, velocity, path = start, np.zeros_like(start), [start[0]]
    for k in range(ticks):
        view = CrowdView(
            0.1 * k,
            0.1,
            position,
            velocity,
            robot,
            0.1,
            others,
            np.zeros_like(others),
            np.full(len(others), 0.1),
            static,
            ARENA,
        )
        moved = crowd.step(view)
        velocity, position = (moved - position) / 0.1, moved
        path.append(position[0])
    return np.array(path)


def closest_approach(path: np.ndarray) -> float:
    """The least distance [m] of the path, straight between ticks, to the origin."""
    return LineString(path).distance(Point(0.0, 0.0))


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("what", ["robot", "other group"])
def test_a_pedestrian_that_sees_the_robot_or_another_group_walks_round_it(name, what):
    seen = {"sees_robot": True} if what == "robot" else {"sees_others": True}
    model = model_class(name)(goals_region=GOAL, **seen)
    path = walk(model, robot=STANDING) if what == "robot" else walk(model, other=(0.0, 0.0))
    # social_force: 0.37 m aside, 0.364 m from the centre at the closest; orca (gap 0.1 m):
    # 0.36 m aside and 0.4 m = 0.3 m contact + the gap. Both clear the 0.3 m contact, and
    # swerve by more than four times the 5 cm the pedestrian was off the centre.
    assert closest_approach(path) > 0.3
    assert np.abs(path[:, 1] - 0.05).max() > 0.2
    assert np.hypot(*(path[-1] - [4.0, 0.05])) < 0.6  # and still reaches its goal (within 0.5 m it may stop)


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("what", ["robot", "other group"])
def test_a_pedestrian_that_does_not_see_it_walks_straight_through_it(name, what):
    blind = {"sees_robot": False} if what == "robot" else {"sees_others": False}
    model = model_class(name)(goals_region=GOAL, **blind)
    path = walk(model, robot=STANDING) if what == "robot" else walk(model, other=(0.0, 0.0))
    # Straight along y = 0.05 (orca keeps positions in float32: 0.05 to 1e-9), through the
    # robot: 5 cm from its centre, well inside the 0.3 m contact.
    assert np.abs(path[:, 1] - 0.05).max() < 1e-6
    assert closest_approach(path) == pytest.approx(0.05, abs=1e-6)
    assert path[-1, 0] > 3.5 - 1e-6  # on to its goal: social_force halts 0.5 m short, orca on it


@pytest.mark.parametrize("name", MODELS)
def test_a_pedestrian_does_not_walk_into_a_wall_on_its_way(name):
    # A 1 m x 2 m box stands across the straight line to the goal.
    box = shapely.box(-0.5, -1.0, 0.5, 1.0)
    path = walk(model_class(name)(goals_region=GOAL), static=box, ticks=150)
    assert LineString(path).distance(box) > 0.2 - 1e-6  # never nearer than its radius


SCENARIO = """
name = "one_pedestrian"
seed = 1
control_period_s = 0.1
time_limit_s = 8.0
[arena]
x = [-6.0, 6.0]
y = [-6.0, 6.0]
[robot]
start = [0.0, 0.0]
heading_rad = 3.141592653589793
goal = [0.0, 5.0]
v_max = 0.001
[[obstacles]]
positions = [[-4.0, 0.05]]
radius_m = 0.2
motion = {{ name = "{name}", goals_region = [4.0, 4.0, 0.05, 0.05], sees_robot = {sees} }}
"""


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_in_an_episode_a_pedestrian_that_sees_the_robot_misses_it_and_one_that_does_not_runs_into_it(
    name, tmp_path, registry
):
    # The robot of SCENARIO stands (v_max 1 mm/s: under 1 cm in the 8 s) on the pedestrian's way.
    model_class(name)
    outcomes = {}
    for sees in (True, False):
        path = tmp_path / f"{sees}.toml"
        path.write_text(SCENARIO.format(name=name, sees=str(sees).lower()))
        sc = load_scenario(path, registry)
        result = run_episode(sc, local_planner_for("conventional", sc, registry), registry, seed=1)
        assert np.abs(result.trace.arrays()["robot"][:, :2]).max() < 0.01
        outcomes[sees] = (result.metrics["outcome"], result.metrics["min_clearance_m"])
    assert outcomes[True][0] == "timeout" and outcomes[True][1] > 0.0
    assert outcomes[False][0] == "collision"


def shipped(name: str) -> Path:
    return Path(str(importlib.resources.files("navkit_scenarios"))) / f"{name}.toml"


@pytest.mark.slow
def test_the_same_seed_gives_the_same_crowd_and_another_seed_another(registry):
    require_extra("pysocialforce", "crowd")
    sc = dataclasses.replace(load_scenario(shipped("crowd_sfm_12"), registry), time_limit_s=3.0)

    def true_positions(seed: int) -> np.ndarray:
        result = run_episode(
            sc,
            local_planner_for("enhanced", sc, registry),
            registry,
            seed=seed,
            motion=generate_obstacle_motion(sc, registry, seed),
        )
        return result.trace.arrays()["true_positions"]

    first, again, other = true_positions(5), true_positions(5), true_positions(6)
    assert first.shape == (30, 12, 2) and np.array_equal(first, again)  # 30 ticks of 0.1 s, bit for bit
    assert not np.array_equal(first[-1], other[-1])


@pytest.mark.parametrize("name", MODELS)
def test_goals_come_from_the_episodes_random_stream_only(name):
    model = model_class(name)()
    starts = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 1.0]])

    def goals(seed: int) -> np.ndarray:
        crowd = model.start(
            starts, np.random.default_rng(seed), radii=np.full(3, 0.2), period_s=0.1, arena=shapely.box(0, 0, 12, 12)
        )
        return crowd.goals

    assert np.array_equal(goals(1), goals(1))
    assert not np.allclose(goals(1), goals(2))
    # inside the arena, 0.5 m (wall_clearance_m) clear of its edge
    assert ((goals(1) >= 0.5) & (goals(1) <= 11.5)).all()


@pytest.mark.parametrize("name, module", [(n, m) for n, (m, _) in MODELS.items()])
def test_a_missing_extra_is_named_in_one_line(name, module, monkeypatch):
    model = model_class(name)()
    monkeypatch.setitem(sys.modules, module, None)  # import now fails
    with pytest.raises(ConfigError) as raised:
        model.start(START, np.random.default_rng(0), radii=np.full(1, 0.2), period_s=0.1, arena=ARENA)
    assert (
        str(raised.value) == f"motion model {name!r}: needs {module}, the optional extra navkit[crowd]: "
        'pip install ".[crowd]" (from the checkout)'
    )


def test_importing_pysocialforce_leaves_the_folder_and_the_root_logger_alone(tmp_path, monkeypatch):
    # pysocialforce 1.1 opens ./file.log and sets the root logger to DEBUG on import
    require_extra("pysocialforce", "crowd")
    import logging

    for module in [m for m in sys.modules if m == "pysocialforce" or m.startswith("pysocialforce.")]:
        monkeypatch.delitem(sys.modules, module)
    monkeypatch.chdir(tmp_path)
    level, handlers = logging.getLogger().level, list(logging.getLogger().handlers)
    from navkit_builtins.crowds import import_pysocialforce

    import_pysocialforce("social_force")
    assert list(tmp_path.iterdir()) == []
    assert (logging.getLogger().level, logging.getLogger().handlers) == (level, handlers)


@pytest.mark.parametrize("name", MODELS)
def test_a_goals_region_with_no_room_is_refused_in_one_line(name):
    model = model_class(name)(goals_region=(0.0, 0.0, 0.0, 0.0))  # inside a wall
    with pytest.raises(
        ConfigError,
        match=rf"motion model '{name}': goals_region: \[0.0, 0.0, 0.0, 0.0\] has no point inside the arena "
        r"0.5 m clear of its edge and the static geometry",
    ):
        model.start(
            START,
            np.random.default_rng(0),
            radii=np.full(1, 0.2),
            period_s=0.1,
            arena=ARENA,
            static_geometry=shapely.box(-1, -1, 1, 1),
        )


@pytest.mark.parametrize(
    "key, value, message",
    [
        (
            "goal_radius_m",
            0.3,
            r"goal_radius_m must be >= 0.5 \(pysocialforce halts a pedestrian within 0.5 m of its goal\), found 0.3",
        ),
        ("social_factor", 0.0, r"social_factor must be a finite positive number, found 0.0"),
        (
            "goals_region",
            [5.0, 4.0, 0.0, 1.0],
            r"goals_region must be \[x_min, x_max, y_min, y_max\], finite, min <= max",
        ),
    ],
)
def test_bad_social_force_parameters_are_refused_at_the_scenarios_key(key, value, message, tmp_path, registry):
    text = SCENARIO.format(name="social_force", sees="true").replace(
        "sees_robot = true", f"sees_robot = true, {key} = {value}"
    )
    text = text.replace("goals_region = [4.0, 4.0, 0.05, 0.05], ", "") if key == "goals_region" else text
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(navkit.NavkitError, match=message):
        load_scenario(tmp_path / "bad.toml", registry)
