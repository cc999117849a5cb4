"""The tick context's shared distance arrays against brute-force computations."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from navkit.kernels import SWEEP_EXACT_BELOW_M
from navkit.plugin.robot import RobotState
from navkit.testing import make_context


def brute_force_sweep(ctx, path):
    """Closest approach per (candidate, step, obstacle), sampling each step 401 times."""
    k, h, _ = ctx.trajectories.shape
    robot = np.concatenate([np.broadcast_to(ctx.state.position, (k, 1, 2)), ctx.trajectories[:, :, :2]], axis=1)
    obstacle = np.concatenate([ctx.obstacles.positions[:, None, :], path], axis=1)
    s = np.linspace(0.0, 1.0, 401)[:, None, None, None]
    out = np.empty((k, h, len(ctx.obstacles)))
    for n in range(len(ctx.obstacles)):
        r = robot[None, :, :-1] + s * (robot[None, :, 1:] - robot[None, :, :-1])  # (S, K, H, 2)
        o = obstacle[n][None, None, :-1] + s * (obstacle[n][None, None, 1:] - obstacle[n][None, None, :-1])
        out[:, :, n] = np.linalg.norm(r - o, axis=-1).min(axis=0) - ctx.contact_distance[n]
    return out


@settings(max_examples=15, deadline=None)
@given(
    v=st.floats(0.0, 1.5),
    omega=st.floats(-1.0, 1.0),
    positions=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=4),
    speed=st.floats(0.0, 1.05),
    heading=st.floats(-3.14, 3.14),
)
def test_sweep_distance_is_the_closest_approach_wherever_it_is_near(v, omega, positions, speed, heading):
    velocity = speed * np.array([np.cos(heading), np.sin(heading)])
    ctx = make_context(
        state=RobotState(0.0, 0.0, 0.3, v, omega),
        candidates=None,
        obstacle_positions=positions,
        obstacle_velocities=[velocity] * len(positions),
    )
    exact = brute_force_sweep(ctx, ctx.prediction.positions)
    got = ctx.sweep_distance_to_predicted
    near = exact < SWEEP_EXACT_BELOW_M - 0.05
    # 401 samples of a step of at most 0.26 m lie 6.4e-4 m apart: the brute force is high by at most ~3.2e-4 m.
    np.testing.assert_allclose(got[near], exact[near], atol=5e-4)
    # Elsewhere the value never understates the distance below the exact threshold.
    assert np.all(got[~near] >= SWEEP_EXACT_BELOW_M - 0.05 - 5e-4)


def test_sweep_to_a_still_obstacle_uses_its_current_position():
    # Straight at 1 m/s past an obstacle at (0.55, 0.3): closest approach 0.3 m centre to
    # centre during the step from 0.5 s to 0.6 s, i.e. 0.3 - 0.25 = 0.05 m of surface gap.
    ctx = make_context(candidates=[[1.0, 0.0]], obstacle_positions=[[0.55, 0.3]])
    assert abs(ctx.sweep_distance_to_current[0, 5, 0] - 0.05) < 1e-9
