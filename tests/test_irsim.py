"""ir-sim's robot driven by a navkit local planner (navkit.adapters.irsim, the extra
navkit[irsim]): the navkit planner steps ir-sim's own world, with ir-sim's own RVO
obstacles, and its limits are the robot's own, so ir-sim never has to clip a command.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from conftest import require_extra

os.environ.setdefault("MPLBACKEND", "Agg")  # ir-sim imports matplotlib; no display here
irsim = require_extra("irsim", "irsim")

from navkit.adapters.irsim import IrsimDriver  # noqa: E402

WORLD = Path(__file__).with_name("irsim_world.yaml")


def make_env():
    env = irsim.make(str(WORLD), display=False, save_ani=False)
    env.set_random_seed(3)
    return env


def test_the_limits_are_the_ir_sim_robots_own():
    # irsim_world.yaml: radius 0.2 m, vel_max [1.0, 1.0], vel_min [0.0, -1.0], acce [1.5, 3.0]
    driver = IrsimDriver(make_env(), "enhanced")
    limits = driver.limits
    assert (limits.radius_m, limits.v_min, limits.v_max, limits.omega_max) == pytest.approx((0.2, 0.0, 1.0, 1.0))
    assert (limits.linear_acceleration, limits.angular_acceleration) == (1.5, 3.0)
    assert driver.period_s == 0.1


def test_each_step_commands_within_what_ir_sim_accepts_and_moves_its_robot():
    env = make_env()
    driver = IrsimDriver(env, "enhanced")
    before = np.asarray(env.get_robot_state(), dtype=float).ravel()[:2].copy()
    for _ in range(5):
        decision = driver.step()
        v, omega = decision.command
        assert 0.0 <= v <= 1.0 and -1.0 <= omega <= 1.0
        velocity = np.asarray(env.robot.velocity, dtype=float).ravel()[:2]
        assert velocity == pytest.approx([v, omega])  # ir-sim took the command unclipped
    after = np.asarray(env.get_robot_state(), dtype=float).ravel()[:2]
    assert math.dist(after, (9.0, 9.0)) < math.dist(before, (9.0, 9.0))


@pytest.mark.slow
def test_the_enhanced_planner_takes_ir_sims_robot_to_its_goal_among_its_rvo_obstacles():
    env = make_env()
    driver = IrsimDriver(env, "enhanced")
    for _ in range(400):
        if env.done():
            break
        driver.step()
    end = np.asarray(env.get_robot_state(), dtype=float).ravel()[:2]
    assert env.done() and math.dist(end, (9.0, 9.0)) < 0.3  # ir-sim's goal threshold
