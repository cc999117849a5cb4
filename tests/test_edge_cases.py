"""Edge cases of scenarios, the simulator and the oracle."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.experiments.compare import local_planner_for
from navkit.sim.episode import run_episode
from navkit.sim.motion import ObstacleMotion
from navkit.sim.scenario import load_scenario
from navkit_builtins.predictors import OraclePredictor

BASE = """
time_limit_s = 10.0
goal_tolerance_m = 0.2
[arena]
x = [0.0, 10.0]
y = [0.0, 10.0]
[robot]
start = [1.0, 1.0]
goal = [GOAL]
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


def test_a_goal_within_the_tolerance_of_the_start_is_refused(tmp_path, registry):
    # 0.1 m apart with a 0.2 m tolerance: the episode would be over before it began.
    path = _write(tmp_path, BASE.replace("GOAL", "1.1, 1.0"))
    with pytest.raises(navkit.ConfigError, match="robot.goal.*within goal_tolerance_m"):
        load_scenario(path, registry)


def test_a_spawn_region_narrower_than_an_obstacle_is_refused(tmp_path, registry):
    # x = [4.0, 4.4] is 0.4 m wide; obstacles of radius 0.5 m need more than 1.0 m.
    text = (
        BASE.replace("GOAL", "9.0, 9.0")
        + """
[[obstacles]]
count = 1
radius_m = 0.5
spawn = { x = [4.0, 4.4], y = [2.0, 8.0] }
motion = { name = "constant_velocity" }
"""
    )
    with pytest.raises(navkit.ConfigError, match=r"obstacles\[0\].spawn.*wider than an obstacle"):
        load_scenario(_write(tmp_path, text), registry)


def test_the_oracle_is_exact_on_the_last_sample_before_an_obstacle_leaves():
    # The obstacle moves +1 m/s along x and is gone after t = 0.3 s (NaN from sample 4 on).
    times = 0.1 * np.arange(8)
    path = np.column_stack([times, np.zeros(8)])[None].copy()
    path[0, 4:] = np.nan
    oracle = OraclePredictor()
    oracle.use_truth(ObstacleMotion(np.array([0]), np.array([0.15]), times, path))
    oracle.observe(navkit.observations([[0.2, 0.0]], 0.15, time_s=0.2, ids=[0]))
    # At 0.3 s, exactly on a sample, the truth is (0.3, 0), whatever the NaN after it.
    np.testing.assert_allclose(oracle.predict(np.array([0.3])).positions[0, 0], [0.3, 0.0], atol=1e-12)


def test_path_length_counts_reversing_as_distance(tmp_path, registry):
    # A robot that may reverse, facing away from a goal 3 m behind it: every metre driven
    # counts, backwards or forwards, so the path is at least the 2.8 m to the tolerance circle.
    text = BASE.replace("GOAL", "4.0, 1.0").replace(
        "start = [1.0, 1.0]", "start = [1.0, 1.0]\nheading_rad = 3.141592653589793\nv_min = -0.5"
    )
    scenario = load_scenario(_write(tmp_path, text), registry)
    result = run_episode(scenario, local_planner_for("enhanced", scenario, registry), registry, seed=0)
    trace = result.trace.arrays()
    driven = float(np.sum(np.abs(trace["command"][:, 0])) * scenario.control_period_s)
    assert result.metrics["path_length_m"] == pytest.approx(driven, rel=1e-9)
    assert result.metrics["path_length_m"] >= 2.8 - 1e-9


def test_a_recordings_last_annotation_survives_float_rounding(tmp_path):
    from navkit.io.pedestrians import read_obsmat

    # Annotated at frames 0..28 step 4 at 10 Hz: the last at exactly 2.8 s, which the
    # sample instant 0.1 * 28 = 2.8000000000000003 must still see.
    rows = [f"{f} 1 {0.1 * f} 0 0 0 0 0" for f in range(0, 29, 4)]
    (tmp_path / "one.txt").write_text("\n".join(rows))
    recording = read_obsmat(tmp_path / "one.txt", frame_rate_hz=10.0)
    positions = recording.positions_at(0.1 * np.arange(29))
    assert np.isfinite(positions[0, 28]).all()
    assert positions[0, 28, 0] == pytest.approx(2.8)
