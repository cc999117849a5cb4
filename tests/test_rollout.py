"""The unicycle rollout (SPEC section 1, Eq. 14) and its time axis."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navkit.plugin.robot import RobotState
from navkit.plugin.rollout import rollout, rollout_time_axis

ORIGIN = RobotState(0.0, 0.0, 0.0)


# --- time axis -------------------------------------------------------------------------


def test_time_axis_has_one_entry_per_step():
    # 2 s in steps of 0.1 s: 20 steps.
    assert rollout_time_axis(2.0, 0.1).shape == (20,)


def test_time_axis_runs_from_one_step_to_the_horizon():
    t = rollout_time_axis(2.0, 0.1)
    # The first instant is one step after now (now itself is the current pose), the last the horizon.
    assert t[0] == pytest.approx(0.1, abs=1e-12)
    assert t[-1] == pytest.approx(2.0, abs=1e-12)


def test_time_axis_is_evenly_spaced_by_the_step():
    t = rollout_time_axis(1.5, 0.25)
    # 1.5 / 0.25 = 6 steps: 0.25, 0.5, ..., 1.5.
    np.testing.assert_allclose(t, [0.25, 0.5, 0.75, 1.0, 1.25, 1.5], atol=1e-12)


def test_time_axis_of_a_single_step_is_the_horizon():
    np.testing.assert_allclose(rollout_time_axis(0.5, 0.5), [0.5], atol=1e-12)


@pytest.mark.parametrize("horizon, step", [(1.05, 0.1), (1.0, 0.3), (0.05, 0.1)])
def test_time_axis_rejects_a_horizon_that_is_not_a_whole_number_of_steps(horizon, step):
    # 10.5, 3.33.. and 0.5 steps respectively.
    with pytest.raises(ValueError):
        rollout_time_axis(horizon, step)


@pytest.mark.parametrize("horizon, step", [(0.0, 0.1), (-1.0, 0.1), (1.0, 0.0), (1.0, -0.1)])
def test_time_axis_rejects_non_positive_horizon_or_step(horizon, step):
    with pytest.raises(ValueError):
        rollout_time_axis(horizon, step)


# --- rollout ---------------------------------------------------------------------------


def test_rollout_shape_is_candidates_by_steps_by_pose():
    candidates = np.array([[0.0, 0.0], [0.5, 0.1], [1.0, -0.2], [1.5, 1.0]])
    out = rollout(ORIGIN, candidates, rollout_time_axis(2.0, 0.1))
    # 4 candidates, 20 steps, (x, y, theta).
    assert out.shape == (4, 20, 3)


def test_straight_line_rollout_advances_v_times_t():
    t = rollout_time_axis(2.0, 0.1)
    out = rollout(ORIGIN, np.array([[0.8, 0.0]]), t)
    # Facing +x without turning: x = v t, y = 0, theta = 0.
    np.testing.assert_allclose(out[0, :, 0], 0.8 * t, atol=1e-12)
    np.testing.assert_allclose(out[0, :, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(out[0, :, 2], 0.0, atol=1e-12)


def test_straight_line_rollout_follows_the_initial_heading():
    state = RobotState(1.0, -2.0, math.pi / 3)
    t = rollout_time_axis(1.0, 0.1)
    out = rollout(state, np.array([[1.2, 0.0]]), t)
    # Along (cos 60, sin 60) = (0.5, sqrt(3)/2) from (1, -2).
    np.testing.assert_allclose(out[0, :, 0], 1.0 + 1.2 * t * 0.5, atol=1e-12)
    np.testing.assert_allclose(out[0, :, 1], -2.0 + 1.2 * t * math.sqrt(3) / 2, atol=1e-12)


def test_pure_rotation_stays_in_place_and_turns_omega_times_t():
    state = RobotState(2.0, 3.0, 0.5)
    t = rollout_time_axis(2.0, 0.1)
    out = rollout(state, np.array([[0.0, -0.7]]), t)
    # v = 0: position fixed; theta = theta0 + omega t.
    np.testing.assert_allclose(out[0, :, 0], 2.0, atol=1e-12)
    np.testing.assert_allclose(out[0, :, 1], 3.0, atol=1e-12)
    np.testing.assert_allclose(out[0, :, 2], 0.5 - 0.7 * t, atol=1e-12)


def test_standing_still_keeps_the_pose():
    state = RobotState(-1.0, 4.0, 2.0)
    out = rollout(state, np.array([[0.0, 0.0]]), rollout_time_axis(1.0, 0.1))
    np.testing.assert_allclose(out[0], np.tile([-1.0, 4.0, 2.0], (10, 1)), atol=1e-12)


def test_euler_arc_with_quarter_turn_steps_traces_a_unit_square():
    # v = 1 m/s, omega = pi/2 rad/s, dt = 1 s. Eq. 14 moves along the heading held at the
    # start of each step, then turns: (0,0,0) -> (1,0,pi/2) -> (1,1,pi) -> (0,1,3pi/2) -> (0,0,2pi).
    out = rollout(ORIGIN, np.array([[1.0, math.pi / 2]]), rollout_time_axis(4.0, 1.0))
    expected = [[1.0, 0.0, math.pi / 2], [1.0, 1.0, math.pi], [0.0, 1.0, 1.5 * math.pi], [0.0, 0.0, 2 * math.pi]]
    np.testing.assert_allclose(out[0], expected, atol=1e-12)


def test_euler_arc_first_steps_match_hand_computed_update():
    state = RobotState(0.5, -0.25, 0.3)
    v, omega, dt = 1.2, 0.8, 0.1
    out = rollout(state, np.array([[v, omega]]), rollout_time_axis(0.3, dt))
    # Eq. 14 by hand, step by step (heading at the start of each step: 0.3, 0.38, 0.46):
    x1 = 0.5 + 1.2 * math.cos(0.3) * 0.1
    y1 = -0.25 + 1.2 * math.sin(0.3) * 0.1
    x2 = x1 + 1.2 * math.cos(0.38) * 0.1
    y2 = y1 + 1.2 * math.sin(0.38) * 0.1
    x3 = x2 + 1.2 * math.cos(0.46) * 0.1
    y3 = y2 + 1.2 * math.sin(0.46) * 0.1
    expected = [[x1, y1, 0.38], [x2, y2, 0.46], [x3, y3, 0.54]]
    np.testing.assert_allclose(out[0], expected, rtol=0, atol=1e-12)


def test_euler_arc_is_not_the_exact_circle():
    # Eq. 14 is the discrete update, not the exact arc: after one 1 s step at omega = pi/2
    # the robot is at (v dt, 0), whereas the exact arc of radius 2/pi ends at (2/pi, 2/pi).
    out = rollout(ORIGIN, np.array([[1.0, math.pi / 2]]), np.array([1.0]))
    np.testing.assert_allclose(out[0, 0, :2], [1.0, 0.0], atol=1e-12)


def test_heading_is_unwrapped():
    out = rollout(ORIGIN, np.array([[0.0, 1.0]]), rollout_time_axis(8.0, 1.0))
    # 8 s at 1 rad/s: 8 rad, more than 2 pi, not wrapped back.
    assert out[0, -1, 2] == pytest.approx(8.0, abs=1e-12)


def test_non_uniform_time_axis_uses_each_interval_as_its_step():
    out = rollout(ORIGIN, np.array([[1.0, 1.0]]), np.array([0.5, 1.5]))
    # Step 1: dt = 0.5 from 0 -> (0.5, 0, 0.5). Step 2: dt = 1.0 along heading 0.5 -> theta 1.5.
    expected = [[0.5, 0.0, 0.5], [0.5 + math.cos(0.5), math.sin(0.5), 1.5]]
    np.testing.assert_allclose(out[0], expected, atol=1e-12)


def test_each_candidate_is_rolled_out_independently():
    candidates = np.array([[1.0, 0.0], [0.0, 1.0]])
    out = rollout(ORIGIN, candidates, rollout_time_axis(1.0, 0.5))
    # Row 0 drives straight (x = t); row 1 spins on the spot (theta = t).
    np.testing.assert_allclose(out[0], [[0.5, 0.0, 0.0], [1.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(out[1], [[0.0, 0.0, 0.5], [0.0, 0.0, 1.0]], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-10, 10),
    y=st.floats(-10, 10),
    theta=st.floats(-math.pi, math.pi),
    v=st.floats(0.0, 1.5),
    omega=st.floats(-1.0, 1.0),
)
def test_every_euler_step_moves_v_dt_along_the_heading_at_its_start(x, y, theta, v, omega):
    dt = 0.1
    out = rollout(RobotState(x, y, theta), np.array([[v, omega]]), rollout_time_axis(1.0, dt))
    poses = np.vstack([[x, y, theta], out[0]])
    step = np.diff(poses, axis=0)
    # Eq. 14: dx = v cos(theta_k) dt, dy = v sin(theta_k) dt, dtheta = omega dt.
    np.testing.assert_allclose(step[:, 0], v * np.cos(poses[:-1, 2]) * dt, atol=1e-9)
    np.testing.assert_allclose(step[:, 1], v * np.sin(poses[:-1, 2]) * dt, atol=1e-9)
    np.testing.assert_allclose(step[:, 2], omega * dt, atol=1e-9)


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 999),
    k=st.integers(1, 300),
    h=st.integers(1, 60),
    uneven=st.booleans(),
    integration=st.sampled_from(["move_then_turn", "turn_then_move"]),
)
def test_the_compiled_rollout_gives_numpy_bits(seed, k, h, uneven, integration):
    # navkit[fast]'s rollout of held commands against numpy's, every pose bit for bit, over
    # any commands, starts far from the origin and uneven steps.
    from conftest import require_extra
    from navkit import kernels

    require_extra("numba", "fast")
    rng = np.random.default_rng(seed)
    candidates = np.stack([rng.uniform(-2, 2, k), rng.uniform(-3, 3, k)], axis=1)
    time_axis = np.cumsum(rng.uniform(0.01, 0.3, h)) if uneven else rollout_time_axis(0.1 * h, 0.1)
    state = RobotState(*rng.uniform(-50, 50, 2), rng.uniform(-10, 10), 0.5, 0.1)
    poses, before = {}, kernels.selected_kernel()
    try:
        for name in kernels.KERNELS:
            kernels.use_kernel(name)
            poses[name] = rollout(state, candidates, time_axis, integration)
    finally:
        kernels.use_kernel(before)
    np.testing.assert_array_equal(poses["numba"].view(np.uint64), poses["numpy"].view(np.uint64))
