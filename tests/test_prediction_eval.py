"""Prediction accuracy (ADE/FDE), the oracle, and components given on the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.assembly.composition import parse_component_spec
from navkit.cli.main import main
from navkit.experiments.compare import compare, local_planner_for, with_sensors
from navkit.experiments.prediction_eval import evaluate_predictors
from navkit.sim.episode import run_episode
from navkit.sim.motion import generate_obstacle_motion
from navkit.sim.scenario import load_scenario

STRAIGHT_LINE = """
name = "straight_line"
seed = 3
control_period_s = 0.1
time_limit_s = 4.0
[arena]
x = [0.0, 10.0]
y = [0.0, 10.0]
[robot]
start = [1.0, 1.0]
goal = [9.0, 1.0]
[[obstacles]]
positions = [[2.0, 5.0], [6.0, 8.0]]
motion = { name = "constant_velocity", velocity_m_s = [0.5, -0.25] }
"""


@pytest.fixture
def straight_line(tmp_path: Path, registry) -> navkit.sim.scenario.Scenario:
    path = tmp_path / "straight_line.toml"
    path.write_text(STRAIGHT_LINE)
    return load_scenario(path, registry)


def specs(registry, *texts):
    return [parse_component_spec(t, "predictor", registry, "test") for t in texts]


def test_linear_prediction_of_constant_velocity_motion_is_exact(straight_line, registry):
    # Obstacles move at a constant (0.5, -0.25) m/s: from two exact positions the linear
    # predictor extrapolates the true path, so every displacement error is 0 (to rounding).
    (score,) = evaluate_predictors(straight_line, registry, specs(registry, "linear"), horizon_s=1.0)
    assert score.ade_m < 1e-12 and score.fde_m < 1e-12 and score.samples > 0


def test_static_prediction_errs_by_the_distance_travelled(straight_line, registry):
    # Staying put is wrong by |v| t: |v| = hypot(0.5, 0.25) = 0.559 m/s, so at the end of a
    # 1 s horizon FDE = 0.559 m and ADE = 0.559 x mean(0.1, ..., 1.0) = 0.559 x 0.55 m.
    (score,) = evaluate_predictors(straight_line, registry, specs(registry, "static"), horizon_s=1.0)
    speed = np.hypot(0.5, 0.25)
    assert score.fde_m == pytest.approx(speed * 1.0, rel=1e-9)
    assert score.ade_m == pytest.approx(speed * 0.55, rel=1e-9)


def test_the_oracles_error_is_zero_under_any_noise(registry):
    scenario = with_sensors(load_scenario("case_ii", registry), ["gaussian:sigma_m=0.2"], registry)
    (score,) = evaluate_predictors(scenario, registry, specs(registry, "oracle"), horizon_s=2.0)
    # Zero up to the rounding of interpolating between samples of the true motion.
    assert score.samples > 1000 and score.ade_m < 1e-12 and score.fde_m < 1e-12


def test_the_oracle_drives_on_the_true_future_in_an_episode(registry):
    scenario = load_scenario("case_ii", registry)
    motion = generate_obstacle_motion(scenario, registry, 1000)
    planner = local_planner_for("docs/noise/enhanced_oracle.toml", scenario, registry)
    result = run_episode(scenario, planner, registry, seed=1000, motion=motion)
    trace = result.trace.arrays()
    # The predictions recorded at tick 10 are the true positions 0.1..2.0 s later.
    steps = np.arange(1, 21)
    np.testing.assert_allclose(trace["predicted_positions"][10], motion.positions[:, 10 + steps], atol=1e-12)


def test_noise_makes_the_linear_predictor_worse(registry):
    scenario = load_scenario("case_ii", registry)
    noisy = with_sensors(scenario, ["gaussian:sigma_m=0.1"], registry)
    (clean,) = evaluate_predictors(scenario, registry, specs(registry, "linear"), horizon_s=2.0)
    (blurred,) = evaluate_predictors(noisy, registry, specs(registry, "linear"), horizon_s=2.0)
    # A velocity from two positions 0.1 s apart carries noise of sqrt(2) x 0.1 / 0.1 = 1.4 m/s
    # per axis: far more than the error the random turning causes.
    assert blurred.ade_m > clean.ade_m + 0.3


def test_horizon_steps_must_be_whole_control_periods(straight_line, registry):
    with pytest.raises(navkit.NavkitError, match="whole control periods"):
        evaluate_predictors(straight_line, registry, specs(registry, "linear"), horizon_s=1.0, step_s=0.25)


# --- components on the command line ------------------------------------------------------------


def test_a_spec_with_parameters_is_read_as_toml_values(registry):
    spec = parse_component_spec(
        'kalman:measurement_std=0.2,dynamics="constant_acceleration"', "predictor", registry, "--predictors"
    )
    assert spec.name == "kalman" and spec.params == {"measurement_std": 0.2, "dynamics": "constant_acceleration"}
    assert spec.label == 'kalman:measurement_std=0.2,dynamics="constant_acceleration"'


def test_a_spec_with_an_unknown_parameter_lists_the_valid_ones(registry):
    with pytest.raises(navkit.ConfigError) as info:
        parse_component_spec("gaussian:sigma=0.1", "sensor", registry, "--sensor")
    assert "did you mean 'sigma_m'" in str(info.value)


def test_a_spec_with_an_unknown_name_suggests_one(registry):
    with pytest.raises(navkit.ConfigError) as info:
        parse_component_spec("gausian", "sensor", registry, "--sensor")
    assert "did you mean 'gaussian'" in str(info.value)


def test_compare_with_a_sensor_chain_records_it_and_differs_from_perfect_sensing(tmp_path, registry):
    path = tmp_path / "straight_line.toml"
    path.write_text(STRAIGHT_LINE)
    noisy = compare(str(path), ["enhanced"], trials=1, sensors=["gaussian:sigma_m=0.3"]).results
    clean = compare(str(path), ["enhanced"], trials=1).results
    assert noisy["sensors"] == ["gaussian:sigma_m=0.3"] and clean["sensors"] == ["perfect"]
    assert noisy["planners"]["enhanced"]["episodes"] != clean["planners"]["enhanced"]["episodes"]


def test_predict_eval_command_prints_json(capsys, tmp_path):
    path = tmp_path / "straight_line.toml"
    path.write_text(STRAIGHT_LINE)
    assert (
        main(
            [
                "predict-eval",
                str(path),
                "--predictors",
                "static",
                "linear",
                "--trials",
                "1",
                "--horizon-s",
                "1.0",
                "--json",
            ]
        )
        == 0
    )
    document = json.loads(capsys.readouterr().out)
    names = [p["predictor"] for p in document["predictors"]]
    assert names == ["static", "linear"] and document["predictors"][1]["ade_m"] < 1e-9
