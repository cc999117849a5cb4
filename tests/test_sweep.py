"""navkit sweep: specs and their errors, the design's points, rows that are the episodes'
metrics, pairing by obstacle motion, identical rows on every executor, error rows."""

from __future__ import annotations

import csv
import json
import math
import tomllib
from pathlib import Path

import pytest

import navkit
from conftest import SHORT_ROOM, require_extra
from navkit.assembly.composition import composition_from_table
from navkit.cli.main import main
from navkit.errors import ConfigError
from navkit.experiments.records import EPISODE_FIELDS
from navkit.experiments.sweep.report import read_parquet_rows, read_sweep_folder
from navkit.experiments.sweep.run import run_sweep
from navkit.experiments.sweep.spec import get_path, load_sweep_spec, parse_path, set_path, sweep_spec_from_table
from navkit.experiments.sweep.tasks import motion_digest
from navkit.local_planner import LocalPlanner
from navkit.sim.episode import run_episode
from navkit.sim.motion import generate_obstacle_motion
from navkit.sim.scenario import load_scenario

PRESETS = Path(navkit.__file__).parent / "assembly" / "presets"

#: A small, quick world (tests/small_crossing.toml): 4 obstacles turning every second in an 8 m
#: room; about 0.3 s an episode under the suite's full checks.
SMALL_SCENARIO = (Path(__file__).parent / "small_crossing.toml").read_text()


def write_spec(
    folder: Path,
    axes: str,
    *,
    planners: str = '["conventional", "enhanced"]',
    trials: int = 3,
    extra: str = "",
    name: str = "spec",
    scenario: str = SMALL_SCENARIO,
) -> Path:
    """A sweep spec ``name``.toml in ``folder`` over ``axes``, with the scenario ``scenario``
    (TOML text) beside it as small.toml."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "small.toml").write_text(scenario)
    path = folder / f"{name}.toml"
    path.write_text(
        f'scenario = "small.toml"\nplanners = {planners}\n{extra}\n'
        f"[trials]\nseed = 40\ncount = {trials}\n[axes]\n{axes}\n"
    )
    return path


def rows_without_timing(folder: Path) -> list[dict]:
    _, rows, state = read_sweep_folder(folder)
    assert state == "complete"
    return [{k: v for k, v in r.items() if k != "_timing"} for r in rows]


# --- paths and specs ---------------------------------------------------------------------------


def test_a_path_is_keys_indices_and_labels():
    assert parse_path("obstacles[0].motion.speed_m_s") == ["obstacles", 0, "motion", "speed_m_s"]
    assert parse_path("cost_terms.heading.weight") == ["cost_terms", "heading", "weight"]
    for bad in ("", "cost_terms..weight", "obstacles[x].count", "a b"):
        with pytest.raises(ValueError):
            parse_path(bad)


def test_set_path_reaches_items_by_label_and_index_and_leaves_the_base_alone(registry):
    base = tomllib.loads((PRESETS / "enhanced.toml").read_text())
    changed = set_path(base, "cost_terms.risk.weight", 0.8, registry, "enhanced")
    risk = [t for t in changed["cost_terms"] if t["name"] == "risk"][0]
    assert risk["weight"] == 0.8
    assert [t for t in base["cost_terms"] if t["name"] == "risk"][0]["weight"] == 0.5  # a copy
    by_index = set_path(base, "cost_terms[4].weight", 0.8, registry, "enhanced")
    assert by_index == changed  # item 4 of enhanced's terms is risk
    scenario = tomllib.loads(SMALL_SCENARIO)
    assert (
        set_path(scenario, "obstacles[0].motion.speed_m_s", 0.9, registry, "s")["obstacles"][0]["motion"]["speed_m_s"]
        == 0.9
    )


def test_a_key_the_file_leaves_out_reads_as_the_declared_default(registry):
    scenario = tomllib.loads(SMALL_SCENARIO)
    assert "v_min" not in scenario["robot"]
    assert get_path(scenario, "robot.v_min", registry, "s") == navkit.RobotLimits().v_min
    assert set_path(scenario, "robot.v_min", -0.2, registry, "s")["robot"]["v_min"] == -0.2


@pytest.mark.parametrize(
    ("axes", "expected"),
    [
        ('"cost_terms.heading.wieght" = [0.1]', "unknown key 'wieght' at cost_terms.heading"),
        ('"cost_terms.heading.wieght" = [0.1]', "valid keys there: arrival_radius_m, label, name, span_floor, weight"),
        ('"cost_terms.headng.weight" = [0.1]', "no item labelled 'headng'"),
        (
            '"cost_terms.headng.weight" = [0.1]',
            "items: heading, goal_distance, clearance, future_clearance, risk, count",
        ),
        ('"obstacles[3].count" = [2]', "index 3 out of range at obstacles in scenario"),
        ('"robots.v_max" = [1.0]', "'robots' is neither a composition's key"),
        ('"robot.vmax" = [1.0]', "did you mean 'v_max'"),
        ('"cost_terms.heading.weight" = []', "expected a non-empty array of values"),
        ('"cost_terms.heading.weight" = [0.2, 0.2]', "a value appears twice"),
        ('"cost_terms.heading.weight" = [1, 1.0]', "(1 and 1.0 are one value)"),
        ('"robot.v_max" = [1.5, 1.50]', "a value appears twice"),
        ("seed = [1, 2]", "the scenario's seed is replaced by each trial's"),
        ("seed = [1, 2]", "seeds belong to [trials]"),
        ('"cost_terms.heading.weight" = [-0.1]', "at cost_terms.heading.weight = -0.1"),
        ('"cost_terms.heading.weight" = [-0.1]', "expected a finite number >= 0, found -0.1"),
        ('"obstacles[0].motion.speed_m_s" = ["fast"]', 'obstacles[0].motion.speed_m_s = "fast"'),
        ('"trajectories.step_s" = [0.3]', "trajectories.step_s = 0.3"),
    ],
)
def test_a_malformed_axis_is_one_clear_error_before_any_episode(tmp_path, axes, expected, capsys):
    spec = write_spec(tmp_path, axes, planners='["enhanced"]')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert expected in err, err
    assert err.startswith("navkit: error:") and "Traceback" not in err
    assert not out.exists()  # refused before the run folder was made


@pytest.mark.parametrize(
    ("text", "key", "expected"),
    [
        (
            'planners = ["enhanced"]\n[trials]\nseed = 1\ncount = 2\n[axes]\n"robot.v_max" = [1.0]',
            "scenario",
            "missing",
        ),
        ('scenario = "case_ii"\n[trials]\nseed = 1\ncount = 2\n[axes]\n"robot.v_max" = [1.0]', "planners", "missing"),
        ('scenario = "case_ii"\nplanners = ["enhanced"]\n[axes]\n"robot.v_max" = [1.0]', "trials", "missing"),
        (
            'scenario = "case_ii"\nplanners = ["enhanced"]\n'
            '[trials]\nseed = 1\ncount = 0\n[axes]\n"robot.v_max" = [1.0]',
            "trials.count",
            ">= 1, found 0",
        ),
        ('scenario = "case_ii"\nplanners = ["enhanced"]\n[trials]\nseed = 1\ncount = 2', "axes", "missing"),
        (
            'scenario = "case_ii"\nplanners = ["enhanced"]\ndesign = "random"\n'
            '[trials]\nseed = 1\ncount = 2\n[axes]\n"robot.v_max" = [1.0]',
            "design",
            "one_at_a_time, grid",
        ),
        (
            'scenario = "case_ii"\nplanners = ["enhanced", "enhanced"]\n'
            '[trials]\nseed = 1\ncount = 2\n[axes]\n"robot.v_max" = [1.0]',
            "planners",
            "two planners are labelled 'enhanced'",
        ),
        (
            'scenario = "case_ii"\nplanners = ["enhanced"]\ntrails = 3\n'
            '[trials]\nseed = 1\ncount = 2\n[axes]\n"robot.v_max" = [1.0]',
            "trails",
            "unknown",
        ),
        (
            'scenario = "case_iii"\nplanners = ["enhanced"]\n'
            '[trials]\nseed = 1\ncount = 2\n[axes]\n"robot.v_max" = [1.0]',
            "",
            "unknown scenario",
        ),
        (
            'scenario = "case_ii"\nplanners = ["conventional"]\n'
            '[trials]\nseed = 1\ncount = 2\n[axes]\n"cost_terms.risk.weight" = [1.0]',
            "axes",
            "no item labelled 'risk'",
        ),
        (
            'scenario = "case_ii"\nplanners = [{ base = "enhanced", set = { "robot.v_max" = 1.0 } }]\n'
            '[trials]\nseed = 1\ncount = 2\n[axes]\n"robot.v_max" = [1.0]',
            "planners[0].set",
            "a scenario's key",
        ),
    ],
)
def test_a_malformed_spec_names_the_file_and_key(tmp_path, registry, text, key, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_sweep_spec(path, registry)
    message = str(info.value)
    assert expected in message, message
    if key:
        assert f"{path}: {key}" in message or f"{path}: {key}:" in message or key in message, message


def test_one_at_a_time_and_grid_points(tmp_path, registry):
    axes = '"cost_terms.heading.weight" = [0.2, 0.4, 0.8]\n"obstacles[0].count" = [2, 6]'
    one = load_sweep_spec(write_spec(tmp_path, axes), registry)
    points = one.points()
    assert len(points) == 1 + 3 + 2  # the base, then each axis's values with the others at the base
    assert points[0].axis == "base" and points[0].settings == {}
    assert [p.settings for p in points[1:4]] == [{"cost_terms.heading.weight": v} for v in (0.2, 0.4, 0.8)]
    assert one.episode_count() == 6 * 3 * 2
    grid = load_sweep_spec(write_spec(tmp_path, axes, extra='design = "grid"', name="grid"), registry)
    assert len(grid.points()) == 3 * 2
    assert {(p.settings["cost_terms.heading.weight"], p.settings["obstacles[0].count"]) for p in grid.points()} == {
        (h, n) for h in (0.2, 0.4, 0.8) for n in (2, 6)
    }


def test_unquoted_dotted_keys_and_named_axes(tmp_path, registry):
    text = (
        'scenario = "case_ii"\nplanners = ["enhanced"]\n[trials]\nseed = 1\ncount = 1\n[axes]\n'
        "cost_terms.heading.weight = [0.3]\n"
        '[axes.clearance_weights]\npaths = ["cost_terms.clearance.weight", "cost_terms.future_clearance.weight"]\n'
        "values = [1.0]\n"
    )
    path = tmp_path / "s.toml"
    path.write_text(text)
    spec = load_sweep_spec(path, registry)
    assert [a.name for a in spec.axes] == ["cost_terms.heading.weight", "clearance_weights"]
    assert spec.axes[1].paths == ("cost_terms.clearance.weight", "cost_terms.future_clearance.weight")


# --- running --------------------------------------------------------------------------------


@pytest.mark.slow
def test_rows_are_the_episodes_metrics_and_trials_are_paired_by_motion(tmp_path, registry):
    spec_path = write_spec(tmp_path, '"cost_terms.heading.weight" = [0.2, 0.8]\n"obstacles[0].count" = [2]', trials=2)
    spec = load_sweep_spec(spec_path, registry)
    out = tmp_path / "out"
    run = run_sweep(spec, out, registry, jobs=1)
    assert run.episodes == run.ran == (1 + 2 + 1) * 2 * 2 and run.errors == 0
    _, rows, _ = read_sweep_folder(out)
    assert [r["episode"] for r in rows] == list(range(run.episodes))

    # Every planner of a (point, trial) replays one motion: the digest of the motion the
    # scenario generates for the seed, computed here without the sweep.
    scenario = load_scenario(tmp_path / "small.toml", registry)
    by_seed = {seed: motion_digest(generate_obstacle_motion(scenario, registry, seed)) for seed in (40, 41)}
    for r in rows:
        if r["axis"] != "obstacles[0].count":
            assert r["motion_sha256"] == by_seed[r["seed"]]
        else:  # 2 obstacles instead of 4: another motion, shared by both planners
            assert r["motion_sha256"] != by_seed[r["seed"]]
    pairs = {}
    for r in rows:
        pairs.setdefault((r["point"], r["trial"]), set()).add(r["motion_sha256"])
    assert all(len(d) == 1 for d in pairs.values())

    # A row holds what run_episode gives for its composition, edited here by hand.
    table = tomllib.loads((PRESETS / "enhanced.toml").read_text())
    next(t for t in table["cost_terms"] if t["name"] == "heading")["weight"] = 0.8
    planner = LocalPlanner(
        composition_from_table(table, registry), registry, scenario.robot.limits, scenario.control_period_s, None
    )
    expected = run_episode(scenario, planner, registry, seed=41, record=False).metrics
    row = next(
        r
        for r in rows
        if r["axis"] == "cost_terms.heading.weight"
        and r["value"] == "0.8"
        and r["planner"] == "enhanced"
        and r["seed"] == 41
    )
    assert {k: row[k] for k in EPISODE_FIELDS} == {k: expected[k] for k in EPISODE_FIELDS}
    assert row["contacts"] == expected["contacts"]
    # The axes not varied at a point carry the base's values: enhanced's heading weight
    # as its preset file gives it, the scenario's obstacle count.
    base_heading = next(
        t for t in tomllib.loads((PRESETS / "enhanced.toml").read_text())["cost_terms"] if t["name"] == "heading"
    )["weight"]
    count_row = next(r for r in rows if r["axis"] == "obstacles[0].count" and r["planner"] == "enhanced")
    assert count_row["axis:cost_terms.heading.weight"] == base_heading
    assert count_row["axis:obstacles[0].count"] == 2
    base_row = next(r for r in rows if r["axis"] == "base")
    assert base_row["axis:obstacles[0].count"] == 4


@pytest.mark.slow
def test_the_local_pool_and_a_dask_local_cluster_give_the_rows_of_one_process(tmp_path, registry):
    require_extra("distributed", "dask")
    spec = load_sweep_spec(
        write_spec(tmp_path, '"cost_terms.heading.weight" = [0.2, 0.8]', trials=3, scenario=SHORT_ROOM), registry
    )
    inline = run_sweep(spec, tmp_path / "inline", registry, jobs=1)
    pool = run_sweep(spec, tmp_path / "pool", registry, jobs=2)
    dask = run_sweep(spec, tmp_path / "dask", registry, jobs=2, scheduler="local")
    assert inline.ran == pool.ran == dask.ran == 3 * 3 * 2
    reference = rows_without_timing(tmp_path / "inline")
    assert rows_without_timing(tmp_path / "pool") == reference
    assert rows_without_timing(tmp_path / "dask") == reference
    # And the tables written from them, byte for byte.
    for name in ("episodes.csv", "episodes.parquet"):
        assert (tmp_path / "pool" / name).read_bytes() == (tmp_path / "inline" / name).read_bytes()
        assert (tmp_path / "dask" / name).read_bytes() == (tmp_path / "inline" / name).read_bytes()


@pytest.mark.slow
def test_parquet_and_csv_hold_the_same_rows(tmp_path, registry):
    require_extra("pyarrow", "parquet")
    spec = load_sweep_spec(write_spec(tmp_path, '"cost_terms.heading.weight" = [0.3]', trials=2), registry)
    run_sweep(spec, tmp_path / "out", registry, jobs=1)
    table = read_parquet_rows(tmp_path / "out" / "episodes.parquet")
    with open(tmp_path / "out" / "episodes.csv", newline="") as fh:
        text_rows = list(csv.DictReader(fh))
    assert len(table) == len(text_rows) == 2 * 2 * 2
    for parquet_row, csv_row in zip(table, text_rows, strict=True):
        assert list(parquet_row) == list(csv_row)
        for key, value in parquet_row.items():
            cell = csv_row[key]
            if key == "contacts":  # every contact record in Parquet, their number in the CSV
                assert isinstance(value, list) and cell == str(len(value))
            elif value is None:
                assert cell == ""
            elif isinstance(value, float):
                assert math.isclose(float(cell), value, rel_tol=0, abs_tol=0)
            else:
                assert cell == str(value)
    assert {r["outcome"] for r in table} <= {"goal", "collision", "timeout"}


def test_without_pyarrow_the_csv_is_written_and_reading_parquet_names_the_extra(tmp_path, registry, monkeypatch):
    from navkit.experiments.sweep import report

    monkeypatch.setattr(report, "parquet_available", lambda: False)
    spec = load_sweep_spec(
        write_spec(
            tmp_path,
            '"cost_terms.heading.weight" = [0.3]',
            planners='["enhanced"]',
            trials=1,
            extra="include_base = false",
        ),
        registry,
    )
    run = run_sweep(spec, tmp_path / "out", registry, jobs=1)
    assert (tmp_path / "out" / "episodes.csv").is_file() and not (tmp_path / "out" / "episodes.parquet").exists()
    assert run.episodes == 1
    import builtins

    real_import = builtins.__import__

    def no_pyarrow(name, *args, **kwargs):
        if name.startswith("pyarrow"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    with pytest.raises(
        navkit.NavkitError,
        match=r'the optional extra navkit\[parquet\]: pip install "\.\[parquet\]" \(from the checkout\)',
    ):
        read_parquet_rows(tmp_path / "out" / "episodes.parquet")


def test_dask_missing_is_a_message_naming_the_extra(tmp_path, registry, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name.split(".")[0] in ("distributed", "dask"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    spec = load_sweep_spec(
        write_spec(tmp_path, '"cost_terms.heading.weight" = [0.3]', planners='["enhanced"]', trials=1), registry
    )
    with pytest.raises(
        navkit.NavkitError,
        match=r'needs Dask, the optional extra navkit\[dask\]: pip install "\.\[dask\]" \(from the checkout\)',
    ):
        run_sweep(spec, tmp_path / "out", registry, jobs=1, scheduler="local")


FLAKY_SOURCE = '''
"""A cost term that raises when told to: for the sweep's error rows."""

from dataclasses import dataclass

import numpy as np

import navkit
from navkit.plugin.components import CostTerm


@dataclass(frozen=True)
class FlakyCost(CostTerm):
    """Zero everywhere, or a RuntimeError when ``fail`` [bool]."""

    name = "flaky"
    unit = "1"
    fail: bool = False

    def cost(self, context):
        if self.fail:
            raise RuntimeError("flaky cost term failed on purpose")
        return np.zeros(len(context.candidates))


@navkit.hookimpl
def register_cost_terms():
    return [FlakyCost]
'''


@pytest.fixture
def flaky_plugin(tmp_path, monkeypatch):
    import sys

    from navkit.assembly.loading import DISABLE_EXTERNAL_ENV
    from navkit.testing import install_distribution

    site = tmp_path / "site"
    site.mkdir()
    install_distribution(
        site, "navkit-flaky", "0.1.0", {"flaky": "navkit_flaky_plugin"}, {"navkit_flaky_plugin.py": FLAKY_SOURCE}
    )
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delenv(DISABLE_EXTERNAL_ENV, raising=False)
    yield site
    sys.modules.pop("navkit_flaky_plugin", None)


@pytest.mark.slow
@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_episode_is_an_error_row_and_the_sweep_goes_on(tmp_path, flaky_plugin, jobs):
    plugins = navkit.load_plugins()
    composition = tmp_path / "with_flaky.toml"
    composition.write_text((PRESETS / "enhanced.toml").read_text() + '\n[[cost_terms]]\nname = "flaky"\nweight = 0.1\n')
    spec_path = write_spec(
        tmp_path,
        '"cost_terms.flaky.fail" = [false, true]',
        planners='["with_flaky.toml"]',
        trials=2,
        extra="include_base = false",
    )
    spec = load_sweep_spec(spec_path, plugins.registry)
    run = run_sweep(spec, tmp_path / "out", plugins.registry, jobs=jobs)
    assert run.episodes == 4 and run.errors == 2
    _, rows, state = read_sweep_folder(tmp_path / "out")
    assert state == "complete"
    for r in rows:
        if r["axis:cost_terms.flaky.fail"]:
            assert r["outcome"] == "error"
            # The plugin named (its entry point), then what it raised.
            assert r["error"].startswith("cost term 'flaky' (plugin 'flaky') raised"), r["error"]
            assert r["error"].endswith("RuntimeError: flaky cost term failed on purpose"), r["error"]
            assert all(r[k] is None for k in EPISODE_FIELDS if k != "outcome")
        else:
            assert r["error"] == "" and r["outcome"] in ("goal", "collision", "timeout")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())["groups"]
    failing = next(g for g in summary if g["value"] is True)
    assert failing["errors"] == 2 and "collision_rate" not in failing


@pytest.mark.slow
def test_a_point_equal_to_the_base_repeats_its_episodes_and_pairs_at_ratio_one(tmp_path, registry):
    base_heading = next(
        t for t in tomllib.loads((PRESETS / "enhanced.toml").read_text())["cost_terms"] if t["name"] == "heading"
    )["weight"]
    spec = load_sweep_spec(
        write_spec(
            tmp_path, f'"cost_terms.heading.weight" = [{base_heading}, 0.05]', planners='["enhanced"]', trials=3
        ),
        registry,
    )
    run_sweep(spec, tmp_path / "out", registry, jobs=1)
    _, rows, _ = read_sweep_folder(tmp_path / "out")
    base = [r for r in rows if r["axis"] == "base"]
    same = [r for r in rows if r["value"] == json.dumps(base_heading)]
    assert len(base) == len(same) == 3
    for a, b in zip(base, same, strict=True):  # the same configuration and seed: the same episode
        assert {k: a[k] for k in EPISODE_FIELDS} == {k: b[k] for k in EPISODE_FIELDS}
    groups = json.loads((tmp_path / "out" / "summary.json").read_text())["groups"]
    paired = next(g for g in groups if g["value"] == base_heading)["paired_with_base"]
    successes = sum(r["outcome"] == "goal" for r in base)
    assert paired["trials"] == 3 and paired["both_succeeded"] == successes
    assert paired["only_point_collided"] == paired["only_base_collided"] == 0
    if successes:
        assert paired["arrival_time_ratio"] == 1.0
    assert "paired_with_base" not in next(g for g in groups if g["axis"] == "base")


@pytest.mark.slow
def test_a_planner_table_extends_its_base_with_settings(tmp_path, registry):
    """{label, base, set} is its base with the settings applied: its episodes are those of
    the base with the same setting made by an axis."""
    extended = load_sweep_spec(
        write_spec(
            tmp_path,
            '"obstacles[0].count" = [4]',
            planners='[{ label = "heading09", base = "enhanced", set = { "cost_terms.heading.weight" = 0.9 } }]',
            trials=2,
            extra="include_base = false",
            name="extended",
        ),
        registry,
    )
    by_axis = load_sweep_spec(
        write_spec(
            tmp_path,
            '"cost_terms.heading.weight" = [0.9]',
            planners='["enhanced"]',
            trials=2,
            extra="include_base = false",
            name="by_axis",
        ),
        registry,
    )
    run_sweep(extended, tmp_path / "extended", registry, jobs=1)
    run_sweep(by_axis, tmp_path / "by_axis", registry, jobs=1)
    _, a, _ = read_sweep_folder(tmp_path / "extended")
    _, b, _ = read_sweep_folder(tmp_path / "by_axis")
    assert [r["planner"] for r in a] == ["heading09"] * 2
    for x, y in zip(a, b, strict=True):  # the scenario file's count is 4: the axis leaves the world as it is
        assert x["motion_sha256"] == y["motion_sha256"]
        assert {k: x[k] for k in EPISODE_FIELDS} == {k: y[k] for k in EPISODE_FIELDS}


@pytest.mark.slow
def test_report_rewrites_a_folders_summary_and_refuses_a_folder_without_a_sweep(tmp_path, registry, capsys):
    spec = load_sweep_spec(
        write_spec(tmp_path, '"cost_terms.heading.weight" = [0.3, 0.7]', planners='["enhanced"]', trials=2), registry
    )
    out = tmp_path / "out"
    run_sweep(spec, out, registry, jobs=1)
    first = (out / "summary.json").read_text()
    for name in ("summary.json", "summary.md", "summary.png"):
        (out / name).unlink()
    assert main(["sweep", "--report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert (out / "summary.json").read_text() == first  # the same rows, the same report
    assert (out / "summary.png").stat().st_size > 0
    assert "| enhanced | cost_terms.heading.weight | 0.3 | 2 | 0 |" in printed
    assert main(["sweep", "--report", str(tmp_path)]) == 2
    assert "no sweep.json there; expected the --out folder of a navkit sweep" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "spec.toml"), "--report", str(out)]) == 2
    assert "not both" in capsys.readouterr().err


def test_progress_shows_the_rate_and_time_left_of_this_runs_work_only():
    import io

    from navkit.experiments.progress import Progress

    now = [100.0]
    stream = io.StringIO()
    progress = Progress("episodes", stream, clock=lambda: now[0])
    progress(40, 100)  # 40 resumed from the folder: no rate yet
    assert stream.getvalue() == "40/100 episodes\n"
    now[0] += 2.0
    progress(41, 100)  # within LINE_EVERY_S of the last line: nothing written
    assert stream.getvalue().count("\n") == 1
    now[0] += 8.0
    # The rate counts from this run's first episode (41, at 102 s): 19 more in 8 s, 2.375/s;
    # 40 left: 16.8 s.
    progress(60, 100)
    assert stream.getvalue().splitlines()[-1] == "60/100 episodes  2.38/s  ETA 17 s"
    now[0] += 0.5
    progress(100, 100)  # the last one is always written: the whole, 60 episodes in 10.5 s
    assert stream.getvalue().splitlines()[-1] == "100/100 episodes  5.71/s  in 10 s"


def test_reordered_axes_are_another_sweep_and_a_new_description_the_same(tmp_path, registry):
    from navkit.io.atomic import OutputError

    axes = '"cost_terms.heading.weight" = [0.3]\n"cost_terms.risk.weight" = [0.7]'
    spec = load_sweep_spec(
        write_spec(tmp_path, axes, planners='["enhanced"]', trials=1, extra="include_base = false"), registry
    )
    out = tmp_path / "out"
    first = run_sweep(spec, out, registry, jobs=1)
    timing = (out / "timing.json").read_text()
    described = load_sweep_spec(
        write_spec(
            tmp_path,
            axes,
            planners='["enhanced"]',
            trials=1,
            name="described",
            extra='include_base = false\ndesign = "one_at_a_time"\ndescription = "now with words"',
        ),
        registry,
    )
    again = run_sweep(described, out, registry, jobs=1)  # the default written out, a description: the same sweep
    assert again.resumed == first.episodes and again.ran == 0
    assert (out / "timing.json").read_text() == timing  # the timing of the run that did the work
    swapped = load_sweep_spec(
        write_spec(
            tmp_path,
            '"cost_terms.risk.weight" = [0.7]\n"cost_terms.heading.weight" = [0.3]',
            planners='["enhanced"]',
            trials=1,
            extra="include_base = false",
            name="swapped",
        ),
        registry,
    )
    with pytest.raises(OutputError, match="spec.axes differ: this run "):
        run_sweep(swapped, out, registry, jobs=1)  # the order numbers the episodes


def test_an_axis_written_twice_and_a_file_name_that_is_no_label_are_refused(tmp_path, registry):
    with pytest.raises(ConfigError, match="this axis is written twice"):
        sweep_spec_from_table(
            tomllib.loads(
                'scenario = "case_ii"\nplanners = ["enhanced"]\n[trials]\nseed = 1\ncount = 1\n[axes]\n'
                '"robot.v_max" = [1.0]\nrobot.v_max = [1.2]'
            ),
            registry,
            source="s.toml",
        )
    (tmp_path / "my planner.toml").write_text((PRESETS / "enhanced.toml").read_text())
    spec = write_spec(tmp_path, '"robot.v_max" = [1.0]', planners='["my planner.toml"]')
    with pytest.raises(ConfigError, match=r"its label 'my planner' \(from the file's name\)"):
        load_sweep_spec(spec, registry)


def test_a_grid_has_no_base_point_in_sweep_json(tmp_path, registry):
    spec = load_sweep_spec(
        write_spec(
            tmp_path, '"cost_terms.heading.weight" = [0.3]', planners='["enhanced"]', trials=1, extra='design = "grid"'
        ),
        registry,
    )
    run_sweep(spec, tmp_path / "out", registry, jobs=1)
    document = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert document["design"] == "grid" and document["include_base"] is None and document["points"] == 1


@pytest.mark.slow
def test_a_running_cluster_at_an_address_gives_the_rows_of_one_process(tmp_path, registry):
    distributed = require_extra("distributed", "dask")
    import logging

    spec = load_sweep_spec(
        write_spec(tmp_path, '"cost_terms.heading.weight" = [0.2]', planners='["enhanced"]', trials=2), registry
    )
    run_sweep(spec, tmp_path / "inline", registry, jobs=1)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR
    ) as cluster:
        remote = run_sweep(spec, tmp_path / "remote", registry, scheduler=cluster.scheduler_address)
    assert remote.ran == 2 * 2
    assert rows_without_timing(tmp_path / "remote") == rows_without_timing(tmp_path / "inline")
    assert json.loads((tmp_path / "remote" / "timing.json").read_text())["jobs"] is None  # the cluster's own workers


@pytest.mark.parametrize("address", ["garbage", "tcp://host-without-port", "[::1"])
def test_a_scheduler_that_is_no_address_is_one_line_before_the_run_folder(tmp_path, address, capsys):
    require_extra("distributed", "dask")
    spec = write_spec(tmp_path, '"cost_terms.heading.weight" = [0.5]', planners='["enhanced"]')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--scheduler", address, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith(f"navkit: error: --scheduler {address}: not a Dask scheduler address") and "Traceback" not in err
    )
    assert "tcp://127.0.0.1:8786" in err
    assert not out.exists()  # refused before the run folder was made
