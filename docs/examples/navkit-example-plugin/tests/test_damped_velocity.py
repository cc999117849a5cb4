"""damped_velocity: constant velocity that dies away with time constant tau_s."""

import math

import numpy as np
import pytest
from navkit_example_plugin.predictors import DampedVelocityPredictor

import navkit
from navkit.testing.conformance import parametrize_with_checks


def seen_moving(predictor, step_m):
    """Obstacle 0 seen at (0, 0) at t = 0 s and at (step_m, 0) at t = 0.1 s."""
    predictor.observe(navkit.observations([[0.0, 0.0]], 0.15, time_s=0.0))
    predictor.observe(navkit.observations([[step_m, 0.0]], 0.15, time_s=0.1))
    return predictor


def test_the_velocity_decays_with_time_constant_tau_s():
    # 0.1 m in 0.1 s: 1 m/s. With tau_s = 0.5 s, 1 s after the latest observation the
    # obstacle has gone 0.5 (1 - e^-2) = 0.4323 m further: x = 0.5323 m; it never gets
    # beyond 0.1 + 0.5 x 1 = 0.6 m.
    predictor = seen_moving(DampedVelocityPredictor(tau_s=0.5), 0.1)
    x = predictor.predict(np.array([0.1, 1.1, 100.0])).positions[0, :, 0]
    assert x == pytest.approx([0.1, 0.1 + 0.5 * (1 - math.exp(-2.0)), 0.6])
    assert x[1] == pytest.approx(0.5323, abs=1e-4)


def test_a_fast_estimate_is_scaled_down_to_max_speed():
    # 0.5 m in 0.1 s is 5 m/s, capped at 2 m/s: at most 0.5 + 0.5 x 2 = 1.5 m.
    predictor = seen_moving(DampedVelocityPredictor(tau_s=0.5, max_speed_m_s=2.0), 0.5)
    assert predictor.predict(np.array([100.0])).positions[0, 0] == pytest.approx([1.5, 0.0])


def test_an_obstacle_seen_for_the_first_time_stays_put():
    predictor = seen_moving(DampedVelocityPredictor(), 0.1)
    predictor.observe(navkit.observations([[0.2, 0.0], [3.0, 1.0]], 0.15, time_s=0.2))
    # Obstacle 0 keeps its 1 m/s (1 - e^-1 = 0.632 m in 1 s); obstacle 1 is new: still.
    positions = predictor.predict(np.array([1.2])).positions[:, 0]
    assert positions == pytest.approx(np.array([[0.2 + (1 - math.exp(-1.0)), 0.0], [3.0, 1.0]]))


@parametrize_with_checks([DampedVelocityPredictor()])
def test_navkit_conformance(component, check):
    check(component)
