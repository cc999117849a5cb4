"""Built-in predictors: static, linear (SPEC section 3, Eq. 1-3) and kalman (filterpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from hypothesis import given, settings
from hypothesis import strategies as st

from navkit.plugin.obstacles import ObstacleObservations
from navkit_builtins.predictors import (
    KalmanPredictor,
    LinearPredictor,
    StaticPredictor,
    white_noise_batch,
)


def seen(time_s, positions, ids=None, radius=0.15):
    positions = np.asarray(positions, dtype=float).reshape(-1, 2)
    ids = np.arange(len(positions)) if ids is None else np.asarray(ids)
    return ObstacleObservations(ids, positions, np.full(len(positions), radius), time_s)


def nothing(time_s):
    return ObstacleObservations.empty(time_s)


# --- static ----------------------------------------------------------------------------


def test_static_predictor_repeats_the_last_position_at_every_instant():
    p = StaticPredictor()
    p.observe(seen(0.0, [[0.0, 0.0]]))
    p.observe(seen(0.1, [[1.0, 2.0], [-3.0, 0.5]]))
    out = p.predict(np.array([0.2, 0.6, 1.1]))
    # Both obstacles stay at their latest positions for all three instants.
    np.testing.assert_array_equal(out.positions, [[[1.0, 2.0]] * 3, [[-3.0, 0.5]] * 3])


def test_static_predictor_has_no_covariance():
    p = StaticPredictor()
    p.observe(seen(0.0, [[1.0, 1.0]]))
    assert p.predict(np.array([0.5])).covariance is None


# --- linear ----------------------------------------------------------------------------


def test_linear_predictor_extrapolates_the_last_two_positions():
    p = LinearPredictor()
    p.observe(seen(0.0, [[0.0, 0.0]]))
    p.observe(seen(0.1, [[0.1, 0.05]]))
    out = p.predict(np.array([1.1]))
    # V = (0.1, 0.05) / 0.1 s = (1, 0.5) m/s; 1.0 s after the last sighting: (0.1, 0.05) + (1, 0.5).
    np.testing.assert_allclose(out.positions[0, 0], [1.1, 0.55], atol=1e-12)


def test_linear_predictor_velocity_is_displacement_over_time():
    p = LinearPredictor()
    p.observe(seen(0.0, [[0.0, 0.0]]))
    p.observe(seen(0.1, [[0.1, 0.05]]))
    # (0.1, 0.05) m in 0.1 s.
    np.testing.assert_allclose(p.velocities, [[1.0, 0.5]], atol=1e-12)


def test_linear_prediction_matches_eq3_with_speed_and_heading():
    p = LinearPredictor()
    p.observe(seen(1.0, [[2.0, 1.0]]))
    p.observe(seen(1.2, [[2.0 - 0.12, 1.0 + 0.16]]))  # moved 0.2 m at heading atan2(0.8, -0.6)
    times = np.array([1.3, 1.7, 2.2])
    out = p.predict(times)
    # Eq. 3: V = 0.2 / 0.2 = 1 m/s, theta = atan2(0.16, -0.12); P + (t - 1.2) V (cos, sin).
    speed, heading = 1.0, math.atan2(0.16, -0.12)
    tau = times - 1.2
    expected = np.column_stack([1.88 + tau * speed * math.cos(heading), 1.16 + tau * speed * math.sin(heading)])
    np.testing.assert_allclose(out.positions[0], expected, atol=1e-12)


def test_linear_predictor_first_sighting_predicts_staying_put():
    p = LinearPredictor()
    p.observe(seen(0.0, [[3.0, -1.0]]))
    out = p.predict(np.array([0.5, 2.0]))
    # One position gives no velocity: stays at (3, -1).
    np.testing.assert_allclose(out.positions[0], [[3.0, -1.0], [3.0, -1.0]], atol=0)


def test_linear_predictor_new_track_among_known_ones_stays_put():
    p = LinearPredictor()
    p.observe(seen(0.0, [[0.0, 0.0]], ids=[1]))
    p.observe(seen(0.1, [[0.1, 0.0], [5.0, 5.0]], ids=[1, 2]))
    # Track 1 moves at 1 m/s along x; track 2 is seen for the first time.
    np.testing.assert_allclose(p.velocities, [[1.0, 0.0], [0.0, 0.0]], atol=1e-12)


def test_linear_predictor_uses_the_true_gap_after_a_missed_tick():
    p = LinearPredictor()
    p.observe(seen(0.0, [[0.0, 0.0]], ids=[4]))
    p.observe(nothing(0.1))
    p.observe(seen(0.2, [[0.2, 0.0]], ids=[4]))
    # 0.2 m over the 0.2 s since it was last seen: 1 m/s (not 2 m/s over one tick).
    np.testing.assert_allclose(p.velocities, [[1.0, 0.0]], atol=1e-12)


def test_linear_predictor_matches_tracks_by_id_when_they_disappear_and_reappear():
    p = LinearPredictor()
    p.observe(seen(0.0, [[0.0, 0.0], [10.0, 0.0]], ids=[5, 9]))
    p.observe(seen(0.1, [[10.0, 0.1]], ids=[9]))  # 5 missed
    p.observe(seen(0.2, [[0.0, -0.4], [10.0, 0.2]], ids=[5, 9]))
    # Track 5: (0, -0.4) over 0.2 s -> (0, -2); track 9: (0, 0.1) over 0.1 s -> (0, 1).
    np.testing.assert_allclose(p.velocities, [[0.0, -2.0], [0.0, 1.0]], atol=1e-12)


def test_linear_predictor_reappearing_within_forget_after_keeps_the_track():
    p = LinearPredictor(forget_after_s=0.5)
    p.observe(seen(0.0, [[0.0, 0.0]]))
    for k in range(1, 4):
        p.observe(nothing(0.1 * k))
    p.observe(seen(0.4, [[0.4, 0.8]]))
    # Unseen 0.4 s <= 0.5 s: velocity (0.4, 0.8) / 0.4 s.
    np.testing.assert_allclose(p.velocities, [[1.0, 2.0]], atol=1e-12)


def test_linear_predictor_forgets_a_track_unseen_longer_than_forget_after():
    p = LinearPredictor(forget_after_s=0.5)
    p.observe(seen(0.0, [[0.0, 0.0]]))
    for k in range(1, 7):
        p.observe(nothing(0.1 * k))
    p.observe(seen(0.7, [[0.7, 0.0]]))
    # Unseen 0.7 s > 0.5 s: forgotten, so this is a first sighting with no velocity.
    np.testing.assert_allclose(p.velocities, [[0.0, 0.0]], atol=0)


def test_linear_predictor_forgets_a_stale_track_even_without_ticks_in_between():
    p = LinearPredictor(forget_after_s=1.0)
    p.observe(seen(0.0, [[0.0, 0.0]]))
    p.observe(seen(2.0, [[2.0, 0.0]]))
    # Last seen 2 s ago > forget_after_s = 1 s: the docstring's rule makes this a new
    # track, predicted to stay put, whether or not empty ticks came in between.
    np.testing.assert_allclose(p.velocities, [[0.0, 0.0]], atol=0)


def test_linear_predictor_output_follows_the_latest_observation_order():
    p = LinearPredictor()
    p.observe(seen(0.0, [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], ids=[1, 2, 3]))
    p.observe(seen(0.1, [[2.0, 0.3], [0.1, 0.0], [1.0, -0.2]], ids=[3, 1, 2]))
    out = p.predict(np.array([0.2]))
    assert out.ids.tolist() == [3, 1, 2]
    # One more 0.1 s of each track's own velocity: 3 -> (0, 3), 1 -> (1, 0), 2 -> (0, -2).
    np.testing.assert_allclose(out.positions[:, 0], [[2.0, 0.6], [0.2, 0.0], [1.0, -0.4]], atol=1e-12)


def test_linear_predictor_repeated_instant_keeps_the_earlier_velocity():
    p = LinearPredictor()
    p.observe(seen(0.0, [[0.0, 0.0]]))
    p.observe(seen(0.1, [[0.1, 0.0]]))
    p.observe(seen(0.1, [[0.1, 0.0]]))
    # A zero time gap carries no velocity information: keep 1 m/s.
    np.testing.assert_allclose(p.velocities, [[1.0, 0.0]], atol=1e-12)


def test_linear_predictor_reset_forgets_every_track():
    p = LinearPredictor()
    p.observe(seen(0.0, [[0.0, 0.0]]))
    p.reset()
    p.observe(seen(0.1, [[0.1, 0.0]]))
    # After reset the track is new again: no velocity.
    np.testing.assert_allclose(p.velocities, [[0.0, 0.0]], atol=0)


def test_linear_predictor_forget_after_must_be_positive():
    with pytest.raises(ValueError):
        LinearPredictor(forget_after_s=0.0)


@settings(max_examples=50, deadline=None)
@given(
    x0=st.floats(-5, 5),
    y0=st.floats(-5, 5),
    vx=st.floats(-1.05, 1.05),
    vy=st.floats(-1.05, 1.05),
    dt=st.floats(0.05, 0.5),
)
def test_linear_predictor_is_exact_on_constant_velocity_motion(x0, y0, vx, vy, dt):
    p = LinearPredictor()
    p.observe(seen(0.0, [[x0, y0]]))
    p.observe(seen(dt, [[x0 + vx * dt, y0 + vy * dt]]))
    times = dt + np.array([0.1, 1.0, 2.0])
    out = p.predict(times)
    # The true motion: P(t) = P0 + V t.
    np.testing.assert_allclose(out.positions[0], np.column_stack([x0 + vx * times, y0 + vy * times]), atol=1e-9)


# --- predict before observe / bad instants ----------------------------------------------


@pytest.mark.parametrize("cls", [StaticPredictor, LinearPredictor, KalmanPredictor])
def test_predict_before_observe_raises(cls):
    with pytest.raises(RuntimeError):
        cls().predict(np.array([0.1]))


@pytest.mark.parametrize("cls", [StaticPredictor, LinearPredictor, KalmanPredictor])
def test_predict_before_the_observation_time_raises(cls):
    p = cls()
    p.observe(seen(1.0, [[0.0, 0.0]]))
    with pytest.raises(ValueError):
        p.predict(np.array([0.5, 1.5]))


@pytest.mark.parametrize("cls", [StaticPredictor, LinearPredictor, KalmanPredictor])
def test_prediction_of_no_obstacles_is_empty(cls):
    p = cls()
    p.observe(nothing(0.0))
    assert p.predict(np.array([0.1, 0.2])).positions.shape == (0, 2, 2)


# --- kalman ----------------------------------------------------------------------------


def feed_constant_velocity(p, start, velocity, n, dt=0.1, noise=None):
    for k in range(n + 1):
        t = k * dt
        z = np.asarray(start) + np.asarray(velocity) * t
        if noise is not None:
            z = z + noise[k]
        p.observe(seen(t, [z], ids=[7]))
    return n * dt


def test_kalman_converges_to_the_true_velocity_without_noise():
    p = KalmanPredictor()
    feed_constant_velocity(p, (1.0, 2.0), (0.8, -0.4), n=100)
    state, _ = p.state_of(7)
    # Noise-free measurements of a constant-velocity track: the estimation error obeys the
    # filter's homogeneous, stable error recursion and decays geometrically from the 1 m/s
    # initial error; after 100 updates it is far below 1e-6 m/s.
    np.testing.assert_allclose(state[[1, 3]], [0.8, -0.4], atol=1e-6)


def test_kalman_noise_free_prediction_follows_the_true_track():
    p = KalmanPredictor()
    last = feed_constant_velocity(p, (1.0, 2.0), (0.8, -0.4), n=100)
    times = last + np.array([0.5, 1.0, 2.0])
    out = p.predict(times)
    # The true positions (1 + 0.8 t, 2 - 0.4 t); velocity error < 1e-6 m/s times <= 2 s.
    np.testing.assert_allclose(out.positions[0], np.column_stack([1.0 + 0.8 * times, 2.0 - 0.4 * times]), atol=1e-5)


def test_kalman_converges_to_the_true_velocity_with_gaussian_noise():
    sigma, dt, n = 0.05, 0.1, 200
    rng = np.random.default_rng(20250207)
    noise = rng.normal(0.0, sigma, size=(n + 1, 2))
    # Negligible process noise: over 20 s the modelled velocity random walk has variance
    # n dt^2 q^2 = 2e-8 (m/s)^2, far below the data's information, and the 1 m/s prior is
    # weak, so the filter is (nearly) the least-squares line fit of n + 1 = 201 positions.
    p = KalmanPredictor(acceleration_std=1e-4, measurement_std=sigma)
    feed_constant_velocity(p, (0.0, 0.0), (0.6, 0.3), n=n, dt=dt, noise=noise)
    state, _ = p.state_of(7)
    # Least-squares slope standard deviation for m equally spaced samples:
    # sigma / dt * sqrt(12 / (m (m^2 - 1))) = 6.1e-4 m/s. Five of them: a false failure
    # has probability below 1e-6 per axis.
    m = n + 1
    slope_std = sigma / dt * math.sqrt(12.0 / (m * (m * m - 1)))
    np.testing.assert_allclose(state[[1, 3]], [0.6, 0.3], atol=5 * slope_std)


def test_kalman_first_sighting_predicts_staying_put():
    p = KalmanPredictor()
    p.observe(seen(0.0, [[2.0, -1.0]], ids=[3]))
    out = p.predict(np.array([0.5, 1.0]))
    # A new track starts with zero velocity at its first position.
    np.testing.assert_allclose(out.positions[0], [[2.0, -1.0], [2.0, -1.0]], atol=1e-12)


def test_kalman_first_sighting_covariance_from_the_initial_uncertainty():
    p = KalmanPredictor(acceleration_std=0.5, measurement_std=0.05, initial_velocity_std=1.0)
    p.observe(seen(0.0, [[0.0, 0.0]]))
    cov = p.predict(np.array([1.0])).covariance[0, 0]
    # Var x(tau) = sigma_z^2 + tau^2 sigma_v^2 + q tau^4 / 4 at tau = 1:
    # 0.0025 + 1 + 0.25 / 4 = 1.065 m^2 on each axis, no x-y correlation.
    np.testing.assert_allclose(cov, [[1.065, 0.0], [0.0, 1.065]], atol=1e-12)


def kalman_after_some_tracking():
    p = KalmanPredictor()
    rng = np.random.default_rng(3)
    for k in range(20):
        t = 0.1 * k
        z = np.array([[t, 0.5 * t], [4.0 - 0.3 * t, 1.0]]) + rng.normal(0.0, 0.05, size=(2, 2))
        p.observe(seen(t, z, ids=[1, 2]))
    return p, 1.9 + 0.1 * np.arange(1, 21)


def test_kalman_covariance_has_one_2x2_matrix_per_obstacle_and_instant():
    p, times = kalman_after_some_tracking()
    # 2 obstacles, 20 instants.
    assert p.predict(times).covariance.shape == (2, 20, 2, 2)


def test_kalman_covariance_is_symmetric_positive_semidefinite():
    p, times = kalman_after_some_tracking()
    cov = p.predict(times).covariance
    np.testing.assert_allclose(cov, np.swapaxes(cov, -1, -2), atol=1e-15)
    assert np.linalg.eigvalsh(cov).min() >= -1e-12


def test_kalman_position_variance_grows_along_the_horizon():
    p, times = kalman_after_some_tracking()
    cov = p.predict(times).covariance
    # Extrapolating further adds velocity and acceleration uncertainty: strictly increasing.
    variances = np.stack([cov[..., 0, 0], cov[..., 1, 1]])  # (2 axes, N, H)
    assert np.all(np.diff(variances, axis=-1) > 0)


def test_kalman_output_follows_the_latest_observation_order():
    p = KalmanPredictor()
    p.observe(seen(0.0, [[0.0, 0.0], [5.0, 5.0]], ids=[10, 20]))
    p.observe(seen(0.1, [[5.0, 5.0], [0.0, 0.0]], ids=[20, 10]))
    out = p.predict(np.array([0.2]))
    assert out.ids.tolist() == [20, 10]
    # Neither track moved, so each stays close to its own position (listed in the new order).
    np.testing.assert_allclose(out.positions[:, 0], [[5.0, 5.0], [0.0, 0.0]], atol=1e-9)


def test_kalman_forgets_a_track_unseen_longer_than_forget_after():
    p = KalmanPredictor(forget_after_s=0.5)
    p.observe(seen(0.0, [[0.0, 0.0]]))
    p.observe(seen(0.1, [[0.1, 0.0]]))
    p.observe(seen(1.0, [[3.0, 0.0]]))
    state, _ = p.state_of(0)
    # Unseen 0.9 s > 0.5 s: restarted at its new position with zero velocity.
    np.testing.assert_allclose(state, [3.0, 0.0, 0.0, 0.0], atol=0)


@pytest.mark.parametrize("dt", [0.05, 0.1, 0.5, 1.0, 2.3])
def test_white_noise_batch_equals_filterpy(dt):
    var = 0.37
    expected = Q_discrete_white_noise(dim=2, dt=dt, var=var, block_size=2)
    np.testing.assert_allclose(white_noise_batch(np.array([dt]), var)[0], expected, rtol=1e-13, atol=0)


def test_white_noise_batch_evaluates_each_dt_separately():
    dts = np.array([0.1, 0.4, 1.7])
    batch = white_noise_batch(dts, 2.0)
    for i, dt in enumerate(dts):
        np.testing.assert_allclose(batch[i], Q_discrete_white_noise(dim=2, dt=dt, var=2.0, block_size=2), rtol=1e-13)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"acceleration_std": 0.0},
        {"measurement_std": -1.0},
        {"initial_velocity_std": float("inf")},
        {"forget_after_s": 0.0},
    ],
)
def test_kalman_invalid_parameters_raise(kwargs):
    with pytest.raises(ValueError):
        KalmanPredictor(**kwargs)


@pytest.mark.parametrize("dt", [0.05, 0.4, 1.3])
def test_constant_acceleration_white_noise_equals_filterpy(dt):
    from navkit_builtins.predictors import white_noise_batch as batch

    expected = Q_discrete_white_noise(dim=3, dt=dt, var=0.2, block_size=2)
    np.testing.assert_allclose(batch(np.array([dt]), 0.2, order=2)[0], expected, rtol=1e-13, atol=0)


def test_constant_acceleration_kalman_follows_a_uniformly_accelerating_track():
    # x = 0.5 a t^2 with a = 1 m/s^2, measured exactly every 0.1 s for 4 s: the filter's
    # prediction 1 s ahead should be close to 0.5 (t + 1)^2, which constant velocity misses
    # by 0.5 a (1 s)^2 = 0.5 m.
    ca, cv = KalmanPredictor(dynamics="constant_acceleration", acceleration_std=0.1), KalmanPredictor()
    for k in range(41):
        t = 0.1 * k
        obs = ObstacleObservations(np.array([0]), np.array([[0.5 * t * t, 0.0]]), np.array([0.15]), t)
        ca.observe(obs)
        cv.observe(obs)
    truth = 0.5 * 5.0**2
    assert abs(ca.predict(np.array([5.0])).positions[0, 0, 0] - truth) < 0.1
    assert abs(cv.predict(np.array([5.0])).positions[0, 0, 0] - truth) > 0.3


# --- coasting missed detections --------------------------------------------------------


def test_linear_predictor_coasts_a_missed_track_at_its_last_velocity():
    # Seen at (0, 0) and (0.1, 0) (1 m/s along x), then missed at t = 0.2 s: it is still a
    # track, estimated at (0.2, 0) now and predicted at (1.2, 0) one second later.
    p = LinearPredictor()
    p.observe(ObstacleObservations(np.array([3]), np.array([[0.0, 0.0]]), np.array([0.15]), 0.0))
    p.observe(ObstacleObservations(np.array([3]), np.array([[0.1, 0.0]]), np.array([0.15]), 0.1))
    p.observe(ObstacleObservations.empty(0.2))
    tracked = p.tracked(0.2)
    assert tracked.ids.tolist() == [3]
    np.testing.assert_allclose(tracked.positions, [[0.2, 0.0]], atol=1e-12)
    np.testing.assert_allclose(p.predict(np.array([1.2])).positions[0, 0], [1.2, 0.0], atol=1e-12)


def test_a_coasted_track_is_dropped_after_forget_after_s():
    p = LinearPredictor(forget_after_s=0.25)
    p.observe(ObstacleObservations(np.array([3]), np.array([[0.0, 0.0]]), np.array([0.15]), 0.0))
    p.observe(ObstacleObservations.empty(0.2))
    assert p.tracked(0.2).ids.tolist() == [3]  # 0.2 s unseen <= 0.25 s
    p.observe(ObstacleObservations.empty(0.3))
    assert p.tracked(0.3).ids.tolist() == []  # 0.3 s unseen > 0.25 s


def test_coasted_tracks_follow_the_observed_ones():
    p = LinearPredictor()
    p.observe(ObstacleObservations(np.array([5, 2]), np.array([[0.0, 0.0], [1.0, 1.0]]), np.full(2, 0.15), 0.0))
    p.observe(ObstacleObservations(np.array([2]), np.array([[1.0, 1.0]]), np.array([0.15]), 0.1))
    assert p.tracked(0.1).ids.tolist() == [2, 5]


def test_kalman_coasts_a_missed_track_and_its_uncertainty_grows():
    p = KalmanPredictor()
    for k in range(10):
        p.observe(ObstacleObservations(np.array([1]), np.array([[0.1 * k, 0.0]]), np.array([0.15]), 0.1 * k))
    seen = p.predict(np.array([1.0])).covariance[0, 0, 0, 0]
    p.observe(ObstacleObservations.empty(1.0))
    coasted = p.predict(np.array([1.0]))
    assert coasted.ids.tolist() == [1]
    # The coasted estimate at t = 1.0 s is the one the filter predicted for that instant.
    assert coasted.covariance[0, 0, 0, 0] == pytest.approx(seen, rel=1e-12)
