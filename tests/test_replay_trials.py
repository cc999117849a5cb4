"""Replay scenarios as trial generators: each trial's start time drawn from the recording
where a region is busy, and frame numbers turned into times at the recording's own rate.

Every recording here is synthetic, written by the test: ETH/UCY-like rows
``frame id x 0 y 0 0 0``, annotated every 10 frames (0.4 s at 25 fps) unless stated.
"""

from __future__ import annotations

import numpy as np
import pytest

import navkit
from navkit.errors import ConfigError
from navkit.io.pedestrians import BusyRegion, busy_instants, read_obsmat
from navkit.sim.motion import generate_obstacle_motion, replay_start_times
from navkit.sim.scenario import load_scenario
from navkit_builtins.motion_models import Replay


@pytest.fixture(scope="module")
def registry():
    return navkit.load_plugins(load_external=False).registry


def _write(path, rows):
    path.write_text("\n".join(f"{f} {p} {x!r} 0 {y!r} 0 0 0" for f, p, x, y in rows) + "\n")
    return path


def _square(tmp_path):
    """Frames 0..390 (t = 0..15.6 s). In the box [0, 0, 2, 2]: pedestrian 1 always,
    2 over t = 4..8 s, 3 over t = 6..10 s, so three people exactly at t = 6.0, 6.4, ..., 8.0.
    Pedestrian 4 stands outside it all along; 5, outside it too, stands 0.5 m from the
    robot's start (1.5, 3.0) over t = 6.0..6.8 s."""
    rows = []
    for f in range(0, 400, 10):
        rows += [(f, 1, 1.0, 1.0), (f, 4, 5.0, 5.0)]
        if 100 <= f <= 200:
            rows.append((f, 2, 1.5, 1.0))
        if 150 <= f <= 250:
            rows.append((f, 3, 0.5, 1.5))
        if 150 <= f <= 170:
            rows.append((f, 5, 1.5, 2.5))
    return _write(tmp_path / "square.txt", rows)


def _scenario(tmp_path, registry, **motion):
    _square(tmp_path)
    params = {"file": "'square.txt'", "annotation_step_s": "0.4", "busy_region": "[0.0, 0.0, 2.0, 2.0]", **motion}
    table = ", ".join(f"{k} = {v}" for k, v in params.items())
    path = tmp_path / "busy.toml"
    path.write_text(
        f"""time_limit_s = 4.0
[arena]
x = [-1.0, 10.0]
y = [-1.0, 10.0]
[robot]
start = [1.5, 3.0]
goal = [9.0, 9.0]
[[obstacles]]
motion = {{ name = "replay", {table} }}
"""
    )
    return load_scenario(path, registry)


THREE_PEOPLE = [6.0, 6.4, 6.8, 7.2, 7.6, 8.0]  # [s] the instants with three people in the box


# --- drawing start times ---------------------------------------------------------------------


def test_a_drawn_start_is_an_instant_with_min_people_in_the_region(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, min_people=3)
    starts = {replay_start_times(scenario, registry, seed)[0] for seed in range(30)}
    assert all(min(abs(s - t) for t in THREE_PEOPLE) < 1e-9 for s in starts)


def test_the_same_seed_draws_the_same_start_and_the_same_motion(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, min_people=3)
    assert replay_start_times(scenario, registry, 7) == replay_start_times(scenario, registry, 7)
    first, again = (generate_obstacle_motion(scenario, registry, 7) for _ in range(2))
    assert np.array_equal(first.positions, again.positions, equal_nan=True)


def test_different_trials_draw_different_start_times(tmp_path, registry):
    # Six candidates, 20 seeds: all on one would be a chance of 6 ** -19.
    scenario = _scenario(tmp_path, registry, min_people=3)
    assert len({replay_start_times(scenario, registry, seed)[0] for seed in range(20)}) > 1


def test_the_reported_start_is_the_one_the_motion_used(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, min_people=3)
    start = replay_start_times(scenario, registry, 3)[0]
    motion = generate_obstacle_motion(scenario, registry, 3)
    recording = read_obsmat(tmp_path / "square.txt", annotation_step_s=0.4)
    expected = recording.positions_at(start + motion.times_s)
    expected = expected[np.isfinite(expected[:, :, 0]).any(axis=1)]
    assert np.allclose(motion.positions, expected, equal_nan=True)
    x, y = motion.positions[:, 0].T
    with np.errstate(invalid="ignore"):
        assert ((x >= 0) & (x <= 2) & (y >= 0) & (y <= 2)).sum() == 3  # at t = 0, three in the box


def test_candidates_are_kept_min_gap_s_apart_in_time_order(tmp_path):
    recording = read_obsmat(_square(tmp_path), annotation_step_s=0.4)
    region = BusyRegion((0.0, 0.0, 2.0, 2.0), min_people=3)
    assert busy_instants(recording, region, duration_s=4.0, min_gap_s=0.8) == pytest.approx([6.0, 6.8, 7.6])
    assert busy_instants(recording, region, duration_s=4.0) == pytest.approx(THREE_PEOPLE)


def test_clear_radius_m_leaves_out_instants_with_someone_near_the_robots_start(tmp_path, registry):
    # Pedestrian 5 stands 0.5 m from the start over 6.0..6.8 s: a 1 m radius excludes those.
    scenario = _scenario(tmp_path, registry, min_people=3, clear_radius_m=1.0)
    starts = {round(replay_start_times(scenario, registry, seed)[0], 6) for seed in range(40)}
    assert starts <= {7.2, 7.6, 8.0} and len(starts) > 1


def test_the_whole_episode_lies_within_the_recording(tmp_path):
    # One person in the box over 0..15.6 s: a 10 s episode can start at 5.6 s at the latest.
    recording = read_obsmat(_square(tmp_path), annotation_step_s=0.4)
    assert busy_instants(recording, BusyRegion((0.0, 0.0, 2.0, 2.0)), duration_s=10.0)[-1] == pytest.approx(5.6)


def test_busy_region_is_in_arena_coordinates_after_offset_m(tmp_path, registry):
    # Shifted by (10, 0), the box of the recording's three people is [10, 0, 12, 2].
    scenario = _scenario(tmp_path, registry, min_people=3, busy_region="[10.0, 0.0, 12.0, 2.0]", offset_m="[10.0, 0.0]")
    assert min(abs(replay_start_times(scenario, registry, 0)[0] - t) for t in THREE_PEOPLE) < 1e-9


def test_an_impossible_request_names_the_file_the_keys_and_the_busiest_instant(tmp_path, registry):
    scenario = _scenario(tmp_path, registry, min_people=4)
    with pytest.raises(ConfigError) as caught:
        generate_obstacle_motion(scenario, registry, 0)
    message = str(caught.value)
    assert "square.txt" in message and "busy_region" in message and "min_people = 4" in message
    assert "the busiest had 3 people in the region (at t = 6.00 s)" in message
    assert "\n" not in message


def test_start_s_with_busy_region_is_refused(tmp_path, registry):
    with pytest.raises(ConfigError, match="found both"):
        _scenario(tmp_path, registry, start_s="2.0")


def test_drawing_keys_without_busy_region_are_refused(tmp_path):
    with pytest.raises(ValueError, match="min_people: used only to draw start times"):
        Replay(file="square.txt", annotation_step_s=0.4, min_people=3)


# --- frame rates -----------------------------------------------------------------------------


def _walk(tmp_path, step):
    """Pedestrian 1 accelerating along x (x = 0.1 k^2, y = 0.05 k) at frames 0, step, ..., 8 step."""
    return _write(tmp_path / "walk.txt", [(step * k, 1, 0.1 * k * k, 0.05 * k) for k in range(9)])


@pytest.mark.parametrize(
    "step, rate", [(6, 15.0), (10, 25.0)], ids=["eth_6_frames_at_15_fps", "ucy_10_frames_at_25_fps"]
)
def test_replayed_positions_and_speeds_match_the_recordings_finite_differences(tmp_path, step, rate):
    _walk(tmp_path, step)
    times = 0.1 * np.arange(33)  # 3.2 s of 0.1 s ticks: every fourth tick an annotation (0.4 s)
    positions = Replay(file="walk.txt", annotation_step_s=0.4).generate(None, times, None, scenario_dir=str(tmp_path))[
        0
    ]
    k = np.arange(9)
    recorded = np.column_stack([0.1 * k * k, 0.05 * k])
    assert np.allclose(positions[::4], recorded, atol=1e-12)
    # Between annotations k and k + 1: |dp| / (step frames) * rate, e.g. k = 0: 0.1118 / 6 * 15 = 0.2795 m/s.
    by_hand = np.hypot(*np.diff(recorded, axis=0).T) / step * rate
    replayed = np.hypot(*np.diff(positions, axis=0).T) / 0.1  # (32,) speed over each tick
    assert np.allclose(replayed, np.repeat(by_hand, 4), rtol=1e-9)


@pytest.mark.parametrize("step, rate", [(6, 15.0), (10, 25.0)])
def test_the_frame_rate_is_the_files_frame_step_over_the_annotation_step(tmp_path, step, rate):
    recording = read_obsmat(_walk(tmp_path, step), annotation_step_s=0.4)
    assert (recording.frame_step, recording.frame_rate_hz) == (step, pytest.approx(rate))


def test_a_frame_rate_that_disagrees_with_the_annotation_step_is_refused(tmp_path):
    # hotel's trap: 10-frame steps read at 15 fps would be 0.667 s apart, not 0.4 s.
    with pytest.raises(ConfigError) as caught:
        read_obsmat(_walk(tmp_path, 10), frame_rate_hz=15.0, annotation_step_s=0.4)
    message = str(caught.value)
    assert "walk.txt" in message and "frame_rate_hz = 15 Hz" in message and "0.6667 s" in message and "25 Hz" in message


def test_a_replay_without_a_frame_rate_or_an_annotation_step_is_refused():
    with pytest.raises(ValueError, match="expected frame_rate_hz .* or annotation_step_s"):
        Replay(file="walk.txt")
