"""smooth_turning: each candidate pays for how much its turn rate changes."""

import numpy as np
import pytest
from navkit_example_plugin.cost_terms import SmoothTurningCost

import navkit
from navkit.testing import make_context
from navkit.testing.conformance import parametrize_with_checks

TURNING_LEFT = navkit.RobotState(0.0, 0.0, 0.0, v=0.5, omega=0.2)  # 0.2 rad/s to the left now


def test_a_held_command_pays_its_distance_from_the_turn_rate_now():
    # From 0.2 rad/s: 0.1 rad/s right is 0.3 away, straight ahead 0.2, holding 0.2 is
    # free, turning harder left at 0.4 is 0.2 away.
    context = make_context(state=TURNING_LEFT, candidates=[[0.5, -0.1], [0.5, 0.0], [0.5, 0.2], [0.5, 0.4]])
    assert np.allclose(SmoothTurningCost().cost(context), [0.3, 0.2, 0.0, 0.2])


def test_a_sequence_swinging_left_then_right_pays_for_both_swings():
    # From straight ahead: 0.3 rad/s left for 1 s (a change of 0.3), then 0.3 rad/s
    # right for 1 s (0.6 more): 0.9 rad/s in all.
    turn = np.where(np.arange(20) < 10, 0.3, -0.3)  # (H,) [rad/s]
    controls = np.stack([np.full(20, 0.5), turn], axis=-1)[None]  # (1, H, 2)
    context = make_context(state=navkit.RobotState(0.0, 0.0, 0.0, v=0.5), controls=controls)
    assert np.allclose(SmoothTurningCost().cost(context), [0.9])


def test_the_dead_band_is_free():
    # 0.3 and 0.2 rad/s of change, less the 0.25 rad/s dead band: 0.05 and nothing.
    context = make_context(state=TURNING_LEFT, candidates=[[0.5, -0.1], [0.5, 0.0]])
    assert np.allclose(SmoothTurningCost(deadband_rad_s=0.25).cost(context), [0.05, 0.0])


def test_a_negative_dead_band_is_refused():
    with pytest.raises(ValueError, match="deadband_rad_s must be a finite number >= 0"):
        SmoothTurningCost(deadband_rad_s=-0.1)


@parametrize_with_checks([SmoothTurningCost()])
def test_navkit_conformance(component, check):
    check(component)
