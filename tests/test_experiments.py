"""Paired comparisons (navkit.experiments.compare): summary statistics against hand-computed figures,
seeded reproducible trials, the files a comparison writes, and the `run` and `compare`
commands.

The small scenario SMALL: a 10 m square crossed corner to corner (11.3 m), three obstacles
turning at random, a 12 s limit, base seed 7; three paired trials of `conventional` and
`enhanced`.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navkit.cli.main import main
from navkit.experiments.compare import compare, local_planner_for, trial_table, write_comparison
from navkit.experiments.statistics import bootstrap_interval, pair, summarise
from navkit.sim.episode import run_episode
from navkit.sim.scenario import load_scenario

# Student's t quantiles from a printed table (two-sided 95 %): t(0.975, 1) and t(0.975, 4).

SMALL = """\
name = "small"
seed = 7
time_limit_s = 12.0

[arena]
x = [0.0, 10.0]
y = [0.0, 10.0]

[robot]
start = [1.0, 1.0]
heading_rad = 0.7853981633974483
goal = [9.0, 9.0]

[[obstacles]]
count = 3
radius_m = 0.15
spawn = { x = [3.0, 7.0], y = [3.0, 7.0] }
motion = { name = "random_heading", speed_m_s = 1.05, heading_period_s = 0.5 }
"""
PLANNERS = ["conventional", "enhanced"]
EPISODE_KEYS = {"trial", "seed", "outcome", "arrival_time_s", "path_length_m", "min_clearance_m", "collisions"}
SUMMARY_KEYS = {"success_rate", "collision_rate", "timeout_rate", "mean_arrival_time_s", "ci95_arrival_time_s"}


def _episode(outcome, arrival=None, clearance=0.5):
    return {
        "outcome": outcome,
        "arrival_time_s": arrival,
        "min_clearance_m": clearance,
        "time_no_admissible_s": 0.0,
        "time_stationary_s": 0.0,
        "time_stationary_admissible_s": 0.0,
        "contacts": [],
    }


# --- summary statistics -----------------------------------------------------------------------

# Five successes at 10, 12, 14, 16, 18 s, one collision, one timeout.
SEVEN = [
    _episode("goal", t, c) for t, c in zip((10.0, 12.0, 14.0, 16.0, 18.0), (0.5, 0.4, 0.3, 0.2, 0.1), strict=True)
] + [
    _episode("collision", None, -0.05),
    _episode("timeout", None, 0.6),
]


def test_summary_rates_are_outcome_counts_over_trials():
    s = summarise(SEVEN)
    # 5, 1 and 1 of 7.
    assert (s["success_rate"], s["collision_rate"], s["timeout_rate"]) == pytest.approx((5 / 7, 1 / 7, 1 / 7), abs=1e-6)


def test_summary_mean_arrival_is_over_the_successes_only():
    # (10 + 12 + 14 + 16 + 18) / 5; the collision and the timeout have no arrival time.
    assert summarise(SEVEN)["mean_arrival_time_s"] == pytest.approx(14.0, abs=1e-9)


def test_the_arrival_interval_is_a_percentile_bootstrap_of_the_mean():
    # Ten successes, five at 10 s and five at 30 s. A resample's mean is 10 + 2 K, K the
    # number of 30 s draws of ten, K ~ Binomial(10, 1/2): P(K <= 1) = 11/1024 = 1.1 % and
    # P(K <= 2) = 56/1024 = 5.5 %, so the 2.5th percentile is K = 2, 14 s; by symmetry the
    # 97.5th is K = 8, 26 s. (A t interval: 20 +- 2.262 x 10.54 / sqrt(10) = [12.5, 27.5].)
    ten = [_episode("goal", 10.0)] * 5 + [_episode("goal", 30.0)] * 5
    assert summarise(ten)["ci95_arrival_time_s"] == [14.0, 26.0]
    # The same values, the same interval: the bootstrap's draws are seeded.
    assert summarise(ten)["ci95_arrival_time_s"] == summarise(list(reversed(ten)))["ci95_arrival_time_s"]


def test_fewer_than_ten_successes_give_no_arrival_interval():
    # Of SEVEN's five successes a percentile bootstrap would be about their range; where a
    # t interval at n = 2 reaches 12.7 standard errors either side, below 0 s.
    assert summarise(SEVEN)["mean_arrival_time_s"] == pytest.approx(14.0)
    assert summarise(SEVEN)["ci95_arrival_time_s"] is None


def test_summary_mean_clearance_is_over_every_trial():
    # (0.5 + 0.4 + 0.3 + 0.2 + 0.1 - 0.05 + 0.6) / 7 = 2.05 / 7.
    assert summarise(SEVEN)["mean_min_clearance_m"] == pytest.approx(2.05 / 7, abs=1e-6)


def test_summary_without_successes_has_no_mean_or_interval():
    s = summarise([_episode("collision"), _episode("timeout")])
    assert (s["success_rate"], s["mean_arrival_time_s"], s["ci95_arrival_time_s"]) == (0.0, None, None)


def test_summary_with_one_success_has_a_mean_but_no_interval():
    # One success: a mean, no interval.
    s = summarise([_episode("goal", 9.0), _episode("collision")])
    assert (s["mean_arrival_time_s"], s["ci95_arrival_time_s"]) == (9.0, None)


def test_summary_of_episodes_without_any_clearance_has_no_mean_clearance():
    # No obstacle and no wall: no episode measures a clearance (min_clearance_m is null),
    # so there is nothing to average, as for the arrival time without successes.
    s = summarise([_episode("goal", 7.0, None), _episode("goal", 7.0, None)])
    assert s["mean_min_clearance_m"] is None


# Trials 1 and 2 both succeed: ratios 5 / 10 = 0.5 and 30 / 20 = 1.5. Trial 3: only the first
# collides; trial 5: only the second.
FIRST = [
    _episode("goal", 10.0),
    _episode("goal", 20.0),
    _episode("collision"),
    _episode("goal", 40.0),
    _episode("timeout"),
]
SECOND = [
    _episode("goal", 5.0),
    _episode("goal", 30.0),
    _episode("goal", 12.0),
    _episode("timeout"),
    _episode("collision"),
]


def test_pair_counts_the_trials_both_finished():
    assert pair(FIRST, SECOND)["both_succeeded"] == 2


def test_pair_means_arrival_over_the_trials_both_finished():
    # First (10 + 20) / 2, second (5 + 30) / 2: trial 4's 40 s and trial 3's 12 s do not count.
    assert pair(FIRST, SECOND)["mean_arrival_time_s"] == pytest.approx([15.0, 17.5], abs=1e-9)


def test_pair_ratio_is_the_geometric_mean_of_per_trial_ratios_second_over_first():
    # sqrt(0.5 x 1.5) = sqrt(0.75), not the mean of the ratios (1.0) nor 17.5 / 15.
    assert pair(FIRST, SECOND)["arrival_time_ratio"] == pytest.approx(math.sqrt(0.75), abs=1e-6)


def test_a_geometric_mean_ratio_treats_twice_as_fast_and_twice_as_slow_alike():
    first = [_episode("goal", 10.0), _episode("goal", 10.0)]
    second = [_episode("goal", 20.0), _episode("goal", 5.0)]  # ratios 2 and 1/2
    assert pair(first, second)["arrival_time_ratio"] == pytest.approx(1.0, abs=1e-9)  # a mean of ratios: 1.25


def test_pair_ratio_interval_is_a_percentile_bootstrap_of_the_geometric_mean():
    # Two ratios: too few for an interval (a t interval on them reached 1 -+ 6.35).
    assert pair(FIRST, SECOND)["ci95_arrival_time_ratio"] is None
    # Ten trials, ratios 2 on five and 1/2 on five: a resample's geometric mean is
    # 2^((K - (10 - K)) / 10) = 2^(K / 5 - 1), K ~ Binomial(10, 1/2) as in the arrival
    # test above, so the interval is 2^(2/5 - 1) to 2^(8/5 - 1), [0.659754, 1.515717].
    first = [_episode("goal", 10.0)] * 10
    second = [_episode("goal", 20.0)] * 5 + [_episode("goal", 5.0)] * 5
    assert pair(first, second)["ci95_arrival_time_ratio"] == pytest.approx([2**-0.6, 2**0.6], abs=1e-6)


def test_pair_counts_collisions_of_one_planner_only():
    p = pair(FIRST, SECOND)
    assert (p["only_first_collided"], p["only_second_collided"]) == (1, 1)


def test_pair_without_a_trial_both_finished_has_no_ratio():
    p = pair([_episode("collision")], [_episode("goal", 3.0)])
    assert (p["both_succeeded"], p["arrival_time_ratio"], p["mean_arrival_time_s"]) == (0, None, None)


# --- compare() on a small scenario ---------------------------------------------------------------


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("small") / "small.toml"
    path.write_text(SMALL)
    return path


@pytest.fixture(scope="module")
def comparison(small):
    return compare(str(small), PLANNERS, trials=3, load_external=False)


def test_compare_gives_every_planner_one_episode_per_trial(comparison):
    planners = comparison.results["planners"]
    assert list(planners) == PLANNERS and all(len(planners[p]["episodes"]) == 3 for p in PLANNERS)


def test_compare_episodes_have_the_documented_fields(comparison):
    for p in PLANNERS:
        for e in comparison.results["planners"][p]["episodes"]:
            assert EPISODE_KEYS <= set(e)


def test_compare_trials_use_the_base_seed_then_one_more_each(comparison):
    # The scenario's seed is 7: trials 1, 2, 3 have seeds 7, 8, 9.
    for p in PLANNERS:
        assert [(e["trial"], e["seed"]) for e in comparison.results["planners"][p]["episodes"]] == [
            (1, 7),
            (2, 8),
            (3, 9),
        ]


def test_compare_takes_a_base_seed_in_place_of_the_scenarios(small):
    results = compare(str(small), ["enhanced"], trials=2, seed=100, load_external=False).results
    assert results["seed"] == 100 and [e["seed"] for e in results["planners"]["enhanced"]["episodes"]] == [100, 101]


def test_a_compared_trial_replays_alone_with_its_seed(small, comparison, registry):
    # Trial 2 (seed 8) run on its own gives the same metrics as inside the comparison.
    scenario = load_scenario(small, registry)
    alone = run_episode(scenario, local_planner_for("enhanced", scenario, registry), registry, seed=8).metrics
    inside = comparison.results["planners"]["enhanced"]["episodes"][1]
    assert {k: inside[k] for k in alone} == alone


def test_compare_results_carry_the_scenarios_t_star(comparison):
    # SMALL: (1, 1) facing (9, 9), sqrt(128) = 11.313708 m, tolerance 0.2 m, 1.5 m/s, 1.5 m/s^2:
    # 1 s and 0.75 m to full speed, then (11.313708 - 0.95) / 1.5 = 6.909139 s: T* = 7.909139 s.
    assert comparison.results["t_star_s"] == pytest.approx(7.909139, abs=1e-6)
    for p in PLANNERS:
        summary = comparison.results["planners"][p]["summary"]
        goals = [e["arrival_time_s"] for e in comparison.results["planners"][p]["episodes"] if e["outcome"] == "goal"]
        assert summary["t_star_s"] == pytest.approx(7.909139, abs=1e-6)
        expected = pytest.approx(sum(goals) / len(goals) / 7.909139, abs=1e-5) if goals else None
        assert summary["mean_arrival_over_t_star"] == expected


def test_compare_summary_counts_its_own_episodes(comparison):
    for p in PLANNERS:
        episodes = comparison.results["planners"][p]["episodes"]
        summary = comparison.results["planners"][p]["summary"]
        goals = [e["arrival_time_s"] for e in episodes if e["outcome"] == "goal"]
        assert SUMMARY_KEYS <= set(summary)
        assert summary["success_rate"] == pytest.approx(len(goals) / 3, abs=1e-6)
        assert summary["mean_arrival_time_s"] == (pytest.approx(sum(goals) / len(goals), abs=1e-6) if goals else None)


def test_compare_pairs_the_planners_on_the_trials_both_finished(comparison):
    a, b = (comparison.results["planners"][p]["episodes"] for p in PLANNERS)
    both = [
        (x["arrival_time_s"], y["arrival_time_s"])
        for x, y in zip(a, b, strict=True)
        if x["outcome"] == y["outcome"] == "goal"
    ]
    paired = comparison.results["paired"]["conventional/enhanced"]
    assert paired["both_succeeded"] == len(both)
    assert paired["arrival_time_ratio"] == (
        pytest.approx(math.exp(np.mean([math.log(y / x) for x, y in both])), abs=1e-6) if both else None
    )


def test_compare_results_do_not_depend_on_the_number_of_workers(small, comparison):
    parallel = compare(str(small), PLANNERS, trials=3, jobs=2, load_external=False)
    assert json.dumps(parallel.results) == json.dumps(comparison.results)


def test_compare_results_are_identical_when_run_again(small, comparison):
    again = compare(str(small), PLANNERS, trials=3, load_external=False)
    assert json.dumps(again.results) == json.dumps(comparison.results)


def test_the_trial_table_has_one_row_per_trial(comparison):
    lines = trial_table(comparison).splitlines()
    rows = [line.split() for line in lines if line.split() and line.split()[0].isdigit()]
    # trial, seed, then one cell per planner: an arrival time to 0.1 s or the outcome.
    expected = [
        [str(t), str(6 + t)]
        + [
            f"{e['arrival_time_s']:.1f}" if e["outcome"] == "goal" else e["outcome"]
            for e in (comparison.results["planners"][p]["episodes"][t - 1] for p in PLANNERS)
        ]
        for t in (1, 2, 3)
    ]
    assert rows == expected


# --- files ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def written(comparison, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("compare")
    write_comparison(comparison, out)
    return out


def test_results_json_has_the_documented_layout(written):
    results = json.loads((written / "results.json").read_text())
    assert {"scenario", "seed", "trials", "t_star_s", "planners", "paired"} <= set(results)
    assert (results["scenario"], results["seed"], results["trials"]) == ("small", 7, 3)
    for p in PLANNERS:
        assert all(EPISODE_KEYS <= set(e) for e in results["planners"][p]["episodes"])
        assert SUMMARY_KEYS <= set(results["planners"][p]["summary"])
    assert {"both_succeeded", "arrival_time_ratio"} <= set(results["paired"]["conventional/enhanced"])


def test_results_json_is_strict_json(written):
    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")

    json.loads((written / "results.json").read_text(), parse_constant=refuse)


def test_results_json_holds_the_comparisons_results(written, comparison):
    assert json.loads((written / "results.json").read_text()) == comparison.results


def test_timing_json_is_written_apart_from_the_results(written):
    timing = json.loads((written / "timing.json").read_text())
    assert all("planning_median_ms" in timing["planners"][p] for p in PLANNERS)
    # Wall-clock figures stay out of results.json, which must be reproducible.
    assert "planning_median_ms" not in (written / "results.json").read_text()


def test_trials_csv_has_one_row_per_planner_and_trial(written):
    with open(written / "trials.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    # 2 planners x 3 trials.
    assert sorted((r["planner"], r["trial"], r["seed"]) for r in rows) == sorted(
        (p, str(t), str(6 + t)) for p in PLANNERS for t in (1, 2, 3)
    )


def test_trials_csv_rows_match_the_episodes(written, comparison):
    with open(written / "trials.csv", newline="") as fh:
        rows = {(r["planner"], int(r["trial"])): r for r in csv.DictReader(fh)}
    for p in PLANNERS:
        for e in comparison.results["planners"][p]["episodes"]:
            row = rows[(p, e["trial"])]
            assert row["outcome"] == e["outcome"]
            # A missing arrival time (no success) is an empty cell.
            assert row["arrival_time_s"] == ("" if e["arrival_time_s"] is None else str(e["arrival_time_s"]))


# --- the command line ----------------------------------------------------------------------------


# (T,) per tick, (T, 5) robot x y theta v omega, (T, M, 2) positions, (T, M, H, 2) predictions
# with H = 2 s / 0.1 s = 20 for the presets, (5,) final pose, (M,) per obstacle.
def _trace_shapes(t, m):
    return {
        "time_s": (t,),
        "robot": (t, 5),
        "command": (t, 2),
        "braking": (t,),
        "fallback": (t,),
        "admissible": (t,),
        "true_positions": (t, m, 2),
        "observed_positions": (t, m, 2),
        "predicted_positions": (t, m, 20, 2),
        "nearest_surface_m": (t,),
        "final_robot": (5,),
        "obstacle_ids": (m,),
        "obstacle_radii": (m,),
    }


@pytest.fixture(scope="module")
def ran(small, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    code = main(["run", str(small), "--planner", "enhanced", "--seed", "8", "--out", str(out), "--no-external-plugins"])
    return code, out


def test_run_exits_with_status_zero(ran):
    assert ran[0] == 0


def test_run_writes_its_files(ran):
    _, out = ran
    assert all((out / name).is_file() for name in ("episode.json", "timing.json", "trace.npz", "trajectory.png"))


def test_run_without_gif_writes_no_gif(ran):
    _, out = ran
    assert not (out / "trajectory.gif").exists()


def test_run_trajectory_is_a_png(ran):
    _, out = ran
    # The PNG magic number.
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_run_with_gif_also_writes_an_animation(tmp_path):
    short = tmp_path / "short.toml"
    short.write_text(SMALL.replace("time_limit_s = 12.0", "time_limit_s = 2.0"))
    assert (
        main(["run", str(short), "--planner", "enhanced", "--out", str(tmp_path), "--gif", "--no-external-plugins"])
        == 0
    )
    # The GIF magic number.
    assert (tmp_path / "trajectory.gif").read_bytes()[:4] == b"GIF8"


def test_run_episode_json_holds_the_episodes_metrics(ran, small, registry):
    _, out = ran
    document = json.loads((out / "episode.json").read_text())
    scenario = load_scenario(small, registry)
    metrics = run_episode(scenario, local_planner_for("enhanced", scenario, registry), registry, seed=8).metrics
    assert (document["seed"], document["planner"]) == (8, "enhanced") and {k: document[k] for k in metrics} == metrics


def test_run_trace_has_the_documented_arrays_and_shapes(ran):
    _, out = ran
    ticks = json.loads((out / "episode.json").read_text())["ticks"]
    with np.load(out / "trace.npz") as trace:
        shapes = {k: trace[k].shape for k in trace.files}
    # Three obstacles in SMALL.
    assert shapes == _trace_shapes(ticks, 3)


def test_run_on_a_scenario_without_obstacles_writes_its_files(tmp_path):
    # Nothing to be near, so min_clearance_m is null; the run must still finish.
    scenario = tmp_path / "empty.toml"
    scenario.write_text(
        "time_limit_s = 8.0\n[arena]\nx = [0.0, 10.0]\ny = [0.0, 10.0]\n"
        "[robot]\nstart = [1.0, 5.0]\ngoal = [6.0, 5.0]\n"
    )
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--planner", "enhanced", "--out", str(out), "--no-external-plugins"]) == 0
    assert json.loads((out / "episode.json").read_text())["min_clearance_m"] is None


@pytest.fixture(scope="module")
def compared(small, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli_compare")
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(
            [
                "compare",
                str(small),
                "--planners",
                *PLANNERS,
                "--trials",
                "3",
                "--out",
                str(out),
                "--quiet",
                "--no-external-plugins",
            ]
        )
    return code, out, stdout.getvalue()


def test_compare_command_exits_with_status_zero(compared):
    assert compared[0] == 0


def test_compare_command_prints_the_fault_rows_and_t_star(compared, comparison):
    _, _, text = compared
    lines = text.splitlines()
    # Under collisions: trials with a contact at fault and at rest, of 3; SMALL's T* is 7.909139 s
    # (test_compare_results_carry_the_scenarios_t_star).
    for name, key in (("  at fault", "collisions_at_fault"), ("  at rest", "collisions_at_rest")):
        row = next(line for line in lines if line.startswith(name + " "))
        assert row.split()[-2:] == [f"{comparison.results['planners'][p]['summary'][key]}/3" for p in PLANNERS]
    names = [line[:13].rstrip() for line in lines]
    assert names.index("collisions") < names.index("  at fault") < names.index("  at rest") < names.index("timeouts")
    assert "T* = 7.91 s: the obstacle-free time (navkit.sim.scenario.obstacle_free_time_s)" in lines


def test_compare_command_prints_one_table_row_per_trial(compared):
    _, _, text = compared
    rows = [line.split() for line in text.splitlines() if line.split() and line.split()[0].isdigit()]
    # Trials 1, 2, 3 with seeds 7, 8, 9 and a cell for each of the two planners.
    assert [(r[0], r[1], len(r)) for r in rows] == [("1", "7", 4), ("2", "8", 4), ("3", "9", 4)]


def test_compare_command_writes_results_csv_and_figures(compared):
    _, out, _ = compared
    assert all(
        (out / name).is_file()
        for name in ("results.json", "timing.json", "trials.csv", "trials.png", "trajectories_trial1.png")
    )


def test_compare_command_results_match_compare(compared, comparison):
    _, out, _ = compared
    assert json.loads((out / "results.json").read_text())["planners"] == comparison.results["planners"]


def _cli_error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err
    return code, err


@pytest.mark.parametrize(
    "command", [["run", "--planner", "enhanced"], ["compare", "--planners", "enhanced", "--trials", "1"]]
)
def test_a_bad_scenario_file_is_status_two_and_one_line(tmp_path, capsys, command):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        "time_limit_s = 5.0\n[arena]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\n[robot]\nstart = [2.0, 0.5]\ngoal = [0.5, 0.5]\n"
    )
    code, err = _cli_error(
        capsys, [command[0], str(bad), *command[1:], "--out", str(tmp_path / "out"), "--no-external-plugins"]
    )
    # One line naming the file and the key, no traceback.
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert str(bad) in err and "robot.start" in err


def test_random_starts_that_cannot_be_placed_are_status_two_and_one_line(tmp_path, capsys):
    crowded = tmp_path / "crowded.toml"
    crowded.write_text(SMALL.replace("count = 3", "count = 40"))
    code, err = _cli_error(
        capsys, ["run", str(crowded), "--planner", "enhanced", "--out", str(tmp_path / "out"), "--no-external-plugins"]
    )
    # A 4 m square cannot hold 40 discs 1.3 m apart (at most a 3 x 3 grid fits in 3.7 m).
    assert code == 2 and len(err.strip().splitlines()) == 1 and "could not place 40 obstacles" in err


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.1, 100.0), min_size=10, max_size=40))
def test_an_arrival_interval_lies_within_the_arrivals_and_so_never_below_zero(arrivals):
    low, high = bootstrap_interval(arrivals)
    # rounded to 6 decimals, as every interval of the summaries
    assert min(arrivals) - 1e-6 <= low <= high <= max(arrivals) + 1e-6
    assert bootstrap_interval(arrivals) == [low, high]  # seeded: the same values, the same interval
