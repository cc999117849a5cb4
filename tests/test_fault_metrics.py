"""Collisions split by fault, Wilson's interval and arrival as a multiple of the obstacle-free
time T* (navkit.sim.contact.contact_fault, navkit.experiments.statistics.wilson_interval and summarise,
navkit.sim.scenario.obstacle_free_time_s, navkit.experiments.sweep.run's sweep.json, aggregate and tables),
against hand-derived figures.

Unless stated otherwise: control period dt = 0.1 s; robot radius 0.1 m, v_max 1.5 m/s,
linear acceleration 1.5 m/s^2, omega_max 1 rad/s, angular acceleration 3 rad/s^2 (the
RobotSpec defaults); obstacle radius 0.15 m, so robot and obstacle touch at a centre
distance of 0.25 m; arena 20 m x 10 m; robot at (2, 5) facing +x, goal (12, 5), tolerance
0.2 m.

FROZEN robots have linear and angular accelerations of 1e-6 (m/s^2, rad/s^2): on tick k they
command at most k * 1e-7 m/s, so for them a contact is an obstacle walking into a robot at
rest. BLIND (tests/blind.py): no constraints, heading and speed costs only:
with the goal straight ahead it drives straight flat out, whatever is in the way.
"""

from __future__ import annotations

import csv
import json
import math

import pytest
from blind import BLIND

from navkit.experiments.compare import compare, local_planner_for, trial_table, write_comparison
from navkit.experiments.records import CONTACT_FIELDS, EPISODE_FIELDS, contact_csv_columns
from navkit.experiments.statistics import clopper_pearson, summarise, wilson_interval
from navkit.experiments.sweep.report import (
    aggregate,
    flat_row,
    read_parquet_rows,
    summary_markdown,
    table_columns,
    write_tables,
)
from navkit.experiments.sweep.run import sweep_document
from navkit.experiments.sweep.spec import sweep_spec_from_table
from navkit.experiments.sweep.tasks import episode_row, episode_tasks
from navkit.sim.contact import FAULT_CLOSING_ABOVE_M_S, FAULTS, STATIONARY_BELOW_M_S, contact_fault
from navkit.sim.episode import run_episode
from navkit.sim.scenario import load_scenario, obstacle_free_time_s, scenario_from_table

# z = 1.959963984540054, the normal distribution's 97.5th percentile; z^2 = 3.841459.
Z = 1.959963984540054
# Student's t quantile from a printed table (two-sided 95 %): t(0.975, 1).
T_975_1 = 12.7062

ROAD = """\
time_limit_s = {limit}
goal_tolerance_m = 0.2
seed = 3
{extra_top}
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


def road(limit=10.0, x0=2.0, goal=12.0, frozen=False, obstacle="", extra_top=""):
    return ROAD.format(limit=limit, x0=x0, goal=goal, limits=FROZEN if frozen else "", extra_top=extra_top) + obstacle


def walker(position, velocity):
    return (
        f"\n[[obstacles]]\npositions = [{list(position)}]\nradius_m = 0.15\n"
        f'motion = {{ name = "constant_velocity", velocity_m_s = {list(velocity)} }}\n'
    )


# The obstacle walks from (5, 5) at 1 m/s straight at the frozen robot: contact at t = 2.75 s,
# the robot at rest (< 1e-5 m/s): rammed at rest.
RAMMED = road(frozen=True, obstacle=walker((5.0, 5.0), (-1.0, 0.0)))
# BLIND flat out into a still obstacle at (6, 5): contact at 2.95 s at 1.5 m/s, closing at
# 1.5 m/s: the robot's fault.
DRIVES_IN = road(obstacle=walker((6.0, 5.0), (0.0, 0.0)))
# BLIND flat out from x = 5, an obstacle from behind at 3 m/s: contact at 1.55 s, the robot at
# 1.5 m/s driving away from it (closing -1.5 m/s): moving, but not into it.
FROM_BEHIND = road(x0=5.0, goal=15.0, obstacle=walker((1.75, 5.0), (3.0, 0.0)))


@pytest.fixture
def files(tmp_path):
    def write(name, text):
        path = tmp_path / name
        path.write_text(text)
        return path

    write("blind.toml", BLIND)
    write.dir = tmp_path
    return write


def episode(files, registry, scenario_text):
    scenario = load_scenario(files("scenario.toml", scenario_text), registry)
    return run_episode(
        scenario, local_planner_for(str(files.dir / "blind.toml"), scenario, registry), registry, seed=0
    ).metrics


# --- the fault rule -------------------------------------------------------------------------------


def test_the_thresholds_are_the_documented_ones():
    assert (STATIONARY_BELOW_M_S, FAULT_CLOSING_ABOVE_M_S) == (0.05, 0.1)
    assert set(FAULTS) == {"at_rest", "at_fault", "not_closing"}


@pytest.mark.parametrize(
    ("speed", "closing", "fault"),
    [
        (0.9, 0.9, "at_fault"),  # moving, and into it
        (0.04, 0.9, "at_rest"),  # 0.04 < 0.05: standing, whatever the closing speed
        (-0.04, -0.04, "at_rest"),  # |v|: reversing slowly is standing too
        (0.05, 0.9, "at_fault"),  # 0.05 is not below 0.05: moving
        (1.0, -0.5, "not_closing"),  # moving away from it: hit from behind
        (1.0, 0.0, "not_closing"),  # moving across it: hit side-on
        (1.0, 0.1, "not_closing"),  # exactly 0.1 m/s of closing is not above 0.1: not at fault
        (1.0, 0.100001, "at_fault"),  # just above
        (-1.0, 0.5, "at_fault"),  # reversing into it
    ],
)
def test_contact_fault_follows_the_documented_rule(speed, closing, fault):
    assert contact_fault(speed, closing) == fault


# --- contacts in crafted scenarios ----------------------------------------------------------------


def test_a_robot_rammed_at_rest_has_one_collision_at_rest(files, registry):
    m = episode(files, registry, RAMMED)
    c = m["contacts"][0]
    assert set(c) == set(CONTACT_FIELDS)
    # Derivation at RAMMED: the obstacle walks into the frozen robot at 2.75 s.
    assert c["time_s"] == pytest.approx(2.75, abs=1e-4) and abs(c["robot_speed_m_s"]) < 1e-5
    assert c["fault"] == "at_rest"
    assert (m["collisions"], m["collisions_at_rest"], m["collisions_at_fault"]) == (1, 1, 0)


def test_a_robot_driving_into_a_still_obstacle_has_one_collision_at_fault(files, registry):
    m = episode(files, registry, DRIVES_IN)
    c = m["contacts"][0]
    # Derivation at DRIVES_IN: 2.95 s, at 1.5 m/s straight into it.
    assert c["time_s"] == pytest.approx(2.95, abs=1e-9)
    assert (c["robot_speed_m_s"], c["robot_closing_m_s"]) == (
        pytest.approx(1.5, abs=1e-9),
        pytest.approx(1.5, abs=1e-9),
    )
    assert c["fault"] == "at_fault"
    assert (m["collisions"], m["collisions_at_fault"], m["collisions_at_rest"]) == (1, 1, 0)


def test_a_robot_hit_from_behind_while_moving_is_neither_at_fault_nor_at_rest(files, registry):
    m = episode(files, registry, FROM_BEHIND)
    c = m["contacts"][0]
    # Derivation at FROM_BEHIND: at 1.5 m/s, closing at -1.5 m/s.
    assert c["robot_closing_m_s"] == pytest.approx(-1.5, abs=1e-9)
    assert c["fault"] == "not_closing"
    assert (m["collisions"], m["collisions_at_fault"], m["collisions_at_rest"]) == (1, 0, 0)


def test_driving_into_a_wall_is_at_fault(files, registry):
    # BLIND into the face x = 5 of a box at 1.5 m/s (tests/test_diagnosis.py, WALL).
    m = episode(files, registry, road() + "\n[[static]]\nbox = [5.0, 3.0, 6.0, 7.0]\n")
    assert m["contacts"][0]["obstacle_id"] is None and m["contacts"][0]["fault"] == "at_fault"
    assert m["collisions_at_fault"] == 1


def test_the_episode_fields_follow_collisions():
    at = EPISODE_FIELDS.index("collisions")
    assert EPISODE_FIELDS[at : at + 3] == ("collisions", "collisions_at_fault", "collisions_at_rest")
    assert CONTACT_FIELDS[-1] == "fault" and contact_csv_columns()[-1] == "contact_fault"


# --- Wilson's interval ----------------------------------------------------------------------------


def test_wilson_interval_of_3_in_300_is_the_formula():
    # p = 0.01, z^2 / n = 3.841459 / 300 = 0.0128049; centre (0.01 + 0.0064024) / 1.0128049
    # = 0.0161951; half z sqrt(0.01 * 0.99 / 300 + 3.841459 / 360000) / 1.0128049
    # = 1.959964 * sqrt(3.3e-5 + 1.067072e-5) / 1.0128049 = 0.0127884: [0.003407, 0.028983].
    p, n = 3 / 300, 300
    centre = (p + Z**2 / (2 * n)) / (1 + Z**2 / n)
    half = Z * math.sqrt(p * (1 - p) / n + Z**2 / (4 * n**2)) / (1 + Z**2 / n)
    assert wilson_interval(3, 300) == [round(centre - half, 6), round(centre + half, 6)]
    assert wilson_interval(3, 300) == pytest.approx([0.003407, 0.028983], abs=1e-6)


def test_wilson_interval_at_the_ends():
    # k = 0: centre and half width are both (z^2 / 2n) / (1 + z^2 / n): the interval starts at
    # 0. k = n = 1: low = 1 / (1 + z^2) = 1 / 4.841459 = 0.206549, high 1.
    assert wilson_interval(0, 10)[0] == 0.0 and math.copysign(1.0, wilson_interval(0, 10)[0]) == 1.0  # never -0.0
    assert wilson_interval(1, 1) == pytest.approx([0.206549, 1.0], abs=1e-6)
    with pytest.raises(ValueError):
        wilson_interval(1, 0)


# --- summaries --------------------------------------------------------------------------------------


def _contact(fault):
    return {
        "time_s": 1.0,
        "obstacle_id": 0,
        "robot_speed_m_s": 1.0,
        "braking": False,
        "fallback": "",
        "ticks_without_admissible": 0,
        "robot_closing_m_s": 1.0,
        "obstacle_closing_m_s": 0.0,
        "closed_by": "robot",
        "bearing_rad": 0.0,
        "since_heading_change_s": None,
        "fault": fault,
    }


def _ep(outcome, contacts=(), arrival=None):
    return {
        "outcome": outcome,
        "arrival_time_s": arrival,
        "min_clearance_m": 0.1,
        "time_no_admissible_s": 0.0,
        "time_stationary_s": 0.0,
        "time_stationary_admissible_s": 0.0,
        "contacts": list(contacts),
    }


# Five trials: two at-fault contacts in one (it ran on to the goal: stop_on_collision off), one
# collision at fault, one at rest, one not closing; successes at 10 and 12 s (and 14 s).
FIVE = [
    _ep("goal", [_contact("at_fault"), _contact("at_fault")], 10.0),
    _ep("collision", [_contact("at_fault")]),
    _ep("collision", [_contact("at_rest")]),
    _ep("collision", [_contact("not_closing")]),
    _ep("goal", [], 14.0),
]


def test_summary_counts_the_trials_with_a_contact_of_each_class():
    s = summarise(FIVE)
    # Trials 1 and 2 have an at-fault contact (trial 1 twice: one trial), trial 3 one at rest.
    assert (s["collisions_at_fault"], s["collisions_at_rest"], s["collisions"]) == (2, 1, 3)
    assert (s["at_fault_rate"], s["at_rest_rate"]) == (pytest.approx(0.4), pytest.approx(0.2))
    assert s["ci95_at_fault_rate_wilson"] == wilson_interval(2, 5) and s["ci95_at_rest_rate_wilson"] == wilson_interval(
        1, 5
    )
    assert s["ci95_collision_rate_wilson"] == wilson_interval(3, 5)
    assert s["ci95_collision_rate"] == clopper_pearson(3, 5)  # unchanged, for compatibility


def test_summary_arrival_over_t_star_is_over_the_successes():
    s = summarise(FIVE, t_star_s=8.0)
    # 10 / 8 = 1.25 and 14 / 8 = 1.75: mean 1.5. Two successes are too few for an interval
    # (a t interval on them was 1.5 -+ 3.18, below 0).
    assert (s["t_star_s"], s["mean_arrival_over_t_star"]) == (8.0, 1.5)
    assert s["ci95_arrival_over_t_star"] is None
    # Ten successes, five at 10 s and five at 14 s over T* = 8 s: a resample's mean is
    # 1.25 + 0.05 K, K ~ Binomial(10, 1/2), whose 2.5th and 97.5th percentiles are K = 2
    # and 8 (P(K <= 1) = 1.1 %, P(K <= 2) = 5.5 %): [1.35, 1.65].
    ten = [_ep("goal", [], 10.0)] * 5 + [_ep("goal", [], 14.0)] * 5
    assert summarise(ten, t_star_s=8.0)["ci95_arrival_over_t_star"] == pytest.approx([1.35, 1.65], abs=1e-9)


def test_summary_without_t_star_or_successes_has_no_ratio():
    s = summarise(FIVE)
    assert (s["t_star_s"], s["mean_arrival_over_t_star"], s["ci95_arrival_over_t_star"]) == (None, None, None)
    s = summarise([_ep("collision", [_contact("at_rest")]), _ep("timeout")], t_star_s=8.0)
    assert (s["t_star_s"], s["mean_arrival_over_t_star"], s["ci95_arrival_over_t_star"]) == (8.0, None, None)


# --- T* -----------------------------------------------------------------------------------------------


def _scenario(registry, heading_rad=0.0, goal=(12.0, 5.0), static=None, **robot):
    table = {
        "time_limit_s": 20.0,
        "goal_tolerance_m": 0.2,
        "arena": {"x": [0.0, 20.0], "y": [0.0, 20.0]},
        "robot": {
            "start": [2.0, 5.0],
            "goal": list(goal),
            **({} if heading_rad is None else {"heading_rad": heading_rad}),
            **robot,
        },
    }
    if static is not None:
        table["static"] = [{"box": static}]
    return scenario_from_table(table, registry, source="t_star")


# Straight 10 m to the goal, 0.2 m tolerance: 9.8 m; 1 s (and 0.75 m) to reach 1.5 m/s, then
# 9.05 m at 1.5 m/s: 1 + 9.05 / 1.5 = 7.033333 s.
DRIVE_10_M_S = 1.0 + 9.05 / 1.5


def test_t_star_of_case_ii(registry):
    # Case II: start (2, 2) facing the goal (18, 18), 16 sqrt(2) = sqrt(512) = 22.627417 m away,
    # tolerance 0.2 m, 1.5 m/s, 1.5 m/s^2: 1 s and 0.75 m to full speed, then
    # (22.627417 - 0.2 - 0.75) / 1.5 = 14.451611 s: T* = 15.451611 s.
    assert obstacle_free_time_s(load_scenario("case_ii", registry)) == pytest.approx(15.4516, abs=1e-4)


def test_t_star_facing_the_goal_is_the_drive_alone(registry):
    assert obstacle_free_time_s(_scenario(registry)) == pytest.approx(DRIVE_10_M_S, abs=1e-9)


def test_t_star_facing_away_by_a_right_angle_turns_first(registry):
    # Heading +y, goal along +x: a turn of pi/2 at omega_max 1 rad/s, 3 rad/s^2. Full turn rate
    # after 1/3 s, over 1 * (1/3) / 2 = 1/6 rad; braking takes as long and as far: 1/3 rad in
    # all, less than pi/2, so it cruises (pi/2 - 1/3) rad at 1 rad/s = 1.237463 s. Turn:
    # 1/3 + 1.237463 + 1/3 = pi/2 + 1/3 = 1.904130 s; then the drive, 7.033333 s: 8.937463 s.
    assert obstacle_free_time_s(_scenario(registry, heading_rad=math.pi / 2)) == pytest.approx(8.937463, abs=1e-6)


def test_t_star_of_a_short_turn_never_reaches_the_turn_rate_limit(registry):
    # 0.12 rad < 1/3 rad: accelerate for half of it, 0.06 = 3 t^2 / 2, t = 0.2 s, and brake as
    # long: 0.4 s; then the drive: 7.433333 s. Either side, and a whole turn more, alike.
    for heading in (0.12, -0.12, 2 * math.pi + 0.12):
        assert obstacle_free_time_s(_scenario(registry, heading_rad=heading)) == pytest.approx(
            0.4 + DRIVE_10_M_S, abs=1e-9
        )


def test_t_star_facing_straight_away_turns_half_a_circle(registry):
    # pi rad: pi / 1 + 1 / 3 = 3.474926 s, then the drive.
    assert obstacle_free_time_s(_scenario(registry, heading_rad=math.pi)) == pytest.approx(
        3.474926 + DRIVE_10_M_S, abs=1e-6
    )


def test_t_star_without_a_heading_starts_facing_plus_x(registry):
    # A file without heading_rad starts at heading 0: the goal straight up, (2, 15), is a
    # pi/2 turn away (1.904130 s), then 10 m as above.
    assert _scenario(registry, heading_rad=None).robot.heading_rad == 0.0
    assert obstacle_free_time_s(_scenario(registry, heading_rad=None, goal=(2.0, 15.0))) == pytest.approx(
        1.904130 + DRIVE_10_M_S, abs=1e-6
    )


def test_t_star_of_a_short_drive_never_reaches_full_speed(registry):
    # 0.7 m to the goal, 0.5 m beyond the tolerance, short of the 0.75 m to full speed:
    # 0.5 = 1.5 t^2 / 2, t = sqrt(2 / 3) = 0.816497 s.
    assert obstacle_free_time_s(_scenario(registry, goal=(2.7, 5.0))) == pytest.approx(0.816497, abs=1e-6)


def test_t_star_follows_the_limits(registry):
    # v_max 1 m/s: 2/3 s and 1/3 m to full speed, then 9.8 - 1/3 = 9.466667 m at 1 m/s: 10.133333 s.
    assert obstacle_free_time_s(_scenario(registry, v_max=1.0)) == pytest.approx(10.133333, abs=1e-6)


def test_t_star_ignores_static_geometry_on_the_straight_line(registry):
    # A box across the line: T* is still the straight line's.
    assert obstacle_free_time_s(_scenario(registry, static=[5.0, 3.0, 6.0, 7.0])) == pytest.approx(
        DRIVE_10_M_S, abs=1e-9
    )


# --- a comparison's files and table -----------------------------------------------------------------


def test_compare_reports_the_rammed_robot_at_rest_in_every_output(files, tmp_path):
    comparison = compare(
        str(files("rammed.toml", RAMMED)), [str(files.dir / "blind.toml")], trials=1, load_external=False
    )
    results = comparison.results
    s = results["planners"]["blind"]["summary"]
    assert (s["collisions"], s["collisions_at_rest"], s["collisions_at_fault"]) == (1, 1, 0)
    # 1 of 1: Wilson [1 / (1 + z^2), 1] = [0.206549, 1]; none of 1: [0, z^2 / (1 + z^2)] = [0, 0.793451].
    assert s["ci95_at_rest_rate_wilson"] == pytest.approx([0.206549, 1.0], abs=1e-6)
    assert s["ci95_at_fault_rate_wilson"] == pytest.approx([0.0, 0.793451], abs=1e-6)
    # The frozen robot's 1e-6 m/s^2 never reaches 1.5 m/s within 9.8 m: 9.8 = 1e-6 t^2 / 2,
    # t = sqrt(1.96e7) = 4427.188724 s.
    assert results["t_star_s"] == s["t_star_s"] == pytest.approx(4427.188724, abs=1e-6)
    assert s["mean_arrival_over_t_star"] is None  # no success
    out = tmp_path / "out"
    write_comparison(comparison, out)
    with open(out / "trials.csv", newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert (row["collisions_at_rest"], row["collisions_at_fault"], row["contact_fault"]) == ("1", "0", "at_rest")
    assert (
        json.loads((out / "results.json").read_text())["planners"]["blind"]["episodes"][0]["contacts"][0]["fault"]
        == "at_rest"
    )
    rows = {line[:13].strip(): line[13:].split() for line in trial_table(comparison).splitlines()}
    assert (rows["at rest"], rows["at fault"]) == (["1/1"], ["0/1"])


def test_the_trial_table_gives_arrival_over_t_star_and_t_star(files):
    # On a clear road conventional reaches the goal flat out (tests/test_simulation.py, by 7.2 s);
    # T* = 7.033333 s (DRIVE_10_M_S).
    comparison = compare(str(files("clear.toml", road())), ["conventional"], trials=1, load_external=False)
    arrival = comparison.results["planners"]["conventional"]["episodes"][0]["arrival_time_s"]
    assert comparison.results["t_star_s"] == pytest.approx(DRIVE_10_M_S, abs=1e-6)
    lines = trial_table(comparison).splitlines()
    ratio = next(line for line in lines if line.startswith("mean arrival / T*")).split()[-1]
    assert ratio == f"{arrival / DRIVE_10_M_S:.3f}"
    # At most half a tick sooner than T* (the simulator's commands lead the continuous profile by v dt / 2).
    assert arrival >= DRIVE_10_M_S - 0.05 - 1e-9
    assert "T* = 7.03 s: the obstacle-free time (navkit.sim.scenario.obstacle_free_time_s)" in lines


# --- sweeps -----------------------------------------------------------------------------------------


def _sweep(files, registry):
    """sweep.json of a one-at-a-time sweep on the clear road, v_max 1.5 (the base) and 1.0 m/s,
    two trials, and rows made without running them: trial t arrives at (1 + t / 10) T*, and
    trial 1 at the base point has a contact at fault."""
    table = {
        "scenario": str(files("clear.toml", road())),
        "planners": [str(files.dir / "blind.toml")],
        "trials": {"seed": 1, "count": 2},
        "axes": {"robot.v_max": [1.0]},
    }
    spec = sweep_spec_from_table(table, registry)
    resolved = list(spec.resolved)
    document = sweep_document(spec, resolved)
    rows = []
    hand_t_star = [DRIVE_10_M_S, 10.133333333333333]  # test_t_star_follows_the_limits
    for task in episode_tasks(spec, resolved, load_external=False):
        contacts = [_contact("at_fault")] if task["point"] == 0 and task["trial"] == 1 else []
        metrics = {key: 0 for key in EPISODE_FIELDS} | {
            "outcome": "goal",
            "arrival_time_s": hand_t_star[task["point"]] * (1 + task["trial"] / 10),
            "min_clearance_m": 0.4,
            "collisions_at_fault": len(contacts),
            "contacts": contacts,
        }
        point = resolved[task["point"]]
        rows.append(
            episode_row(
                task,
                point.point,
                point.axis_values[task["planner"]],
                {"motion_sha256": "0" * 64, "error": "", **metrics},
            )
        )
    return document, rows


def test_sweep_json_holds_each_points_t_star(files, registry):
    document, _ = _sweep(files, registry)
    # v_max 1.5 m/s: 7.033333 s; 1.0 m/s: 10.133333 s (test_t_star_follows_the_limits).
    assert document["t_star_s"] == pytest.approx([7.033333, 10.133333], abs=1e-6)


def test_aggregate_scores_each_point_against_its_own_t_star(files, registry):
    document, rows = _sweep(files, registry)
    base, slower = aggregate(document, rows)
    # Ratios 1.1 and 1.2 at both points: mean 1.15; two trials, too few for an interval.
    for group, t_star in ((base, 7.033333), (slower, 10.133333)):
        assert group["t_star_s"] == pytest.approx(t_star, abs=1e-6)
        assert group["mean_arrival_over_t_star"] == pytest.approx(1.15, abs=1e-6)
        assert group["ci95_arrival_over_t_star"] is None
    assert (base["collisions_at_fault"], base["at_fault_rate"], base["collisions_at_rest"]) == (1, 0.5, 0)
    assert base["ci95_at_fault_rate_wilson"] == wilson_interval(1, 2) and slower["collisions_at_fault"] == 0


def test_aggregate_of_a_sweep_json_without_t_star_has_no_ratio(files, registry):
    document, rows = _sweep(files, registry)
    del document["t_star_s"]  # a folder written before sweeps stored T*
    group = aggregate(document, rows)[0]
    assert (group["t_star_s"], group["mean_arrival_over_t_star"]) == (None, None)


def test_aggregate_classes_a_contact_saved_without_its_fault_by_its_recorded_speeds(files, registry):
    document, rows = _sweep(files, registry)
    expected = aggregate(document, rows)
    for row in rows:
        for contact in row["contacts"]:
            del contact["fault"]  # as episodes.jsonl of an older navkit holds it
    assert aggregate(document, rows) == expected


def test_summary_markdown_has_columns_for_fault_and_arrival_over_t_star(files, registry):
    document, rows = _sweep(files, registry)
    text = summary_markdown(document, aggregate(document, rows), "complete", len(rows))
    table = [line for line in text.splitlines() if line.startswith("| ")]
    header = [cell.strip() for cell in table[0].strip("|").split("|")]
    assert header[:6] == ["planner", "axis", "value", "episodes", "errors", "collisions"]
    assert header[6:8] == ["at fault", "at rest"] and "arrival / T* (95% CI)" in header
    base = dict(zip(header, (cell.strip() for cell in table[2].strip("|").split("|")), strict=True))
    assert (base["collisions"], base["at fault"], base["at rest"]) == ("0/2", "1/2", "0/2")
    assert base["arrival / T* (95% CI)"] == "1.150 n < 10"  # two trials: no interval


def test_the_sweep_tables_carry_the_fault_columns(files, registry, tmp_path):
    document, rows = _sweep(files, registry)
    columns = table_columns([])
    assert {"collisions_at_fault", "collisions_at_rest", "contact_fault"} <= set(columns)
    flat = flat_row(rows[0], ["robot.v_max"])
    assert (flat["collisions_at_fault"], flat["contact_fault"]) == (1, "at_fault")
    out = tmp_path / "tables"
    out.mkdir()
    write_tables(out, rows, ["robot.v_max"])
    with open(out / "episodes.csv", newline="") as fh:
        first = next(csv.DictReader(fh))
    assert (first["collisions_at_fault"], first["contact_fault"]) == ("1", "at_fault")
    parquet = read_parquet_rows(out / "episodes.parquet")
    assert [(r["collisions_at_fault"], r["contact_fault"]) for r in parquet] == [
        (1, "at_fault"),
        (0, None),
        (0, None),
        (0, None),
    ]


def test_an_error_row_has_null_fault_counts(files, registry):
    table = {
        "scenario": str(files("clear.toml", road())),
        "planners": [str(files.dir / "blind.toml")],
        "trials": {"seed": 1, "count": 1},
        "axes": {"robot.v_max": [1.0]},
    }
    spec = sweep_spec_from_table(table, registry)
    task = episode_tasks(spec, spec.resolved, load_external=False)[0]
    point = spec.resolved[0]
    row = episode_row(task, point.point, point.axis_values[task["planner"]], {"motion_sha256": "", "error": "boom"})
    assert (row["collisions_at_fault"], row["collisions_at_rest"], row["contacts"]) == (None, None, [])
