"""Limits with a bound and a clear error, checked before any work (issue 21): trials on the
command line, seeds every output stores, axis values every output holds, an episode's
ticks, and a sweep's points and episodes counted before they are expanded. (The extends
chain's bound is in tests/test_composition_extends.py, equal sweep axis values and a seed
axis in tests/test_sweep.py.)"""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import SHORT_ROOM
from navkit.cli.main import main


def test_more_trials_than_memory_can_hold_are_refused_before_any_work(tmp_path, capsys):
    from navkit.cli.parser import MAX_TRIALS

    with pytest.raises(SystemExit) as stopped:
        main(
            [
                "compare",
                "case_ii",
                "--planners",
                "enhanced",
                "--trials",
                str(10 * MAX_TRIALS),
                "--out",
                str(tmp_path / "o"),
            ]
        )
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert f"at most {MAX_TRIALS}" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


# --- seeds that every output stores ----------------------------------------------------------

#: 2**53 - 1 written out: the largest whole number a double (what JSON readers hold numbers
#: in) stores exactly, so 2**53 + 1 would read back as 2**53.
LARGEST_EXACT_WHOLE_NUMBER = 9_007_199_254_740_991


def test_the_seed_bound_is_the_largest_whole_number_a_double_holds_exactly():
    from navkit.sim.scenario import MAX_SEED

    assert MAX_SEED == LARGEST_EXACT_WHOLE_NUMBER
    assert float(MAX_SEED) == MAX_SEED and float(MAX_SEED + 2) != MAX_SEED + 2


@pytest.mark.parametrize(
    "command",
    [["run", "case_i1"], ["compare", "case_i1", "--planners", "enhanced"], ["predict-eval", "case_i1"], ["benchmark"]],
)
def test_a_seed_past_the_bound_is_refused_by_the_argument_parser(command, tmp_path, capsys):
    with pytest.raises(SystemExit) as stopped:
        main([*command, "--seed", str(LARGEST_EXACT_WHOLE_NUMBER + 1)])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert f"expected seeds of at most {LARGEST_EXACT_WHOLE_NUMBER}" in err and "Traceback" not in err


def test_a_comparison_whose_last_trial_would_pass_the_bound_is_refused_before_any_trial(tmp_path, capsys):
    # Base 2**53 - 3 with 3 trials: seeds 2**53 - 3, - 2, - 1, the last one exactly at the bound.
    at_bound = main(
        [
            "compare",
            "case_i1",
            "--planners",
            "enhanced",
            "--trials",
            "3",
            "--quiet",
            "--seed",
            str(LARGEST_EXACT_WHOLE_NUMBER - 2),
            "--out",
            str(tmp_path / "ok"),
        ]
    )
    assert at_bound == 0
    capsys.readouterr()
    # Base 2**53 - 2 with 3 trials: the last trial's seed would be 2**53.
    status = main(
        [
            "compare",
            "case_i1",
            "--planners",
            "enhanced",
            "--trials",
            "3",
            "--quiet",
            "--seed",
            str(LARGEST_EXACT_WHOLE_NUMBER - 1),
            "--out",
            str(tmp_path / "over"),
        ]
    )
    assert status == 2
    err = capsys.readouterr().err
    assert f"= {LARGEST_EXACT_WHOLE_NUMBER + 1}" in err and "Traceback" not in err
    assert not (tmp_path / "over" / "run.json").exists()  # refused before the run folder is written


def test_a_scenario_seed_past_the_bound_is_refused_at_load(tmp_path):
    from navkit.assembly.loading import load_plugins
    from navkit.errors import ConfigError
    from navkit.sim.scenario import load_scenario

    text = tmp_path / "s.toml"
    text.write_text(SHORT_ROOM.replace("seed = 0", f"seed = {2**63 - 1}"))
    with pytest.raises(ConfigError, match=r"s\.toml: seed: expected seeds of at most 9007199254740991"):
        load_scenario(str(text), load_plugins(load_external=False).registry)


def test_a_sweep_whose_last_trial_would_pass_the_bound_is_refused_before_the_run_folder(tmp_path, capsys):
    spec = _sweep(tmp_path, "cost_terms.heading.weight = [1.0, 2.0]", seed=2**63 - 1)
    status = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--jobs", "1", "--quiet"])
    assert status == 2
    err = capsys.readouterr().err
    assert "trials.seed: expected seeds of at most 9007199254740991" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


# --- sweep axes and sizes --------------------------------------------------------------------


def _sweep(folder, axes: str, *, seed: int = 40, count: int = 1, extra: str = "") -> Path:
    (folder / "small.toml").write_text(SHORT_ROOM)
    path = folder / "spec.toml"
    path.write_text(
        f'scenario = "small.toml"\nplanners = ["enhanced"]\n{extra}\n[trials]\nseed = {seed}\n'
        f"count = {count}\n[axes]\n{axes}\n"
    )
    return path


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e308", "-2e15", "[1.0, 1e300]"])
def test_an_axis_value_no_output_can_hold_is_refused_before_the_run_folder(value, tmp_path, capsys):
    spec = _sweep(tmp_path, f"cost_terms.heading.weight = [1.0, {value}]")
    status = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--jobs", "1", "--quiet"])
    assert status == 2
    err = capsys.readouterr().err
    assert 'axes."cost_terms.heading.weight": expected values whose numbers are finite and at most 1e+15' in err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_an_axis_value_at_the_bound_is_accepted(tmp_path):
    from navkit.assembly.loading import load_plugins
    from navkit.experiments.sweep.spec import MAX_AXIS_MAGNITUDE, load_sweep_spec

    assert MAX_AXIS_MAGNITUDE == 1e15
    spec = load_sweep_spec(
        _sweep(tmp_path, "cost_terms.heading.weight = [1.0, 1e15]"), load_plugins(load_external=False).registry
    )
    assert [p.settings for p in spec.points()][1:] == [
        {"cost_terms.heading.weight": 1.0},
        {"cost_terms.heading.weight": 1e15},
    ]


def test_a_time_limit_of_more_ticks_than_a_trace_may_hold_is_refused(tmp_path):
    from navkit.assembly.loading import load_plugins
    from navkit.errors import ConfigError
    from navkit.sim.scenario import MAX_EPISODE_TICKS, load_scenario

    registry = load_plugins(load_external=False).registry
    path = tmp_path / "s.toml"
    # 1e308 s at 0.1 s is 1e309 ticks: once an OverflowError traceback counting them.
    path.write_text(SHORT_ROOM.replace("time_limit_s = 5.0", "time_limit_s = 1e308"))
    with pytest.raises(
        ConfigError, match=r"time_limit_s: expected at most 1000000 control periods of 0.1 s \(100000 s\)"
    ):
        load_scenario(str(path), registry)
    # Exactly 10**6 ticks of 0.1 s is allowed (loading generates no motion).
    path.write_text(SHORT_ROOM.replace("time_limit_s = 5.0", "time_limit_s = 100000.0"))
    assert load_scenario(str(path), registry).n_ticks == MAX_EPISODE_TICKS


def test_a_grid_too_large_to_check_is_refused_from_its_axes_lengths_at_once(tmp_path, capsys):
    # Three axes of 100 values: 10**6 points, counted as 100 x 100 x 100, never expanded.
    values = "[" + ", ".join(f"{0.01 * (i + 1):.2f}" for i in range(100)) + "]"
    axes = "\n".join(f"cost_terms.{t}.weight = {values}" for t in ("heading", "goal_distance", "clearance"))
    spec = _sweep(tmp_path, axes, extra='design = "grid"')
    status = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--jobs", "1", "--quiet"])
    assert status == 2
    err = capsys.readouterr().err
    assert "axes: expected at most 10000 points" in err and "found 1000000 (grid: 100 x 100 x 100)" in err
    assert not (tmp_path / "out").exists()


def test_a_sweep_of_more_episodes_than_the_bound_is_refused(tmp_path, capsys):
    # 101 values, one at a time with the base: 102 points x 10 000 trials = 1 020 000 episodes.
    values = "[" + ", ".join(f"{0.01 * (i + 1):.2f}" for i in range(101)) + "]"
    spec = _sweep(tmp_path, f"cost_terms.heading.weight = {values}", count=10_000)
    status = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--jobs", "1", "--quiet"])
    assert status == 2
    err = capsys.readouterr().err
    assert "expected at most 1000000 episodes, found 1020000 (102 points x 10000 trials x 1 planners)" in err


def test_checking_a_large_design_says_how_far_it_is_and_quick_work_says_nothing():
    import io

    from navkit.experiments.progress import Progress

    now = [0.0]
    quiet, slow = io.StringIO(), io.StringIO()
    quick = Progress("points checked", quiet, clock=lambda: now[0], silent_for_s=2.0)
    for i in range(1, 4):  # three points in 1.5 s: under the 2 s of silence, even the last
        now[0] = 0.5 * i
        quick(i, 3)
    assert quiet.getvalue() == ""
    now[0] = 0.0
    long = Progress("points checked", slow, clock=lambda: now[0], silent_for_s=2.0)
    for i in range(1, 5):  # four points 1 s apart: the 2nd (t = 2 s, the silence over) and the last
        now[0] = 1.0 * i
        long(i, 4)
    lines = slow.getvalue().splitlines()
    assert [line.split("  ")[0] for line in lines] == ["2/4 points checked", "4/4 points checked"]


def test_a_negative_benchmark_seed_is_refused_by_the_argument_parser(capsys):
    # Before: numpy's "expected non-negative integer" as a traceback, after the presets were built.
    with pytest.raises(SystemExit) as stopped:
        main(["benchmark", "--seed", "-1"])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert "argument --seed: expected a whole number >= 0, found -1" in err and "Traceback" not in err
