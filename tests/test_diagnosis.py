"""The contact diagnosis of an episode (navkit.sim.episode) and of a comparison
(navkit.experiments.compare, docs/reproduction/classify.py), against hand-derived figures.

Unless stated otherwise: control period dt = 0.1 s; robot radius 0.1 m, obstacle radius
0.15 m, so the two touch at a centre distance of 0.25 m; arena 20 m x 10 m; the robot at
(2, 5) facing +x, goal (12, 5).

FROZEN robots have linear and angular accelerations of 1e-6 (m/s^2, rad/s^2): on tick k
they command at most k * 1e-7 m/s and never turn noticeably, so in 4 s they move less
than sum_k 1e-7 k * 0.1 s < 1e-5 m. For them a contact is an obstacle walking into a robot
standing still, at the obstacle's speed.

BLIND (tests/blind.py): no constraints, heading and speed costs only: with
the goal straight ahead it drives straight at the largest speed the window allows, every
candidate admissible. Flat out from rest, it commands 0.15 (k + 1) m/s on tick k up to
1.5 m/s from tick 9 on: 0.1 * 0.15 * (1 + ... + 10) = 0.825 m in the first second, then
0.15 m per tick.

WARY: BLIND's costs plus the `collision` constraint with a 0.3 m margin (obstacles assumed
to stay where they are seen, static predictor), with the escape fallback; WARY_BRAKE the
same with the brake fallback. Every rollout starts at the robot's pose, so once an
obstacle's surface is less than 0.3 m from the robot's at a tick's start no candidate is
admissible on that tick.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from blind import blind

from navkit.experiments.compare import Comparison, compare, local_planner_for, write_comparison
from navkit.experiments.records import CONTACT_FIELDS, EPISODE_FIELDS, bearing_sector, contact_csv_columns
from navkit.experiments.statistics import summarise
from navkit.sim.contact import STATIONARY_BELOW_M_S, first_contact_fraction, trailing_run
from navkit.sim.episode import run_episode
from navkit.sim.motion import ObstacleMotion, motion_changes, since_motion_change_s
from navkit.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
CLASSIFY = ROOT / "docs" / "reproduction" / "classify.py"

ROAD = """\
time_limit_s = {limit}
goal_tolerance_m = 0.2
seed = 3

[arena]
x = [0.0, 20.0]
y = [0.0, 10.0]

[robot]
start = [{x0}, 5.0]
heading_rad = 0.0
goal = [{goal}, 5.0]
{limits}
"""
FROZEN = "linear_acceleration = 1e-6\nangular_acceleration = 1e-6"


def road(limit=10.0, x0=2.0, goal=12.0, frozen=False, obstacle="", extra=""):
    return ROAD.format(limit=limit, x0=x0, goal=goal, limits=FROZEN if frozen else "") + extra + obstacle


def walker(position, motion):
    return f"\n[[obstacles]]\npositions = [{list(position)}]\nradius_m = 0.15\nmotion = {motion}\n"


# The obstacle walks from (5, 5) at 1 m/s straight at the frozen robot: the centres are
# 0.25 m apart when it is at x = 2.25, after 2.75 m: t = 2.75 s, halfway through tick 27.
HEAD_ON = road(frozen=True, obstacle=walker((5.0, 5.0), '{ name = "constant_velocity", velocity_m_s = [-1.0, 0.0] }'))

# BLIND flat out from x = 5, an obstacle from behind at 3 m/s: at t = 1 s the robot is at
# 5.825 (1.5 m/s from now on) and the obstacle at 1.75 + 3 = 4.75, 1.075 m behind; the gap
# closes at 1.5 m/s to 0.25 m at t = 1 + 0.825 / 1.5 = 1.55 s (before t = 1 the gap is
# larger: it starts at 3.25 m and shrinks by less than 3 m/s * 1 s).
BEHIND = road(
    x0=5.0, goal=15.0, obstacle=walker((1.75, 5.0), '{ name = "constant_velocity", velocity_m_s = [3.0, 0.0] }')
)

# BLIND flat out into a still obstacle at (6, 5): contact with the robot's centre at 5.75,
# 5.75 - 2.825 = 2.925 m after t = 1 s at 1.5 m/s: t = 2.95 s, halfway through tick 29
# (5.675 -> 5.825). The closest approach is at the tick's end (t = 3.0 s), not the contact.
STILL_AHEAD = road(obstacle=walker((6.0, 5.0), '{ name = "constant_velocity", velocity_m_s = [0.0, 0.0] }'))

# The obstacle walks down from (4, 7) to (4, 5) at 1 m/s (2 s; never nearer the robot than
# 2 m), turns there at t = 2.0 s (sample 20) and walks at the frozen robot along y = 5: 1.75 m
# to x = 2.25, contact at t = 3.75 s, 1.75 s after the turn.
TURN = road(
    frozen=True,
    obstacle=walker((4.0, 7.0), '{ name = "waypoints", points = [[4.0, 5.0], [0.0, 5.0]], speed_m_s = 1.0 }'),
)

# The obstacle walks down from (2, 7) at 1 m/s onto the frozen robot's left side: contact at
# y = 5.25, after 1.75 m: t = 1.75 s, bearing +pi/2 (counter-clockwise from the heading +x).
FROM_LEFT = road(frozen=True, obstacle=walker((2.0, 7.0), '{ name = "constant_velocity", velocity_m_s = [0.0, -1.0] }'))

# The same with a late turn: down from (2.5, 7) to (2.5, 5) (2 s; 0.5 m from the robot's centre
# at the end, 0.25 m of surface gap), then 0.25 m along y = 5 to x = 2.25: contact at
# t = 2.25 s, 0.25 s after the turn.
LATE_TURN = road(
    frozen=True,
    obstacle=walker((2.5, 7.0), '{ name = "waypoints", points = [[2.5, 5.0], [0.0, 5.0]], speed_m_s = 1.0 }'),
)

# BLIND into the face x = 5 of a box: the centre reaches 4.9 on tick 23 (4.775 -> 4.925),
# 0.125 / 0.15 = 5/6 of the way: t = 2.3 + 0.1 * 5 / 6 s.
WALL = road(extra="\n[[static]]\nbox = [5.0, 3.0, 6.0, 7.0]\n")

WARY_CONSTRAINT = '[[constraints]]\nname = "collision"\nmargin_m = 0.3\n'


@pytest.fixture
def files(tmp_path):
    def write(name, text):
        path = tmp_path / name
        path.write_text(text)
        return path

    write("blind.toml", blind())
    write("wary.toml", blind(fallback='fallback = "escape"', constraints=WARY_CONSTRAINT))
    write("wary_brake.toml", blind(fallback='fallback = "brake"', constraints=WARY_CONSTRAINT))
    write.dir = tmp_path
    return write


def episode(files, registry, scenario_text, planner, seed=0):
    scenario = load_scenario(files("scenario.toml", scenario_text), registry)
    return run_episode(
        scenario, local_planner_for(str(files.dir / f"{planner}.toml"), scenario, registry), registry, seed=seed
    ).metrics


# --- contacts in crafted scenarios ---------------------------------------------------------------


def test_an_obstacle_walking_into_a_standing_robot_is_a_contact_it_closed_from_the_front(files, registry):
    m = episode(files, registry, HEAD_ON, "blind")
    assert (m["outcome"], m["collisions"], len(m["contacts"])) == ("collision", 1, 1)
    c = m["contacts"][0]
    assert set(c) == set(CONTACT_FIELDS)
    # Derivation at HEAD_ON: 2.75 s (the robot's < 1e-5 m of creep moves it by < 1e-5 s).
    assert c["time_s"] == pytest.approx(2.75, abs=1e-4)
    assert c["obstacle_id"] == 0
    # Dead ahead; the obstacle closes at its full 1 m/s, the robot at its creep (< 1e-5 m/s).
    assert c["bearing_rad"] == pytest.approx(0.0, abs=1e-4)
    assert c["obstacle_closing_m_s"] == pytest.approx(1.0, abs=1e-9)
    assert abs(c["robot_closing_m_s"]) < 1e-5 and abs(c["robot_speed_m_s"]) < 1e-5
    assert c["closed_by"] == "obstacle"
    # BLIND always has admissible candidates; constant velocity from t = 0 never changes course.
    assert (c["braking"], c["fallback"], c["ticks_without_admissible"], c["since_heading_change_s"]) == (
        False,
        "",
        0,
        None,
    )


def test_an_obstacle_overtaking_from_behind_is_a_rear_contact_the_obstacle_closed(files, registry):
    m = episode(files, registry, BEHIND, "blind")
    c = m["contacts"][0]
    # Derivation at BEHIND: contact at 1.55 s, the robot at 1.5 m/s.
    assert c["time_s"] == pytest.approx(1.55, abs=1e-9)
    assert c["robot_speed_m_s"] == pytest.approx(1.5, abs=1e-9)
    # The obstacle is straight behind (bearing pi, wrapped to -pi); the robot drives away from
    # it (-1.5 m/s of closing), the obstacle comes on at 3 m/s.
    assert abs(c["bearing_rad"]) == pytest.approx(math.pi, abs=1e-6)
    assert bearing_sector(c["bearing_rad"]) == "rear"
    assert c["robot_closing_m_s"] == pytest.approx(-1.5, abs=1e-9)
    assert c["obstacle_closing_m_s"] == pytest.approx(3.0, abs=1e-9)
    assert c["closed_by"] == "obstacle"
    assert c["since_heading_change_s"] is None


def test_an_obstacle_from_the_left_has_a_positive_bearing(files, registry):
    c = episode(files, registry, FROM_LEFT, "blind")["contacts"][0]
    # Derivation at FROM_LEFT.
    assert c["time_s"] == pytest.approx(1.75, abs=1e-4)
    assert c["bearing_rad"] == pytest.approx(math.pi / 2, abs=1e-4)
    assert bearing_sector(c["bearing_rad"]) == "side"
    assert c["obstacle_closing_m_s"] == pytest.approx(1.0, abs=1e-9) and c["closed_by"] == "obstacle"


def test_the_contact_instant_is_when_the_surfaces_meet_not_the_closest_approach(files, registry):
    m = episode(files, registry, STILL_AHEAD, "blind")
    c = m["contacts"][0]
    # Derivation at STILL_AHEAD: 2.95 s (the tick's closest approach is at its end, 3.0 s).
    assert c["time_s"] == pytest.approx(2.95, abs=1e-9)
    # The robot drives into a still obstacle dead ahead: it closed the gap, at 1.5 m/s.
    assert c["closed_by"] == "robot"
    assert (c["robot_closing_m_s"], c["obstacle_closing_m_s"]) == (
        pytest.approx(1.5, abs=1e-9),
        pytest.approx(0.0, abs=1e-12),
    )
    assert c["bearing_rad"] == pytest.approx(0.0, abs=1e-9)
    # It never moved: no change of course.
    assert c["since_heading_change_s"] is None


def test_a_contact_after_a_turn_counts_the_time_since_the_turn(files, registry):
    c = episode(files, registry, TURN, "blind")["contacts"][0]
    # Derivation at TURN: contact at 3.75 s, 1.75 s after the turn at 2.0 s, from the front.
    assert c["time_s"] == pytest.approx(3.75, abs=1e-4)
    assert c["since_heading_change_s"] == pytest.approx(1.75, abs=1e-4)
    assert c["bearing_rad"] == pytest.approx(0.0, abs=1e-4)


def test_a_contact_with_static_geometry_has_no_obstacle_and_is_closed_by_the_robot(files, registry):
    m = episode(files, registry, WALL, "blind")
    c = m["contacts"][0]
    # Derivation at WALL: 2.3 + 0.1 * 5/6 s, at 1.5 m/s straight into the face ahead.
    assert c["time_s"] == pytest.approx(2.3 + 0.1 * 5 / 6, abs=1e-8)
    assert c["obstacle_id"] is None and c["since_heading_change_s"] is None
    assert c["bearing_rad"] == pytest.approx(0.0, abs=1e-6)
    assert (c["robot_closing_m_s"], c["obstacle_closing_m_s"], c["closed_by"]) == (
        pytest.approx(1.5, abs=1e-6),
        0.0,
        "robot",
    )


def test_a_run_of_ticks_with_nothing_admissible_ends_in_the_contact(files, registry):
    m = episode(files, registry, HEAD_ON, "wary")
    c = m["contacts"][0]
    # The obstacle's surface is 2.75 - t m from the robot's at tick start t (HEAD_ON): 0.35 m at
    # 2.4 s (admissible: standing still keeps 0.35 > 0.3 m), 0.25, 0.15, 0.05 m at 2.5, 2.6, 2.7 s
    # (nothing admissible), and contact during tick 27 (2.7 s): a run of 3 ticks, 0.3 s in all,
    # every one under the escape fallback, which does not brake.
    assert c["ticks_without_admissible"] == 3
    assert (m["time_no_admissible_s"], m["fallback_ticks"], m["braking_ticks"]) == (pytest.approx(0.3, abs=1e-12), 3, 0)
    assert (c["fallback"], c["braking"]) == ("escape", False)
    # Still the obstacle's doing, at 2.75 s, in front of a robot standing still.
    assert c["closed_by"] == "obstacle" and c["time_s"] == pytest.approx(2.75, abs=1e-4)
    assert abs(c["robot_speed_m_s"]) < STATIONARY_BELOW_M_S


def test_under_the_brake_fallback_the_contact_is_braking(files, registry):
    m = episode(files, registry, HEAD_ON, "wary_brake")
    c = m["contacts"][0]
    # As above, the same three ticks: now each one brakes.
    assert (c["ticks_without_admissible"], c["fallback"], c["braking"]) == (3, "brake", True)
    assert (m["braking_ticks"], m["fallback_ticks"]) == (3, 3)


# --- time stationary, time with nothing admissible -------------------------------------------------


def test_a_robot_driving_off_from_rest_is_stationary_for_its_first_tick_only(files, registry):
    m = episode(files, registry, road(limit=3.0), "wary")
    # Nothing in the way: every tick has admissible candidates. Tick k starts at
    # min(0.15 k, 1.5) m/s (BLIND's profile), below 0.05 m/s only for k = 0: 0.1 s of the
    # 3 s / 0.1 s = 30 ticks (3 s is too short to reach the goal 10 m ahead).
    assert (m["outcome"], m["ticks"]) == ("timeout", 30)
    assert (m["time_stationary_s"], m["time_no_admissible_s"], m["fallback_ticks"], m["contacts"]) == (
        pytest.approx(0.1, abs=1e-12),
        0.0,
        0,
        [],
    )
    # That one tick at rest had admissible candidates: it counts as standing still while
    # the robot could have moved.
    assert m["time_stationary_admissible_s"] == pytest.approx(0.1, abs=1e-12)


def test_a_frozen_robot_is_stationary_on_every_tick(files, registry):
    m = episode(files, registry, HEAD_ON, "wary")
    # Ticks 0..27 (the contact in tick 27): 28 ticks below 0.05 m/s (its speed < 3e-6 m/s).
    assert (m["ticks"], m["time_stationary_s"]) == (28, pytest.approx(2.8, abs=1e-12))
    # Of those, the run of ticks with nothing admissible that ended in the contact does not
    # count as standing still by choice; every earlier tick does.
    run = m["contacts"][0]["ticks_without_admissible"]
    assert run > 0 and m["time_stationary_admissible_s"] == pytest.approx(0.1 * (28 - run), abs=1e-9)


def test_the_new_metrics_are_plain_json_of_their_documented_types(files, registry):
    m = episode(files, registry, HEAD_ON, "wary")
    assert type(m["fallback_ticks"]) is int
    assert all(type(m[k]) is float for k in ("time_no_admissible_s", "time_stationary_s"))
    c = m["contacts"][0]
    assert type(c["ticks_without_admissible"]) is int and type(c["obstacle_id"]) is int and type(c["braking"]) is bool
    assert all(
        type(c[k]) is float
        for k in ("time_s", "robot_speed_m_s", "robot_closing_m_s", "obstacle_closing_m_s", "bearing_rad")
    )
    assert json.loads(json.dumps(m, allow_nan=False)) == m


# --- the helpers ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("flags", "run"),
    [
        ([False, True, True, False, True, True, True], 3),  # the last three
        ([True, True, False], 0),  # the last one is false
        ([True, True, True, True], 4),  # every one
        ([], 0),
    ],
)
def test_trailing_run_counts_the_true_flags_at_the_end(flags, run):
    assert trailing_run(flags) == run


# Samples 0..8 at dt = 0.1 s: still over ticks 0-2 (samples 0..3 at the origin), then 0.1 m per
# tick along +x over ticks 3-5 (to (0.3, 0) at sample 6), then along +y over ticks 6-7.
# Changes: at sample 3 (starts moving) and at sample 6 (a 90 deg turn).
TURNING = np.array([[0, 0], [0, 0], [0, 0], [0, 0], [0.1, 0], [0.2, 0], [0.3, 0], [0.3, 0.1], [0.3, 0.2]], dtype=float)


def _motion(*paths):
    positions = np.stack(paths)
    return ObstacleMotion(
        np.arange(len(paths)), np.full(len(paths), 0.15), 0.1 * np.arange(positions.shape[1]), positions
    )


def test_motion_changes_at_a_start_and_at_a_turn():
    assert motion_changes(TURNING).tolist() == [3, 6]


def test_a_turn_within_the_tolerance_is_no_change():
    # Ticks 3-5 as above, then 0.1 m at 1e-4 rad (below the 1e-3 rad tolerance) off +x.
    slight = TURNING.copy()
    slight[7:] = slight[6] + 0.1 * np.arange(1, 3)[:, None] * np.array([math.cos(1e-4), math.sin(1e-4)])
    assert motion_changes(slight).tolist() == [3]


def test_stopping_is_a_change():
    # Along +x over ticks 0-2, then still at (0.3, 0): the change is at sample 3.
    stop = np.array([[0, 0], [0.1, 0], [0.2, 0], [0.3, 0], [0.3, 0], [0.3, 0]], dtype=float)
    assert motion_changes(stop).tolist() == [3]


def test_an_absent_obstacle_appearing_and_walking_changes_course_when_it_starts():
    # NaN (absent) for samples 0-1, then 0.1 m per tick along +y from sample 2: ticks 0-1 do not
    # move (a displacement to or from NaN), tick 2 does: a change at sample 2.
    appearing = np.array([[np.nan, np.nan], [np.nan, np.nan], [0, 0], [0, 0.1], [0, 0.2]], dtype=float)
    assert motion_changes(appearing).tolist() == [2]


def test_since_motion_change_is_the_time_from_the_last_change_before_the_contact():
    motion = _motion(TURNING, 0.1 * np.arange(9)[:, None] * np.array([0.6, 0.8]))  # obstacle 1: 1 m/s, constant
    # Contact at 0.75 s in tick 7: the last change of obstacle 0 is at sample 6 (0.6 s): 0.15 s.
    assert since_motion_change_s(motion, 0, 7, 0.75) == pytest.approx(0.15, abs=1e-12)
    # Contact at 0.52 s in tick 5: the turn at sample 6 is still to come; the start at sample 3
    # (0.3 s) was 0.22 s before.
    assert since_motion_change_s(motion, 0, 5, 0.52) == pytest.approx(0.22, abs=1e-12)
    # A turn at the contact tick's own start counts: tick 6, contact at 0.63 s: 0.03 s.
    assert since_motion_change_s(motion, 0, 6, 0.63) == pytest.approx(0.03, abs=1e-12)
    # Tick 2: still since t = 0, no change yet.
    assert since_motion_change_s(motion, 0, 2, 0.25) is None
    # Constant velocity from t = 0: never.
    assert since_motion_change_s(motion, 1, 7, 0.75) is None


def test_first_contact_is_the_earlier_root_of_the_contact_distance():
    # Still robot at the origin, obstacle (1, 0) -> (0, 0) over the tick: 0.25 m apart when the
    # obstacle has come 0.75 m, s = 0.75 (the closest approach is at s = 1).
    s = first_contact_fraction(np.zeros(2), np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 0.0]), 0.25)
    assert s == pytest.approx(0.75, abs=1e-12)
    # Already overlapping at the tick's start: s = 0.
    assert first_contact_fraction(np.zeros(2), np.zeros(2), np.array([0.1, 0.0]), np.array([0.5, 0.0]), 0.25) == 0.0


# --- determinism ---------------------------------------------------------------------------------

CROWD = (
    road(limit=8.0).replace("seed = 3", "seed = 3\nstop_on_collision = false")
    + """
[[obstacles]]
count = 4
radius_m = 0.15
spawn = { x = [4.0, 10.0], y = [3.5, 6.5] }
min_start_gap_m = 0.5
motion = { name = "random_heading", speed_m_s = 1.05, heading_period_s = 0.5 }
"""
)


def test_one_seed_gives_identical_contacts(files, registry):
    # BLIND drives through the crowd and runs on after each contact (stop_on_collision = false).
    with_contacts = 0
    for seed in range(6):
        a, b = (episode(files, registry, CROWD, "blind", seed=seed) for _ in range(2))
        assert a["contacts"] == b["contacts"] and a == b
        assert len(a["contacts"]) == a["collisions"]
        with_contacts += bool(a["contacts"])
    assert with_contacts, "set-up: some seed of 0-5 has a contact"


# --- summaries --------------------------------------------------------------------------------


def _contact(speed=0.0, braking=False, fallback="", run=0, closed_by="obstacle", bearing_deg=0.0, since=None):
    return {
        "time_s": 1.0,
        "obstacle_id": 0,
        "robot_speed_m_s": speed,
        "braking": braking,
        "fallback": fallback,
        "ticks_without_admissible": run,
        "robot_closing_m_s": 0.0,
        "obstacle_closing_m_s": 1.0,
        "closed_by": closed_by,
        "bearing_rad": math.radians(bearing_deg),
        "since_heading_change_s": since,
        # Closing at 0.0 m/s: at rest below 0.05 m/s, else moving but not closing (docs/formats.md, fault).
        "fault": "at_rest" if abs(speed) < 0.05 else "not_closing",
    }


def _ep(outcome, contacts, no_admissible=0.0, stationary=0.0):
    return {
        "outcome": outcome,
        "arrival_time_s": 10.0 if outcome == "goal" else None,
        "min_clearance_m": 0.1,
        "time_no_admissible_s": no_admissible,
        "time_stationary_s": stationary,
        "time_stationary_admissible_s": stationary,
        "left_arena_s": None,
        "contacts": contacts,
    }


# Four contacts in three episodes (the third ran on after a contact and reached its goal).
CONTACTS = [
    _contact(
        speed=0.0, braking=True, fallback="brake", run=5, bearing_deg=45.0, since=0.5
    ),  # front (45 is front), recent
    _contact(speed=0.04, fallback="escape", run=2, bearing_deg=-100.0, since=0.51),  # standstill (< 0.05), side
    _contact(speed=0.05, run=0, closed_by="robot", bearing_deg=135.0),  # 0.05 is not below 0.05; side (135 is side)
    _contact(speed=1.2, fallback="escape", run=1, bearing_deg=-170.0, since=0.2),  # rear, recent
]
EPISODES = [
    _ep("collision", CONTACTS[:1], 0.5, 2.0),
    _ep("collision", CONTACTS[1:2], 0.3, 1.0),
    _ep("goal", CONTACTS[2:], 0.1, 0.0),
]


def test_summary_classifies_every_contact_of_the_episodes():
    c = summarise(EPISODES)["contacts"]
    # Runs 5, 2, 0, 1: median (1 + 2) / 2 = 1.5.
    assert c == {
        "count": 4,
        "at_standstill": 2,
        "braking": 1,
        "under_fallback": 3,
        "median_ticks_without_admissible": 1.5,
        "closed_by": {"obstacle": 3, "robot": 1},
        "bearing_sector": {"front": 1, "side": 2, "rear": 1},
        "heading_change_within_0_5_s": 2,
    }


def test_summary_means_the_diagnostic_times_over_the_trials():
    s = summarise(EPISODES)
    # (0.5 + 0.3 + 0.1) / 3 and (2 + 1 + 0) / 3.
    assert s["mean_time_no_admissible_s"] == pytest.approx(0.3, abs=1e-6)
    assert s["mean_time_stationary_s"] == pytest.approx(1.0, abs=1e-6)


def test_summary_without_contacts_has_no_median():
    c = summarise([_ep("goal", [])])["contacts"]
    assert (c["count"], c["median_ticks_without_admissible"], c["bearing_sector"]) == (
        0,
        None,
        {"front": 0, "side": 0, "rear": 0},
    )


def test_trials_csv_flattens_the_first_contact(tmp_path):
    base = {
        "trial": 1,
        "seed": 1,
        "path_length_m": 1.0,
        "collisions": 2,
        "collisions_at_fault": 0,
        "collisions_at_rest": 2,
        "collisions_robot_on_person": 0,
        "collisions_person_on_robot": 2,
        "time_near_s": 0.0,
        "discomfort_frequency": 0.0,
        "time_intimate_s": 0.0,
        "time_personal_s": 0.0,
        "mean_abs_angular_acceleration": 0.0,
        "ticks": 10,
        "braking_ticks": 1,
        "fallback_ticks": 2,
    }
    episodes = [
        {
            **base,
            **_ep(
                "goal",
                [
                    _contact(speed=0.01, braking=True, fallback="brake", run=4, bearing_deg=90.0, since=0.3),
                    _contact(bearing_deg=10.0),
                ],
            ),
        },
        {**base, **_ep("goal", []), "trial": 2, "seed": 2, "collisions": 0, "collisions_at_rest": 0},
    ]
    results = {
        "planners": {"p": {"composition": "p", "episodes": episodes, "summary": summarise(episodes)}},
        "paired": {},
    }
    write_comparison(Comparison(results, {"planners": {}}, ("p",)), tmp_path)
    with open(tmp_path / "trials.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        assert reader.fieldnames == ["trial", "seed", "planner", *EPISODE_FIELDS, *contact_csv_columns()]
        first, second = list(reader)
    # The first of the two contacts; its bearing pi/2 rad in degrees is 90.
    assert (first["contact_bearing_deg"], first["contact_fallback"], first["contact_braking"]) == (
        "90.0",
        "brake",
        "True",
    )
    assert (
        first["contact_ticks_without_admissible"],
        first["contact_since_heading_change_s"],
        first["contact_robot_speed_m_s"],
    ) == ("4", "0.3", "0.01")
    assert all(second[k] == "" for k in contact_csv_columns())


# --- a comparison's files and classify.py -----------------------------------------------------


@pytest.fixture
def compared(files):
    """Three comparisons of two trials each (constant motion: both trials alike):
    head_on (WARY, WARY_BRAKE), behind (BLIND), late_turn (BLIND)."""
    out = {}
    for name, text, planners in (
        ("head_on", HEAD_ON, ["wary", "wary_brake"]),
        ("behind", BEHIND, ["blind"]),
        ("late_turn", LATE_TURN, ["blind"]),
    ):
        scenario = files(f"{name}.toml", text)
        comparison = compare(
            str(scenario), [str(files.dir / f"{p}.toml") for p in planners], trials=2, seed=5, load_external=False
        )
        write_comparison(comparison, files.dir / name)
        out[name] = files.dir / name / "results.json"
    return out


def _classify(*args):
    return subprocess.run([sys.executable, str(CLASSIFY), *map(str, args)], capture_output=True, text=True, cwd=ROOT)


def _table(text):
    lines = [line for line in text.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    return [dict(zip(header, (c.strip() for c in line.strip("|").split("|")), strict=True)) for line in lines[2:]]


def test_results_json_episodes_carry_the_new_fields(compared):
    results = json.loads(compared["head_on"].read_text())
    for planner in ("wary", "wary_brake"):
        for e in results["planners"][planner]["episodes"]:
            assert {"fallback_ticks", "time_no_admissible_s", "time_stationary_s", "contacts"} <= set(e)
            # The run of 3 ticks with nothing admissible of
            # test_a_run_of_ticks_with_nothing_admissible_ends_in_the_contact.
            assert (e["time_no_admissible_s"], e["fallback_ticks"], len(e["contacts"])) == (
                pytest.approx(0.3, abs=1e-12),
                3,
                1,
            )
            assert e["contacts"][0]["ticks_without_admissible"] == 3


def test_trials_csv_carries_the_first_contact(compared):
    with open(compared["behind"].parent / "trials.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    # BEHIND: 1.55 s, rear (-180 deg), closed by the obstacle, on both trials.
    assert len(rows) == 2
    for row in rows:
        assert float(row["contact_time_s"]) == pytest.approx(1.55, abs=1e-9)
        assert abs(float(row["contact_bearing_deg"])) == pytest.approx(180.0, abs=1e-4)
        assert (row["contact_closed_by"], row["contact_fallback"], row["contact_since_heading_change_s"]) == (
            "obstacle",
            "",
            "",
        )
        assert float(row["time_stationary_s"]) == pytest.approx(0.1, abs=1e-12)


def test_classify_prints_one_row_per_planner_and_file_matching_the_contacts(compared):
    done = _classify(compared["head_on"], compared["behind"], compared["late_turn"])
    assert done.returncode == 0, done.stderr
    rows = _table(done.stdout)
    assert [(r["planner"], Path(r["file"]).parent.name) for r in rows] == [
        ("wary", "head_on"),
        ("wary_brake", "head_on"),
        ("blind", "behind"),
        ("blind", "late_turn"),
    ]
    wary, brake, behind, late = rows
    # head_on: two trials, each a contact at standstill, from the front, closed by the obstacle,
    # after 3 ticks with nothing admissible (under the fallback: escape, or brake which brakes);
    # 0.3 s with nothing admissible, 2.8 s stationary per trial.
    for row, braking in ((wary, "0"), (brake, "2")):
        assert (row["trials"], row["collisions"], row["at standstill"], row["braking"], row["under a fallback"]) == (
            "2",
            "2",
            "2",
            braking,
            "2",
        )
        assert (row["median ticks nothing admissible"], row["closed by obstacle"], row["closed by robot"]) == (
            "3.0",
            "2",
            "0",
        )
        assert (row["front"], row["side"], row["rear"], row["heading change <= 0.5 s"]) == ("2", "0", "0", "0")
        assert (row["mean time nothing admissible [s]"], row["mean time stationary [s]"]) == ("0.30", "2.80")
    # behind: at 1.5 m/s (not standstill), from the rear, always admissible; stationary 0.1 s.
    assert (
        behind["collisions"],
        behind["at standstill"],
        behind["under a fallback"],
        behind["median ticks nothing admissible"],
    ) == ("2", "0", "0", "0.0")
    assert (behind["front"], behind["rear"], behind["closed by obstacle"], behind["mean time stationary [s]"]) == (
        "0",
        "2",
        "2",
        "0.10",
    )
    # late_turn: the obstacle turned 0.25 s before walking into the frozen robot from the front.
    assert (late["collisions"], late["at standstill"], late["front"], late["heading change <= 0.5 s"]) == (
        "2",
        "2",
        "2",
        "2",
    )


def test_classify_refuses_a_missing_file_on_one_line(tmp_path):
    done = _classify(tmp_path / "missing.json")
    assert done.returncode == 2 and "no such file" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


def test_classify_refuses_results_without_the_diagnosis_and_says_to_rerun(compared, tmp_path):
    results = json.loads(compared["behind"].read_text())
    for planner in results["planners"].values():
        for key in ("contacts", "mean_time_no_admissible_s", "mean_time_stationary_s"):
            del planner["summary"][key]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(results))
    done = _classify(old)
    assert done.returncode == 2 and "rerun the comparison" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


def test_classify_refuses_a_file_that_is_not_json(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    done = _classify(bad)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
