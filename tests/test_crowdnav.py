"""CrowdNav's circle crossing as navkit draws and moves it (plugins/crowdnav.py; the
scenarios crowdnav_circle_crossing and crowdnav_circle_crossing_visible).

The figures come from CrowdNav's rules, not from navkit's output: starts within the
noise of the 4 m circle, goals opposite, every gap at least the radii plus 0.2 m; a human
alone walks straight at v_pref; a seen robot in a human's way bends its path.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import box

import navkit
from conftest import require_extra
from navkit.plugin import CrowdView, RobotState
from navkit.testing.conformance import run_checks
from navkit_builtins.crowdnav import CrowdNavCircleCrossing


@pytest.fixture(autouse=True)
def _extra():
    require_extra("pyrvo", "crowd")


def starts(seed: int, **model) -> np.ndarray:
    return CrowdNavCircleCrossing(**model).draw_starts(
        np.random.default_rng(seed), radius_m=0.3, robot_start=(0.0, -4.0), robot_goal=(0.0, 4.0), robot_radius_m=0.3
    )


@pytest.mark.parametrize("seed", range(20))
def test_starts_lie_near_the_circle_and_keep_crowdnavs_gaps(seed):
    s = starts(seed)
    assert s.shape == (5, 2)
    # on the 4 m circle, moved by at most half of v_pref = 1 m/s on each axis
    r = np.hypot(*s.T)
    assert (r >= 4.0 - 0.5 * math.sqrt(2) - 1e-12).all() and (r <= 4.0 + 0.5 * math.sqrt(2) + 1e-12).all()
    # each start keeps 0.3 + 0.3 + 0.2 m to the robot's start and goal and to every earlier
    # human's start and goal (the goal is the point opposite)
    robot = np.array([[0.0, -4.0], [0.0, 4.0]])
    for i, p in enumerate(s):
        earlier = np.vstack([robot, s[:i], -s[:i]])
        assert (np.hypot(*(earlier - p).T) >= 0.8 - 1e-12).all()


def test_the_same_stream_draws_the_same_starts_and_another_draws_others():
    assert np.array_equal(starts(3), starts(3)) and not np.allclose(starts(3), starts(4))


def test_it_passes_the_conformance_suite():
    outcomes = run_checks(CrowdNavCircleCrossing())
    assert all(o.passed for o in outcomes), [o for o in outcomes if not o.passed]


def view(positions, velocities, robot=None) -> CrowdView:
    return CrowdView(
        now_s=0.0,
        period_s=0.25,
        positions=np.asarray(positions, dtype=float),
        velocities=np.asarray(velocities, dtype=float),
        robot=robot,
        robot_radius_m=0.3,
        others_positions=np.zeros((0, 2)),
        others_velocities=np.zeros((0, 2)),
        others_radii=np.zeros(0),
        static_geometry=None,
        arena=box(-10, -10, 10, 10),
    )


def test_a_human_alone_walks_straight_at_its_preferred_speed():
    # Alone at (4, 0), its goal (-4, 0) 8 m away: RVO2 with no neighbour takes the
    # preferred velocity, (-1, 0) m/s, so one 0.25 s step ends at (3.75, 0).
    model = CrowdNavCircleCrossing(human_num=1)
    crowd = model.start(
        np.array([[4.0, 0.0]]), np.random.default_rng(0), radii=np.full(1, 0.3), period_s=0.25, arena=None
    )
    moved = crowd.step(view([[4.0, 0.0]], [[0.0, 0.0]]))
    assert moved == pytest.approx(np.array([[3.75, 0.0]]), abs=1e-6)


def test_a_visible_robot_in_the_way_bends_a_humans_path_and_an_invisible_one_does_not():
    robot = RobotState(2.5, 0.05, math.pi, 1.0, 0.0)  # 1.5 m ahead, coming at 1 m/s: contact in 0.6 s
    paths = {}
    for sees in (False, True):
        model = CrowdNavCircleCrossing(human_num=1, sees_robot=sees)
        crowd = model.start(
            np.array([[4.0, 0.0]]), np.random.default_rng(0), radii=np.full(1, 0.3), period_s=0.25, arena=None
        )
        paths[sees] = crowd.step(view([[4.0, 0.0]], [[-1.0, 0.0]], robot=robot))[0]
    assert paths[False] == pytest.approx([3.75, 0.0], abs=1e-6)
    assert math.dist(paths[True], paths[False]) > 1e-3  # it steps aside or slows


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["crowdnav_circle_crossing", "crowdnav_circle_crossing_visible"])
def test_the_scenarios_run_with_crowdnavs_step_limits_and_goal(scenario):
    registry = navkit.load_plugins().registry
    from navkit.experiments.compare import local_planner_for
    from navkit.sim.episode import run_episode
    from navkit.sim.scenario import load_scenario

    s = load_scenario(scenario, registry)
    assert (s.control_period_s, s.time_limit_s, s.goal_tolerance_m, s.stop_on_collision) == (0.25, 24.0, 0.3, True)
    assert (s.robot.limits.radius_m, s.robot.limits.v_max) == (0.3, 1.0)
    result = run_episode(s, local_planner_for("enhanced", s, registry), registry, seed=1)
    humans = result.motion.positions
    assert humans.shape[0] == 5 and np.isfinite(humans[:, 0]).all()
    assert result.metrics["outcome"] in ("goal", "collision", "timeout")
