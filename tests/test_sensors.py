"""Built-in sensors (plugins/sensors.py): gaussian noise, dropout and latency, alone, chained
and in an episode, with statistical tolerances derived from the standard error.

Statistical tests draw from a fixed seed, so they are deterministic; their tolerances are
5 standard errors of the estimate, so they would pass for almost every seed (a 5-sigma
normal deviation has probability below 6e-7), not only the one used.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from navkit.experiments.compare import local_planner_for
from navkit.plugin.obstacles import ObstacleObservations
from navkit.sim.episode import run_episode
from navkit.sim.scenario import load_scenario
from navkit.testing.conformance import run_checks
from navkit_builtins.sensors import DropoutSensor, GaussianSensor, LatencySensor, PerfectSensor

N_OBSTACLES = 500  # obstacles per tick in the statistical tests
N_TICKS = 20  # ticks per statistical test


def crowd(time_s: float = 0.0, n: int = N_OBSTACLES) -> ObstacleObservations:
    """n obstacles on a 1 m grid row, ids 10, 11, ..., radius 0.2 m."""
    positions = np.stack([np.arange(n, dtype=float), np.full(n, 3.0)], axis=1)
    return ObstacleObservations(10 + np.arange(n), positions, np.full(n, 0.2), time_s)


def walking(n_ticks: int) -> list[ObstacleObservations]:
    """Ticks 0.1 s apart: track 1 walks at (1, 0) m/s; track 2 is seen on even ticks only,
    so the ids differ from tick to tick and a shift by k ticks shows in them."""
    seq = []
    for i in range(n_ticks):
        ids, positions = [1], [[0.1 * i, 0.0]]
        if i % 2 == 0:
            ids.append(2)
            positions.append([5.0, 0.05 * i])
        seq.append(ObstacleObservations(np.array(ids), np.array(positions), np.full(len(ids), 0.15), 0.1 * i))
    return seq


def reset(sensor, seed: int = 0):
    sensor.reset(np.random.default_rng(seed))
    return sensor


def gaussian_errors(sigma: float, seed: int = 0) -> np.ndarray:
    """Position errors (N_TICKS * N_OBSTACLES, 2) [m] of the gaussian sensor."""
    sensor = reset(GaussianSensor(sigma_m=sigma), seed)
    errors = []
    for i in range(N_TICKS):
        truth = crowd(0.1 * i)
        errors.append(sensor.sense(truth).positions - truth.positions)
    return np.concatenate(errors)


def dropout_kept(p: float, seed: int = 0) -> np.ndarray:
    """(N_TICKS, N_OBSTACLES) bool, True where the dropout sensor kept the obstacle."""
    sensor = reset(DropoutSensor(probability=p), seed)
    truth = crowd()
    return np.array([np.isin(truth.ids, sensor.sense(truth).ids) for _ in range(N_TICKS)])


def same(a: ObstacleObservations, b: ObstacleObservations) -> bool:
    return (
        np.array_equal(a.ids, b.ids)
        and np.array_equal(a.positions, b.positions)
        and np.array_equal(a.radii, b.radii)
        and a.time_s == b.time_s
    )


# --- gaussian --------------------------------------------------------------------------------


def test_gaussian_noise_has_zero_mean():
    sigma = 0.1
    errors = gaussian_errors(sigma).ravel()
    # Standard error of the mean of n independent N(0, sigma^2) draws: sigma / sqrt(n).
    assert abs(errors.mean()) < 5 * sigma / math.sqrt(errors.size)


def test_gaussian_noise_has_standard_deviation_sigma():
    sigma = 0.1
    errors = gaussian_errors(sigma).ravel()
    # Standard error of a normal sample's standard deviation: sigma / sqrt(2 n).
    assert abs(errors.std(ddof=1) - sigma) < 5 * sigma / math.sqrt(2 * errors.size)


def test_gaussian_noise_is_independent_between_x_and_y():
    errors = gaussian_errors(0.1)
    r = np.corrcoef(errors[:, 0], errors[:, 1])[0, 1]
    # The sample correlation of n independent pairs has standard error about 1 / sqrt(n).
    assert abs(r) < 5 / math.sqrt(len(errors))


def test_gaussian_noise_is_drawn_afresh_every_tick():
    sensor = reset(GaussianSensor(sigma_m=0.1))
    truth = crowd(n=5)
    first, second = sensor.sense(truth), sensor.sense(truth)
    # Continuous draws: two ticks giving one identical coordinate has probability zero.
    assert not np.any(first.positions == second.positions)


def test_gaussian_keeps_ids_radii_and_time():
    truth = crowd(time_s=1.7, n=5)
    out = reset(GaussianSensor(sigma_m=0.1)).sense(truth)
    assert np.array_equal(out.ids, truth.ids) and np.array_equal(out.radii, truth.radii) and out.time_s == 1.7


def test_gaussian_with_zero_sigma_returns_the_input_unchanged():
    truth = crowd(n=5)
    assert reset(GaussianSensor(sigma_m=0.0)).sense(truth) is truth


# --- dropout ---------------------------------------------------------------------------------


@pytest.mark.parametrize("p", [0.1, 0.5, 0.9])
def test_dropout_miss_rate_is_the_probability(p):
    missed = ~dropout_kept(p)
    # Standard error of a proportion over n independent trials: sqrt(p (1 - p) / n).
    assert abs(missed.mean() - p) < 5 * math.sqrt(p * (1 - p) / missed.size)


def test_dropout_misses_are_independent_from_tick_to_tick():
    p = 0.5
    missed = ~dropout_kept(p)
    both = missed[1:] & missed[:-1]
    # Independent ticks: missed on two consecutive ticks with probability p^2.
    q = p * p
    assert abs(both.mean() - q) < 5 * math.sqrt(q * (1 - q) / both.size)


def test_dropout_with_probability_zero_keeps_every_detection():
    assert dropout_kept(0.0).all()


def test_dropout_with_probability_one_drops_every_detection():
    assert not dropout_kept(1.0).any()


def test_dropout_passes_the_survivors_through_unchanged():
    truth = crowd(time_s=0.4, n=50)
    out = reset(DropoutSensor(probability=0.5)).sense(truth)
    keep = np.isin(truth.ids, out.ids)
    assert 0 < len(out) < len(truth), "set-up: some kept, some dropped"
    assert same(out, ObstacleObservations(truth.ids[keep], truth.positions[keep], truth.radii[keep], 0.4))


# --- latency ---------------------------------------------------------------------------------


@pytest.mark.parametrize("k", [0, 1, 3])
def test_latency_reports_the_input_of_k_ticks_ago(k):
    seq = walking(10)
    sensor = reset(LatencySensor(ticks=k))
    out = [sensor.sense(obs) for obs in seq]
    # From tick k on, tick i reports tick i - k: ids, positions, radii and time_s.
    assert all(same(out[i], seq[i - k]) for i in range(k, len(seq)))


def test_latency_reports_the_oldest_input_until_k_ticks_have_passed():
    seq = walking(10)
    sensor = reset(LatencySensor(ticks=3))
    out = [sensor.sense(obs) for obs in seq[:3]]
    # Ticks 0, 1, 2 have no input 3 ticks earlier: the first one is the oldest there is.
    assert all(same(o, seq[0]) for o in out)


def test_latency_reset_forgets_the_previous_episode():
    seq = walking(6)
    sensor = reset(LatencySensor(ticks=2))
    for obs in seq:
        sensor.sense(obs)
    reset(sensor)
    # The next episode's first tick has nothing older than itself.
    assert same(sensor.sense(seq[3]), seq[3])


# --- chains ----------------------------------------------------------------------------------


def chained_gaussian_dropout(sigma: float, p: float):
    """Truth, and what gaussian then dropout report, over N_TICKS ticks; each sensor with its
    own stream, as the simulator gives them."""
    gaussian, dropout = reset(GaussianSensor(sigma_m=sigma), 1), reset(DropoutSensor(probability=p), 2)
    truth = crowd()
    return truth, [dropout.sense(gaussian.sense(truth)) for _ in range(N_TICKS)]


def test_gaussian_then_dropout_misses_at_the_dropout_rate():
    p = 0.3
    truth, outs = chained_gaussian_dropout(0.1, p)
    n = N_TICKS * len(truth)
    miss_rate = 1 - sum(len(o) for o in outs) / n
    # Standard error of a proportion over n trials.
    assert abs(miss_rate - p) < 5 * math.sqrt(p * (1 - p) / n)


def test_gaussian_then_dropout_reports_the_survivors_with_gaussian_noise():
    sigma = 0.1
    truth, outs = chained_gaussian_dropout(sigma, 0.3)
    # Ids 10 + j sit at truth.positions[j]: errors of the survivors, matched by id.
    errors = np.concatenate([o.positions - truth.positions[o.ids - 10] for o in outs]).ravel()
    # Standard error of a normal sample's standard deviation: sigma / sqrt(2 n).
    assert abs(errors.std(ddof=1) - sigma) < 5 * sigma / math.sqrt(2 * errors.size)


# --- reproducibility -------------------------------------------------------------------------


RANDOM_SENSORS = [GaussianSensor(sigma_m=0.1), DropoutSensor(probability=0.5)]


def run(sensor, seed: int) -> list[ObstacleObservations]:
    reset(sensor, seed)
    return [sensor.sense(crowd(0.1 * i, n=40)) for i in range(5)]


@pytest.mark.parametrize("sensor", RANDOM_SENSORS, ids=lambda s: s.name)
def test_the_same_seed_gives_the_same_observations(sensor):
    assert all(same(a, b) for a, b in zip(run(sensor, 7), run(sensor, 7), strict=True))


@pytest.mark.parametrize("sensor", RANDOM_SENSORS, ids=lambda s: s.name)
def test_different_seeds_give_different_observations(sensor):
    # 5 ticks of 40 obstacles: two streams agreeing on every draw is (all but) impossible.
    assert not all(same(a, b) for a, b in zip(run(sensor, 7), run(sensor, 8), strict=True))


# --- parameters and conformance --------------------------------------------------------------


@pytest.mark.parametrize(
    "make",
    [
        lambda: GaussianSensor(sigma_m=-0.01),  # negative standard deviation
        lambda: GaussianSensor(sigma_m=math.nan),
        lambda: GaussianSensor(sigma_m=math.inf),
        lambda: GaussianSensor(sigma_m=True),  # a bool is not a length
        lambda: DropoutSensor(probability=-0.01),  # below 0
        lambda: DropoutSensor(probability=1.01),  # above 1
        lambda: DropoutSensor(probability=math.nan),
        lambda: LatencySensor(ticks=-1),  # negative delay
        lambda: LatencySensor(ticks=1.5),  # not a whole number of ticks
        lambda: LatencySensor(ticks=True),
    ],
)
def test_invalid_parameters_raise_value_error_saying_what_was_expected(make):
    with pytest.raises(ValueError, match="expected .*, found"):
        make()


def test_a_random_sensor_used_before_reset_says_so():
    with pytest.raises(RuntimeError, match="before reset"):
        GaussianSensor().sense(crowd(n=3))


@pytest.mark.parametrize(
    "sensor",
    [
        GaussianSensor(),
        GaussianSensor(sigma_m=0.0),
        DropoutSensor(),
        DropoutSensor(probability=1.0),
        LatencySensor(),
        LatencySensor(ticks=0),
        LatencySensor(ticks=4),
    ],
    ids=repr,
)
def test_sensor_passes_the_conformance_suite(sensor):
    failures = [(o.check, o.error) for o in run_checks(sensor) if not o.passed]
    assert failures == []


@pytest.mark.parametrize(
    "name, cls",
    [("perfect", PerfectSensor), ("gaussian", GaussianSensor), ("dropout", DropoutSensor), ("latency", LatencySensor)],
)
def test_sensor_is_registered_under_its_name(registry, name, cls):
    assert registry.get("sensor", name).target is cls


# --- in an episode ---------------------------------------------------------------------------

SCENARIO = """\
time_limit_s = 3.0
seed = 5

[arena]
x = [0.0, 20.0]
y = [0.0, 10.0]

[robot]
start = [2.0, 5.0]
heading_rad = 0.0
goal = [12.0, 5.0]

[[obstacles]]
positions = [[8.0, 2.0], [10.0, 8.0], [14.0, 5.0], [6.0, 8.5]]
radius_m = 0.15
motion = {{ name = "constant_velocity", velocity_m_s = [-0.3, 0.2] }}

{sensors}
"""


def episode_trace(tmp_path: Path, registry, sensors: str) -> dict[str, np.ndarray]:
    path = tmp_path / "noisy.toml"
    path.write_text(SCENARIO.format(sensors=sensors))
    scenario = load_scenario(path, registry)
    planner = local_planner_for("enhanced", scenario, registry)
    return run_episode(scenario, planner, registry, seed=scenario.seed).trace.arrays()


def test_an_episode_observes_through_a_gaussian_then_dropout_chain(tmp_path, registry):
    sigma = 0.05
    chain = f'[[sensors]]\nname = "gaussian"\nsigma_m = {sigma}\n\n[[sensors]]\nname = "dropout"\nprobability = 0.2\n'
    arrays = episode_trace(tmp_path, registry, chain)
    errors = (arrays["observed_positions"] - arrays["true_positions"]).ravel()
    errors = errors[np.isfinite(errors)]  # NaN where dropped
    assert errors.size > 100, "set-up: most of 4 obstacles x 2 coordinates x ticks observed"
    # Standard error of a normal sample's standard deviation: sigma / sqrt(2 n).
    assert abs(errors.std(ddof=1) - sigma) < 5 * sigma / math.sqrt(2 * errors.size)


def test_an_episode_through_a_latency_sensor_observes_the_truth_of_k_ticks_ago(tmp_path, registry):
    k = 3
    arrays = episode_trace(tmp_path, registry, f'[[sensors]]\nname = "latency"\nticks = {k}\n')
    true, observed = arrays["true_positions"], arrays["observed_positions"]
    # Tick i sees tick max(i - k, 0): the first tick until k ticks have passed.
    delayed = true[np.maximum(np.arange(len(true)) - k, 0)]
    assert len(true) > k and np.array_equal(observed, delayed)
