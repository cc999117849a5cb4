"""The pedestrian predictors (``smoothed``, ``imm``) on hand-worked tracks, and the
windowing of docs/prediction/evaluate.py on a small recording written here."""

from __future__ import annotations

import copy
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.io.pedestrians import read_obsmat
from navkit_builtins.predictors import (
    IMMPredictor,
    LinearPredictor,
    SmoothedPredictor,
    shrunk,
    turn_offsets,
    weighted_line_fit,
)

ROOT = Path(__file__).resolve().parents[1]


def _observe(predictor, positions, dt=0.4, track_id=1):
    """Feed one track's positions (n, 2), dt [s] apart from t = 0."""
    for k, xy in enumerate(np.asarray(positions, dtype=float)):
        predictor.observe(navkit.observations([xy], 0.2, time_s=k * dt, ids=[track_id]))


# --- a straight line at constant speed --------------------------------------------------------


@pytest.mark.parametrize(
    "predictor",
    [SmoothedPredictor(), SmoothedPredictor(history=3, shrinkage=100.0), LinearPredictor()],
    ids=lambda p: f"{p.name}",
)
def test_a_straight_track_at_constant_speed_is_predicted_exactly(predictor):
    # (1.0, 0.5) m/s from the origin: every line fit passes through every position, the
    # residuals are 0, so the Wiener gain is 1 and 4.8 s ahead the track is at (7.6, 3.8) m.
    _observe(predictor, [[0.4 * k, 0.2 * k] for k in range(8)])
    prediction = predictor.predict(2.8 + 0.4 * np.arange(1, 13))
    expected = np.outer(2.8 + 0.4 * np.arange(1, 13), [1.0, 0.5])
    assert np.allclose(prediction.positions[0], expected, atol=1e-12)
    assert np.allclose(prediction.positions[0, -1], [7.6, 3.8], atol=1e-12)


def test_the_imm_predicts_a_straight_track_to_within_a_millimetre():
    # A filter, not an exact fit: after 8 exact positions its estimate is within 1 mm of the line.
    imm = IMMPredictor()
    _observe(imm, [[0.4 * k, 0.2 * k] for k in range(8)])
    prediction = imm.predict(2.8 + 0.4 * np.arange(1, 13))
    assert np.abs(prediction.positions[0] - np.outer(2.8 + 0.4 * np.arange(1, 13), [1.0, 0.5])).max() < 1e-3


# --- the smoothed velocity, by hand -----------------------------------------------------------


def test_a_noisy_straight_track_gets_the_least_squares_slope_and_the_wiener_gain():
    # x = 0, 0.4, 1.0 m at t = 0, 0.5, 1 s, equal weights (a huge half-life): the slope of
    # three equally spaced points is (x2 - x0) / (2 dt) = 1.0 m/s. The residuals are
    # (x0 - 2 x1 + x2) / 6 x (1, -2, 1) = (1, -2, 1) / 30 m, so s^2 = sum r^2 / (2 x 3) = 1/900 m^2
    # and var v = s^2 / sum (t - t_mean)^2 = (1/900) / 0.5 = 1/450 m^2/s^2. With shrinkage 25
    # the gain is 1 / (1 + 25 x 2 / 450) = 0.9: the velocity is 0.9 m/s.
    times = np.array([[0.0, 0.5, 1.0]])
    positions = np.array([[[0.0, 0.0], [0.4, 0.0], [1.0, 0.0]]])
    velocity, variance = weighted_line_fit(times, positions, half_life_s=1e9)
    assert np.allclose(velocity, [[1.0, 0.0]], atol=1e-9)
    assert np.allclose(variance, [1 / 450], rtol=1e-6)
    assert np.allclose(shrunk(velocity, variance, 25.0), [[0.9, 0.0]], rtol=1e-6)
    predictor = SmoothedPredictor(history=3, half_life_s=1e9, shrinkage=25.0)
    _observe(predictor, positions[0], dt=0.5)
    assert np.allclose(predictor.velocities, [[0.9, 0.0]], rtol=1e-6)
    # From the last observed position, not the fitted line: 2 s ahead it is at 1.0 + 2 x 0.9 m.
    assert np.allclose(predictor.predict(np.array([3.0])).positions[0, 0], [2.8, 0.0], rtol=1e-6)


def test_the_fit_weighs_older_observations_by_their_half_life():
    # Half-life 0.5 s, instants 0, 0.5, 1 s: weights 1/4, 1/2, 1 (as 1, 2, 4). In units of
    # 0.5 s: t_mean = (0 + 2 + 8) / 7 = 10/7, x_mean = (0 + 0.8 + 4) / 7, sum w (t - t_mean)^2
    # = 18 - 100/7 = 26/7 and sum w (t - t_mean)(x - x_mean) = 8.8 - 48/7 = 13.6/7, so the slope
    # is 13.6 / 26 m per 0.5 s = 68/65 m/s (equal weights would give 1.0 m/s).
    velocity, _ = weighted_line_fit(
        np.array([[0.0, 0.5, 1.0]]), np.array([[[0.0, 0.0], [0.4, 0.0], [1.0, 0.0]]]), half_life_s=0.5
    )
    assert np.allclose(velocity, [[68 / 65, 0.0]], rtol=1e-12)


def test_a_track_seen_once_is_predicted_to_stay_put():
    predictor = SmoothedPredictor()
    _observe(predictor, [[2.0, -1.0]])
    assert np.allclose(predictor.predict(np.array([1.0, 4.8])).positions, [2.0, -1.0])


def test_the_history_keeps_only_the_latest_positions():
    # history = 2 is the two-point velocity of `linear`, whatever came before: the track
    # stood still, then moved 0.4 m in the last 0.4 s, so it moves on at 1 m/s.
    smoothed, linear = SmoothedPredictor(history=2), LinearPredictor()
    track = [[0.0, 0.0]] * 5 + [[0.4, 0.0]]
    _observe(smoothed, track)
    _observe(linear, track)
    assert np.allclose(smoothed.velocities, [[1.0, 0.0]])
    assert np.allclose(smoothed.predict(np.array([3.0])).positions, linear.predict(np.array([3.0])).positions)


def test_a_missed_detection_keeps_the_history_and_its_true_instants():
    # Positions on x = t (1 m/s) at 0, 0.4 and 1.2 s (0.8 s missed): the fit over the true
    # instants is exact, 1 m/s, with no shrinkage.
    predictor = SmoothedPredictor()
    for t in (0.0, 0.4, 1.2):
        predictor.observe(navkit.observations([[t, 0.0]], 0.2, time_s=t, ids=[3]))
    assert np.allclose(predictor.velocities, [[1.0, 0.0]], atol=1e-12)


# --- a circle at a constant turn rate -----------------------------------------------------------

R_M, OMEGA, DT_S, SEEN = 2.0, 0.5, 0.4, 40  # radius [m], turn rate [rad/s], step [s], observations


def _on_circle(t):
    return np.array([R_M * math.sin(OMEGA * t), R_M * (1 - math.cos(OMEGA * t))])


def _half_circle_error(predictor) -> float:
    _observe(predictor, [_on_circle(k * DT_S) for k in range(SEEN)], dt=DT_S)
    last, tau = (SEEN - 1) * DT_S, math.pi / OMEGA  # half a circle ahead: 2 pi s
    return float(np.linalg.norm(predictor.predict(np.array([last + tau])).positions[0, 0] - _on_circle(last + tau)))


def test_constant_velocity_misses_half_a_circle_by_the_hand_worked_distance():
    # 1 m/s on a 2 m circle. The two-point velocity is the chord: 2 R sin(w dt / 2) / dt
    # along the heading less w dt / 2, so tau = 2 pi s later it has moved a = 2 pi x 10 sin 0.1
    # = 6.2727 m; the truth moved b = 2 R = 4 m along the heading plus pi / 2. The angle between
    # is pi / 2 + 0.1: error = sqrt(a^2 + b^2 + 2 a b sin 0.1) = 7.769 m.
    a = (math.pi / OMEGA) * 2 * R_M * math.sin(OMEGA * DT_S / 2) / DT_S
    b = 2 * R_M
    expected = math.sqrt(a * a + b * b + 2 * a * b * math.sin(OMEGA * DT_S / 2))
    assert expected == pytest.approx(7.769, abs=1e-3)
    assert _half_circle_error(LinearPredictor()) == pytest.approx(expected, rel=1e-9)


def test_the_coordinated_turn_extrapolation_is_exact_on_a_circle():
    # From (0, 0) heading +x at 1 m/s, turning left at 0.5 rad/s: a circle of radius 2 m
    # about (0, 2). After pi s (a quarter turn) it is at (2, 2) m, after 2 pi s (half) at (0, 4) m.
    offsets = turn_offsets(np.array([1.0, 0.0]), np.array(OMEGA), np.array([math.pi, 2 * math.pi]))
    assert np.allclose(offsets, [[2.0, 2.0], [0.0, 4.0]], atol=1e-12)
    # With no turn it is a straight line.
    assert np.allclose(turn_offsets(np.array([1.0, 0.5]), np.array(0.0), np.array(2.0)), [2.0, 1.0])


def test_the_imm_predicts_a_circle_far_better_than_constant_velocity():
    # After 40 exact positions (16 s, more than a full circle) the IMM's turn mode holds the
    # turn rate within 2 % and most of the probability; half a circle ahead it misses by
    # less than 0.5 m, against constant velocity's 7.769 m (above).
    imm = IMMPredictor(switch_probability=0.01)
    error = _half_circle_error(imm)
    state, modes = imm.state_of(1)
    assert state[4] == pytest.approx(OMEGA, rel=0.02)
    assert modes[1] > 0.9
    assert error < 0.5


# --- determinism and reset ----------------------------------------------------------------------


def _noisy_tracks(seed=0, ticks=12, tracks=6):
    rng = np.random.default_rng(seed)
    start, velocity = rng.uniform(-3, 3, (tracks, 2)), rng.normal(0, 1, (tracks, 2))
    return [
        navkit.observations(start + 0.4 * k * velocity + rng.normal(0, 0.05, (tracks, 2)), 0.2, time_s=0.4 * k)
        for k in range(ticks)
    ]


@pytest.mark.parametrize("make", [SmoothedPredictor, IMMPredictor], ids=["smoothed", "imm"])
def test_two_copies_fed_the_same_tracks_predict_bit_identically(make):
    a, b = make(), copy.deepcopy(make())
    for obs in _noisy_tracks():
        a.observe(obs)
        b.observe(obs)
    ahead = 4.4 + 0.4 * np.arange(1, 13)
    assert np.array_equal(a.predict(ahead).positions, b.predict(ahead).positions)


@pytest.mark.parametrize("make", [SmoothedPredictor, IMMPredictor], ids=["smoothed", "imm"])
def test_reset_forgets_every_track(make):
    used, fresh = make(), make()
    for obs in _noisy_tracks(seed=1):
        used.observe(obs)
    used.reset()
    for obs in _noisy_tracks(seed=2):
        used.observe(obs)
        fresh.observe(obs)
    ahead = 4.4 + 0.4 * np.arange(1, 13)
    assert np.array_equal(used.predict(ahead).positions, fresh.predict(ahead).positions)
    assert used.predict(ahead).ids.tolist() == fresh.predict(ahead).ids.tolist()


@pytest.mark.parametrize(
    ("make", "key", "value"),
    [
        (SmoothedPredictor, "history", 1),
        (SmoothedPredictor, "half_life_s", 0.0),
        (SmoothedPredictor, "shrinkage", -1.0),
        (IMMPredictor, "switch_probability", 1.0),
        (IMMPredictor, "turn_rate_std", 0.0),
    ],
)
def test_an_out_of_range_parameter_is_refused_by_name(make, key, value):
    with pytest.raises(ValueError, match=key):
        make(**{key: value})


# --- the evaluation's windows (docs/prediction/evaluate.py) ---------------------------------------


@pytest.fixture(scope="module")
def evaluate():
    spec = importlib.util.spec_from_file_location("prediction_evaluate", ROOT / "docs" / "prediction" / "evaluate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve the module's annotations through it
    spec.loader.exec_module(module)
    return module


@pytest.fixture()
def recording(tmp_path):
    """Frames 10 apart (0.4 s at 25 fps). Pedestrian 1: 21 annotations, at rest at x = 0 for
    the first 8 (k = 0..7), then 1 m/s along x (x = 0.4 (k - 7) m): two windows. Pedestrian 2:
    20 annotations with one missing after the tenth: none. Pedestrian 3: 19 annotations: none."""
    rows = [(10 * k, 1, max(0.0, 0.4 * (k - 7)), 1.0) for k in range(21)]
    rows += [(10 * k, 2, 0.3 * k, -2.0) for k in range(21) if k != 10]
    rows += [(10 * k, 3, 5.0, 0.1 * k) for k in range(19)]
    path = tmp_path / "tiny.obsmat.txt"
    path.write_text("\n".join(f"{f} {p} {x} 0 {y} 0 0 0" for f, p, x, y in sorted(rows)) + "\n")
    return read_obsmat(path, annotation_step_s=0.4)


def test_windows_are_twenty_consecutive_annotations_of_one_pedestrian(evaluate, recording):
    windows = evaluate.windows_of(recording)
    assert windows.ids.tolist() == [1, 1]  # pedestrian 2's gap and pedestrian 3's 19 make none
    assert np.allclose(windows.observed_at, [7 * 0.4, 8 * 0.4])
    assert windows.observed.shape == (2, 8, 2) and windows.truth.shape == (2, 12, 2)
    assert np.allclose(windows.truth[0, :, 0], 0.4 * np.arange(1, 13))


def test_constant_velocity_scores_the_hand_worked_ade_and_fde(evaluate, recording):
    # Window 1 sees pedestrian 1 at rest: predicted to stay at x = 0 while it walks off at
    # 1 m/s, so its error at the j-th predicted annotation is 0.4 j m: ADE 0.4 x 6.5 = 2.6 m,
    # FDE 4.8 m. Window 2 sees the first step (0 -> 0.4 m in 0.4 s): exact, 0 and 0.
    # Means over the two windows: ADE 1.3 m, FDE 2.4 m.
    windows = evaluate.windows_of(recording)
    errors = evaluate.displacement_errors(LinearPredictor(), evaluate.observations_of(recording), windows)
    assert np.allclose(errors[0], 0.4 * np.arange(1, 13)) and np.allclose(errors[1], 0.0, atol=1e-12)
    assert evaluate.ade_fde(errors) == pytest.approx((1.3, 2.4))


def test_a_predictor_keeping_eight_positions_scores_the_same_on_whole_tracks_as_on_windows_alone(evaluate, recording):
    # The pedestrians' whole tracks (what a planner sees) and each window on its own (only
    # its 8 observations) give `linear` and `smoothed` (history 8) the same errors.
    windows = evaluate.windows_of(recording)
    own = evaluate.window_observations(windows)
    for predictor in (LinearPredictor(), SmoothedPredictor(history=8)):
        whole = evaluate.displacement_errors(predictor, evaluate.observations_of(recording), windows)
        alone = evaluate.displacement_errors(predictor, own, windows, np.arange(len(windows.ids)))
        assert np.allclose(whole, alone, atol=1e-12)
