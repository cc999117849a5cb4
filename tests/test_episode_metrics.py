"""EpisodeMetrics (navkit.sim.metrics): the counters of one episode, on a hand-made run of
ticks whose metrics are worked out by hand (dt = 0.1 s)."""

from __future__ import annotations

import pytest

from navkit.sim.metrics import EpisodeMetrics


def test_a_hand_made_run_of_ticks_gives_the_metrics_worked_out_by_hand():
    m = EpisodeMetrics(0.1)
    # Tick 1: at rest, nothing admissible, braking; 0.2 m from an obstacle (within d_safe 0.375 m),
    # 0.6 m from it at the tick's start (the personal zone, 0.45-1.2 m, surface to surface).
    m.decided(True, "brake", 0, 0.0)
    m.near_people(0.2, 0.6)
    assert not m.cleared(0.2, 0.375)
    m.moved(1.0, 0.5)  # |0.5 - 0| / 0.1 = 5 rad/s^2
    # Tick 2: moving, three admissible; touching (-0.01 m): a new contact.
    m.decided(False, "", 3, 1.0)
    m.near_people(-0.01, 0.3)  # discomfort (below 0.2 m), the intimate zone (below 0.45 m)
    assert m.cleared(-0.01, 0.375)
    m.touched({"fault": "at_fault", "closed_by": "robot"})
    m.moved(1.0, -0.5)  # |-0.5 - 0.5| / 0.1 = 10 rad/s^2
    # Tick 3: still touching (-0.02 m): the same contact, not a new one.
    m.decided(False, "escape", 0, 1.0)
    m.near_people(-0.02, 0.29)
    assert not m.cleared(-0.02, 0.375)
    m.moved(0.5, -0.5)  # 0 rad/s^2
    metrics = m.as_dict()
    assert metrics["ticks"] == 3
    assert metrics["path_length_m"] == pytest.approx(0.25)  # (1.0 + 1.0 + 0.5) m/s x 0.1 s
    assert metrics["mean_abs_angular_acceleration"] == pytest.approx(5.0)  # (5 + 10 + 0) / 3
    assert metrics["min_clearance_m"] == pytest.approx(-0.02)
    assert metrics["time_near_s"] == pytest.approx(0.3)  # every tick within d_safe
    assert metrics["collisions"] == 1 and metrics["collisions_at_fault"] == 1 and metrics["collisions_at_rest"] == 0
    assert (metrics["braking_ticks"], metrics["fallback_ticks"]) == (1, 2)
    assert metrics["time_no_admissible_s"] == pytest.approx(0.2)  # ticks 1 and 3
    assert metrics["time_stationary_s"] == pytest.approx(0.1)  # tick 1 only
    assert metrics["time_stationary_admissible_s"] == 0.0
    assert m.no_admissible_run == 1  # tick 3, after tick 2 had candidates
    assert (metrics["outcome"], metrics["arrival_time_s"], metrics["left_arena_s"]) == ("timeout", None, None)
    # ticks 2 and 3 within 0.2 m of an obstacle's surface: 2 of 3 ticks
    assert metrics["discomfort_frequency"] == pytest.approx(2 / 3)
    assert metrics["time_intimate_s"] == pytest.approx(0.2) and metrics["time_personal_s"] == pytest.approx(0.1)
    assert (metrics["collisions_robot_on_person"], metrics["collisions_person_on_robot"]) == (1, 0)


def test_an_episode_that_never_came_near_anything_has_no_clearance():
    m = EpisodeMetrics(0.1)
    m.decided(False, "", 5, 0.0)
    assert not m.cleared(float("inf"), 0.375)
    m.moved(0.0, 0.0)
    metrics = m.as_dict()
    assert metrics["min_clearance_m"] is None and metrics["time_near_s"] == 0.0 and metrics["collisions"] == 0
